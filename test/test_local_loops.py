"""SAC's local linear controller and the loop figures (issue 34): the autograd Jacobian against
finite differences, the state-space realization against the recursion it stands for, the
margins on a loop solved by hand, and the Theorem 1 bound under every stable shipped loop."""
import math

import control
import numpy as np
import pytest

from cartpole_control.sac.linearization import as_state_space, finite_difference_gains, local_controller
from cartpole_control.sac.policy import SacController, policy_path
from cartpole_control.synthesis.loop_figures import delay_margin, gain_margins, loop_figures


@pytest.fixture(scope="module")
def sac_true_1():
    return SacController.load(policy_path("true", 1.0))


def test_the_autograd_jacobian_matches_central_differences(sac_true_1):
    lin = local_controller(sac_true_1)
    g, f = finite_difference_gains(sac_true_1)
    assert lin.g.shape == (200,) and lin.f.shape == (10,)  # the shipped true-z policy reads z+u10
    assert np.max(np.abs(g - lin.g)) < 1e-3 * np.max(np.abs(lin.g))
    assert np.max(np.abs(f - lin.f)) < 1e-2 * np.max(np.abs(lin.f))
    with sac_true_1.torch.no_grad():  # u0 is the policy's own action at the equilibrium
        sac_true_1.reset()
        assert sac_true_1.act(0.0) == pytest.approx(lin.u0, abs=1e-5)


def test_the_state_space_realizes_the_fir_with_force_feedback():
    rng = np.random.default_rng(0)
    g, f = rng.normal(size=7), 0.3 * rng.normal(size=3)
    z = rng.normal(size=60)
    u = np.zeros(60)
    for k in range(60):
        u[k] = sum(g[i] * z[k - i] for i in range(7) if k >= i) + sum(f[j - 1] * u[k - j] for j in (1, 2, 3) if k >= j)
    y = control.forced_response(as_state_space(g, f, 0.02), U=z).outputs
    assert np.allclose(y, u, atol=1e-10)
    static = as_state_space([2.5], [], 0.02)  # H = 1, no forces: a static gain
    assert static.nstates == 0 and float(np.asarray(static.D)[0, 0]) == 2.5


def test_margins_of_a_loop_solved_by_hand():
    # x+ = 1.2 x + u, z = x, u = k z with k = -0.5: the pole 1.2 + s k is stable for s in (0.4, 4.4)
    plant = control.ss(1.2, 1.0, 1.0, 0.0, 0.02)
    K = control.ss([], [], [], -0.5, 0.02)
    down, up = gain_margins(plant, K, tol_db=0.01)
    assert down == pytest.approx(-20 * math.log10(0.4), abs=0.02)
    assert up == pytest.approx(20 * math.log10(4.4), abs=0.02)
    # d periods of delay: x+ = 1.2 x - 0.5 x_(k-d), the roots of q^(d+1) - 1.2 q^d + 0.5: of modulus
    # 0.71 (d = 1) and at most 0.97 (d = 2): stable; d = 3 has a pair of modulus 1.06: unstable
    assert delay_margin(plant, K) == 2
    fig = loop_figures(plant, K)
    assert fig["stable"] and fig["delay_margin_periods"] == 2
    # T = P K / (1 - P K) = -0.5 / (q - 0.7): its peak is at q = 1, 0.5 / 0.3; S = 1 + T =
    # (q - 1.2) / (q - 0.7) peaks at q = -1, 2.2 / 1.7
    assert fig["t_inf"] == pytest.approx(0.5 / 0.3, rel=1e-3)
    assert fig["s_inf"] == pytest.approx(2.2 / 1.7, rel=1e-3)
    unstable = loop_figures(plant, control.ss([], [], [], -3.0, 0.02))
    assert not unstable["stable"] and math.isinf(unstable["t_inf"]) and unstable["delay_margin_periods"] == -1


