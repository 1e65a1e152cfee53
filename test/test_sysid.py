"""System identification on generated data with a known answer, and budgets."""
import json
import os

import numpy as np
import pytest

from cartpole_control.sysid import arxhk, fullstate, n4sid
from cartpole_control.sysid.linear_model import LinearModel
from cartpole_control.sysid.trajectories import Trajectory, take_budget, total_samples
from cartpole_sim.plant.model import CartpoleParams, output_matrix, zoh_discretization
from cartpole_sim.plant.episode import EpisodeRules

L0 = 1.0


def linear_episodes(n_traj: int, seed: int = 0, noise_m: float = 0.0, fixation_m: float = L0,
                    process_noise: float = 0.0):
    """Episodes of the exact ZOH linearization under the paper's excitation (u ~ U[-10, 10]),
    with optional Gaussian measurement noise [m] and process noise (per state, per step)."""
    A, B = zoh_discretization(CartpoleParams())
    C = output_matrix(fixation_m)
    rules, rng = EpisodeRules(), np.random.default_rng(seed)
    out = []
    for _ in range(n_traj):
        x = rules.initial_state(rng)
        xs, us = [], []
        for _ in range(rules.max_steps):
            u = rng.uniform(-10, 10)
            xs.append(x)
            us.append(u)
            x = A @ x + B[:, 0] * u + process_noise * rng.standard_normal(4)
            if rules.failure(x) is not None:
                break
        xs.append(x)
        us.append(np.nan)
        xs = np.array(xs)
        z = xs @ C.ravel() + noise_m * rng.standard_normal(len(xs))
        out.append(Trajectory(xs, z, np.array(us)))
    return out


def truth(fixation_m: float = L0) -> LinearModel:
    A, B = zoh_discretization(CartpoleParams())
    return LinearModel(A, B, output_matrix(fixation_m))


def assert_close_sets(got, want, atol):
    """Every wanted root has a got root within atol (greedy match on sorted sets)."""
    got = list(np.asarray(got, complex))
    for w in np.asarray(want, complex):
        k = int(np.argmin([abs(g - w) for g in got]))
        assert abs(got[k] - w) < atol, (w, got)
        got.pop(k)


def test_fullstate_recovers_the_zoh_model_exactly_on_linear_data():
    m = fullstate.fit(linear_episodes(30), L0)
    t = truth()
    np.testing.assert_allclose(m.A, t.A, atol=1e-9)
    np.testing.assert_allclose(m.B, t.B, atol=1e-9)
    np.testing.assert_allclose(m.C, t.C)


@pytest.mark.parametrize("method", ["arxhk", "n4sid"])
@pytest.mark.parametrize("fixation", [1.0, 0.7])
def test_io_methods_are_exact_on_noise_free_linear_data(method, fixation):
    """z from the exact ZOH linearization: the identified poles, zeros and Markov parameters
    are the analytic ones (both methods are consistent without noise)."""
    trajs = linear_episodes(600, seed=1, fixation_m=fixation)
    m = (arxhk if method == "arxhk" else n4sid).fit(trajs)
    t = truth(fixation)
    assert_close_sets(m.poles(), t.poles(), atol=1e-3)
    assert_close_sets(m.zeros(), t.zeros(), atol=1e-2 * np.abs(t.zeros()).max())
    for k in range(20):
        got = (m.C @ np.linalg.matrix_power(m.A, k) @ m.B).item()
        want = (t.C @ np.linalg.matrix_power(t.A, k) @ t.B).item()
        assert abs(got - want) < 1e-3 * abs(want) + 1e-8, (k, got, want)


def test_n4sid_tolerates_measurement_noise():
    """With 10 um of measurement noise N4SID keeps the poles within 0.005 and the
    non-minimum-phase zero of l0 = 0.7 within 0.5%; ARXHK's least squares is biased by
    output noise (errors in the regressors), which test_arxhk_is_biased_by_output_noise pins."""
    t = truth(0.7)
    m = n4sid.fit(linear_episodes(600, seed=1, noise_m=1e-5, fixation_m=0.7))
    assert_close_sets(m.poles(), t.poles(), atol=5e-3)
    q = max(t.zeros(), key=abs)
    assert np.min(np.abs(m.zeros() - q)) < 5e-3 * abs(q)


def test_arxhk_is_biased_by_output_noise():
    """Documented behaviour, not a target: ARX least squares with noisy regressors is
    inconsistent, so ARXHK's poles move by more than N4SID's on the same data."""
    t = truth(0.7)
    data = linear_episodes(600, seed=1, noise_m=1e-5, fixation_m=0.7)
    err = {}
    for name, mod in (("arxhk", arxhk), ("n4sid", n4sid)):
        poles = mod.fit(data).poles()
        err[name] = max(np.min(np.abs(poles - p)) for p in t.poles())
    assert err["arxhk"] > 5 * err["n4sid"], err


def test_arx_is_exact_on_a_noise_free_low_order_system():
    g_z, g_u = arxhk.fit_arx(linear_episodes(100, seed=2), p=4)
    # z_t obeys the plant's characteristic polynomial: sum g_z = 1 + ... ; check the prediction
    trajs = linear_episodes(5, seed=3)
    for t in trajs:
        for i in range(4, len(t.z) - 1):
            pred = g_z @ t.z[i - 4:i][::-1] + g_u @ t.u[i - 4:i][::-1]
            assert abs(pred - t.z[i]) < 1e-8


def test_take_budget_gives_exactly_the_samples_asked():
    trajs = linear_episodes(50, seed=4)
    rng = np.random.default_rng(0)
    for budget in (100, 1000):
        got = take_budget(trajs, budget, rng)
        assert total_samples(got) == budget
    with pytest.raises(ValueError, match="hold "):
        take_budget(trajs, 10**6, rng)


def test_model_round_trip(tmp_path):
    m = fullstate.fit(linear_episodes(10), L0)
    m.save(tmp_path / "m.json")
    m2 = LinearModel.load(tmp_path / "m.json")
    np.testing.assert_array_equal(m.A, m2.A)
    assert m2.method == "fullstate" and m2.provenance["samples"] == m.provenance["samples"]


def test_collection_records_parts_resumes_and_names_the_rod_cell(tmp_path, domain_id):
    """One part of one episode on the rod through the graph; a rerun records nothing new."""
    from tqdm import tqdm

    from cartpole_control.sysid.collection import Collection, cell_dir, collect_cell, part_complete
    from cartpole_control.sysid.trajectories import from_bags

    out = str(tmp_path)
    assert cell_dir(out, "true", 0.9, "uniform_rod").endswith("true_l0_0.90_rod")
    assert not part_complete(str(tmp_path / "none"), 1)
    with tqdm(disable=True) as bar:
        plan = Collection(out, episodes=1, part_episodes=1, seed=0, domain_id=domain_id, pole_model="uniform_rod",
                          command="cmd")
        first = collect_cell(plan, "true", 0.9, bar)
        again = collect_cell(plan, "true", 0.9, bar)
    assert first["new_steps"] > 0 and again["new_steps"] == 0
    meta = json.load(open(os.path.join(first["dir"], "collection.json")))
    assert meta["pole_model"] == "uniform_rod" and meta["parts"] == 1 and meta["command"] == "cmd"
    assert len(from_bags([first["dir"]])) == 1 and os.path.isdir(os.path.join(first["dir"], "part_000"))
