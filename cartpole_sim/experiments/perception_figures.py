"""The perception report's figures (cartpole_sim/experiments/perception_report.py): the error's map over the
pose per model, and the error's autocorrelation along closed-loop episodes. Matplotlib, Agg."""
from __future__ import annotations

import numpy as np

from cartpole_perception.dataset import THETA_RANGE_RAD, X_RANGE_M
from cartpole_perception.error_analysis import error_map

H_BINS, THETA_BINS = 12, 10  # bins of the error map over h [m] and theta [deg]


def error_panel(fig, ax, poses: dict, title: str) -> None:
    """One error map: the mean error z_hat - z [mm] per (h, theta) bin of the poses (arrays h [m],
    theta [rad], z, z_hat [m]), on a symmetric colour scale, titled."""
    h_edges = np.linspace(-X_RANGE_M, X_RANGE_M, H_BINS + 1)
    t_edges = np.degrees(np.linspace(-THETA_RANGE_RAD, THETA_RANGE_RAD, THETA_BINS + 1))
    e = 1e3 * (np.asarray(poses["z_hat"]) - np.asarray(poses["z"]))
    mean, _ = error_map(np.asarray(poses["h"]), np.degrees(np.asarray(poses["theta"])), e, h_edges, t_edges)
    lim = max(float(np.nanmax(np.abs(mean))), 1e-6)
    im = ax.pcolormesh(t_edges, h_edges, mean, cmap="RdBu_r", vmin=-lim, vmax=lim)
    fig.colorbar(im, ax=ax, label="mean error [mm]")
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("theta [deg]")
    ax.set_ylabel("h [m]")


def plot_error_maps(rows: list[dict], figs: list[dict], path: str) -> None:
    """error_maps.png: per model (a panel per modality x fixation), the mean error z_hat - z [mm]
    per (h, theta) bin on its fresh poses (figs[i]["poses"] of rows[i])."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mods = sorted({r["modality"] for r in rows})
    fixes = sorted({r["fixation"] for r in rows}, reverse=True)
    fig, axes = plt.subplots(len(mods), len(fixes), figsize=(3.2 * len(fixes), 2.8 * len(mods)),
                             squeeze=False, constrained_layout=True)
    for ax in axes.flat:
        ax.axis("off")
    for r, f in zip(rows, figs):
        ax = axes[mods.index(r["modality"]), fixes.index(r["fixation"])]
        ax.axis("on")
        error_panel(fig, ax, f["poses"], f"{r['modality']} l0={r['fixation']:.1f}: RMSE {r['rmse_mm']:.2f} mm")
    fig.suptitle("Perception error z_hat - z over the pose (fresh poses, mean per bin)")
    fig.savefig(path, dpi=90)
    plt.close(fig)


def plot_closed_loop(rows: list[dict], figs: list[dict], path: str) -> None:
    """error_closed_loop.png: per modality, the error's autocorrelation over lags [steps of
    20 ms] along the closed-loop episodes of each fixation (figs[i]["rho"], "steps"), with
    white noise's 95% band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mods = sorted({r["modality"] for r in rows})
    fig, axes = plt.subplots(1, len(mods), figsize=(5.5 * len(mods), 3.4), squeeze=False, constrained_layout=True)
    for ax, m in zip(axes[0], mods):
        band = None
        for r, f in zip(rows, figs):
            if r["modality"] == m and "rho" in f:
                ax.plot(np.arange(len(f["rho"])), f["rho"], label=f"l0={r['fixation']:.1f}")
                band = 1.96 / np.sqrt(f["steps"])
        if band is not None:
            ax.axhspan(-band, band, color="grey", alpha=0.3, label="white noise 95%")
        ax.set_xlabel("lag [steps of 20 ms]")
        ax.set_ylabel("autocorrelation of the error")
        ax.set_title(f"{m}: error along true-z H-infinity episodes")
        ax.legend(fontsize=8)
    fig.savefig(path, dpi=90)
    plt.close(fig)