def test_no_stable_shipped_loop_beats_the_bound():
    from cartpole_control.studies.local_loops import loop_rows

    rows = loop_rows([("true", 1.0, "point_mass"), ("true", 0.8, "point_mass")])
    assert {r["controller"] for r in rows} == {"sac", "hinf"}
    for r in rows:
        if r["stable"]:
            assert r["t_inf"] >= r["bound"] * (1 - 1e-3), r
        else:
            assert r["unstable_modes"] >= 1 and r["largest_eig"] > 1.0
    hinf = [r for r in rows if r["controller"] == "hinf"]
    assert all(r["stable"] for r in hinf)  # the shipped true-z H-infinity loops are stable
    import json

    json.dumps(rows, allow_nan=False)  # limits.json is strict JSON: no inf or nan


def test_the_sweep_table_shows_the_local_loop_on_sac_rows():
    from cartpole_sim.experiments.sweep_report import aggregate, markdown

    rec = {"fixation": 1.0, "sensor": "true", "controller": "sac", "pole_model": "point_mass", "seed": 0,
           "rewards": [500, 480], "steps": 980, "steps_per_s": 490.0}
    (cell,) = aggregate([rec])
    assert cell["bound"] == pytest.approx(1.055, abs=1e-3) and cell["sac_local_T"] is None  # unstable (reports/limits)
    md = markdown([cell], [], {"episodes": 2, "seeds": [0], "command": "x", "machine": "m", "wall_s": 1.0})
    assert "| 1.06 / unstable (local loop) |" in md


def test_a_probed_loop_gives_back_its_complementary_sensitivity():
    """The data check's arithmetic on a loop known exactly: x+ = 1.2 x + u, z = x, u = -0.5 z + r,
    so T = -0.5 / (q - 0.7) with ||T||inf 0.5 / 0.3; with measurement noise on z the fit still
    finds it within a few percent."""
    from cartpole_control.sysid.closed_loop import fir_hinf, fit_fir
    from cartpole_control.sysid.excitation import ProbedController, probe_sequence

    class Gain:
        def reset(self):
            pass

        def act(self, z):
            return -0.5 * z

    rng = np.random.default_rng(1)
    ctrl = ProbedController(Gain(), amplitude_n=0.5, seed=3)
    probes, outs = [], []
    for episode in range(1, 21):
        ctrl.reset()
        x, us = rng.normal(scale=0.05), []
        for _ in range(300):
            u = ctrl.act(x + 1e-3 * rng.normal())
            us.append(u)
            x = 1.2 * x + u
        r = probe_sequence(3, episode, 300, 0.5)
        probes.append(r)
        outs.append(np.array(us) - r)
    h = fit_fir(probes, outs, taps=60, skip=0)
    assert fir_hinf(h) == pytest.approx(0.5 / 0.3, rel=0.05)
    assert h[0] == pytest.approx(0.0, abs=0.02) and h[1] == pytest.approx(-0.5, abs=0.02)  # T = -0.5 q^-1 + ...


def test_lagged_regressors_of_an_episode_shorter_than_the_fir():
    from cartpole_control.sysid.closed_loop import lagged

    X = lagged(np.array([1.0, 2.0, 3.0]), taps=5)
    assert X.tolist() == [[1, 0, 0, 0, 0], [2, 1, 0, 0, 0], [3, 2, 1, 0, 0]]


