"""The state-basis study behind Tab. 2's full-state column (cartpole_control/studies/basis_study.py)."""
import json

import numpy as np
import pytest

from cartpole_control.studies.basis_study import BASES, basis_markdown, basis_rows, plant_in_basis, tab2_angles
from cartpole_control.synthesis.limits import discrete_plant


def frequency_response(m, w):
    z = np.exp(1j * w)
    return complex((m.C @ np.linalg.solve(z * np.eye(m.A.shape[0]) - m.A, m.B))[0, 0])


def test_every_basis_is_the_same_force_to_z_map():
    exact = discrete_plant(0.9)
    for basis in BASES:
        m = plant_in_basis(0.9, basis)
        assert m.A.shape == (4, 4) and m.provenance["basis"] == basis
        for w in (1e-3, 0.1, 1.0, 3.0):
            g = complex(np.squeeze(exact(np.exp(1j * w))))
            assert frequency_response(m, w) == pytest.approx(g, rel=1e-6)
    assert not np.allclose(plant_in_basis(0.9, "physical").A, plant_in_basis(0.9, "reachable").A)
    with pytest.raises(ValueError, match="basis"):
        plant_in_basis(0.9, "balanced")


def test_the_same_plant_and_weights_stabilize_different_angles_in_different_bases():
    """The finding the README reports: on the exact plant at l0 = 1.0 with the true-z weights,
    the reachable form's design holds a larger initial angle than the physical basis's (coarse
    bisection, 4 steps: 1.88 vs 5.62 deg when measured)."""
    rows = basis_rows([1.0], {"true z": (0.01, 1.0)}, ("physical", "reachable"), iterations=4)
    angle = {r["basis"]: r["angle_deg"] for r in rows}
    assert all(r["stable_with_true"] and r["hinf_T"] >= 1.0 for r in rows)
    assert angle["physical"] < 3.0 < angle["reachable"]


def test_markdown_puts_tab2s_identified_designs_beside_the_exact_ones_on_their_weights():
    control_results = {"rows": [
        {"table": "tab2", "sensor": "true", "method": "fullstate", "fixation": 1.0, "max_angle_deg": 2.56},
        {"table": "tab2", "sensor": "true", "method": "n4sid", "fixation": 1.0, "max_angle_deg": 7.12},
        {"table": "tab2", "sensor": "depth", "method": "fullstate", "fixation": 1.0, "max_angle_deg": 3.18},
        {"table": "fig4", "sensor": "true", "method": "n4sid", "fixation": 1.0, "max_angle_deg": 1.0}]}
    refs = tab2_angles(json.loads(json.dumps(control_results)))
    assert refs == {"identified full-state model": {1.0: 2.56}, "N4SID model": {1.0: 7.12}}
    rows = [{"fixation": 1.0, "weights": w, "epsilon": e, "nu": n, "basis": b, "angle_deg": a}
            for w, e, n in (("true z", 0.01, 1.0), ("images", 1.0, 10.0))
            for b, a in (("physical", 2.6), ("reachable", 6.0))]
    md = basis_markdown(rows, refs).splitlines()
    assert md[0] == ("| l0 | weights (eps, nu) | exact, physical | exact, reachable | "
                     "identified full-state model | N4SID model |")
    assert md[2] == "| 1.0 | true z (0.01, 1) | 2.60 | 6.00 | 2.56 | 7.12 |"
    assert md[3] == "| 1.0 | images (1, 10) | 2.60 | 6.00 | - | - |"
    rows[3].update(gamma=None, stable_with_true=False)  # images, reachable: no controller
    rows[2].update(gamma=5e5, stable_with_true=False)
    assert basis_markdown(rows).splitlines()[3] == "| 1.0 | images (1, 10) | unstable | no controller |"