def test_probe_data_rows_run_every_stable_loop_once_and_rerun_when_a_file_changes(tmp_path, monkeypatch):
    """The data check (local_loops_graph.data_rows) runs each stable loop's controller through
    the graph once, RGB included; a rerun reads the kept result, and a changed controller file
    runs again. The graph and the FIR fit are stand-ins here (the real ones run in the study)."""
    from cartpole_control.synthesis import hinf
    from cartpole_perception import estimator
    from cartpole_sim.experiments import local_loops_graph as g

    (tmp_path / "c").mkdir()
    ctrl = tmp_path / "c" / "hinf_rgb.json"
    ctrl.write_text("{}")
    cnn = tmp_path / "rgb.pt"
    cnn.write_bytes(b"weights")
    monkeypatch.setattr(hinf, "CONTROLLER_DIR", str(tmp_path / "c"))
    monkeypatch.setattr(estimator, "model_path", lambda sensor, l0: str(cnn))
    runs = []
    monkeypatch.setattr(g, "run_graph", lambda spec, timeout_s: runs.append((spec.sensor, spec.controller_params)))
    monkeypatch.setattr(g, "t_inf_from_bag", lambda bag, seed: 7.5)

    def rows():
        return [{"controller": "hinf", "sensor": "rgb", "l0": 1.0, "plant": "point_mass", "stable": True,
                 "hinf_file": "hinf_rgb.json"},
                {"controller": "hinf", "sensor": "rgb", "l0": 0.9, "plant": "point_mass", "stable": False,
                 "hinf_file": "hinf_rgb.json"}]

    first = rows()
    g.data_rows(first, str(tmp_path / "store"), episodes=3)
    assert [s for s, _ in runs] == ["rgb"] and runs[0][1]["probe_amplitude"] == g.PROBE_N
    assert first[0]["t_inf_from_data"] == 7.5 and "t_inf_from_data" not in first[1]
    again = rows()
    g.data_rows(again, str(tmp_path / "store"), episodes=3)
    assert len(runs) == 1 and again[0]["t_inf_from_data"] == 7.5
    ctrl.write_text('{"changed": 1}')
    g.data_rows(rows(), str(tmp_path / "store"), episodes=3)
    assert len(runs) == 2


def test_markov_parameters_are_the_impulse_response_and_the_fir_view_sees_what_a_fir_can():
    """closed_loop.markov_parameters is the unit-pulse response; fir_view of a loop whose mode
    decays within the taps is its ||T||inf, of a slow one less."""
    import control
    import numpy as np

    from cartpole_control.studies.local_loops import fir_view
    from cartpole_control.sysid.closed_loop import fir_hinf, markov_parameters

    A, B, C, D = np.array([[0.5]]), np.array([[1.0]]), np.array([[2.0]]), np.array([[0.3]])
    h = markov_parameters(A, B, C, D, 6)
    assert np.allclose(h, [0.3, 2.0, 1.0, 0.5, 0.25, 0.125])
    # a "plant" and a static "controller" whose loop is known: T = P K / (1 - P K)
    # closed-loop pole (positive feedback u = K z) pole + k: 0.3 decays within 200 taps, 0.999 not
    for pole, k, full in ((0.5, -0.2, True), (1.0, -0.001, False)):
        taps = 200
        P = control.ss([[pole]], [[1.0]], [[1.0]], [[0.0]], 0.02)
        K = control.ss([], [], [], [[k]], 0.02)
        view = fir_view(P, K, taps)
        T = control.feedback(P * K, 1, sign=1)
        # ||T||inf on fir_hinf's frequency grid, from the transfer function itself
        exact = np.abs(T(np.exp(1j * np.geomspace(1e-5, np.pi, 4000)))).max()
        assert (view == pytest.approx(exact, rel=1e-3)) == full, (pole, view, exact)


def test_taps_ablation_reads_the_kept_bags_and_writes_one_row_per_stable_loop(tmp_path, monkeypatch):
    import json

    from cartpole_sim.experiments import local_loops_graph as g

    cells = [{"plant": "point_mass", "sensor": "true", "l0": 1.0, "controller": "hinf", "t_inf": 6.4, "stable": True,
              "t_inf_fir": 6.1},
             {"plant": "point_mass", "sensor": "true", "l0": 0.9, "controller": "sac", "t_inf": None, "stable": False}]
    (tmp_path / "limits.json").write_text(json.dumps({"cells": cells}))
    (tmp_path / "probe_bags" / "hinf_true_l0_1.00").mkdir(parents=True)
    (tmp_path / "probe_bags" / "sac_true_l0_0.90").mkdir()
    monkeypatch.setattr(g, "t_inf_from_bag", lambda bag, seed, taps: 6.0 + taps / 1000 if taps < 450 else
                        (_ for _ in ()).throw(ValueError("few samples")))
    rows = g.taps_ablation(str(tmp_path), str(tmp_path))
    assert len(rows) == 1 and rows[0]["t_inf_from_data"] == {"200": 6.2, "300": 6.3, "450": None}
    text = (tmp_path / "fir_taps.md").read_text()
    assert "| point_mass | true | 1.0 | hinf | 6.40 | 6.10 | 6.20 | 6.30 | - |" in text
