"""The perception node as a real process: shipped CNNs in the graph, bad images, missing models."""
import json
import os
import signal
import subprocess
import sys

import numpy as np
import pytest

from cartpole_perception.estimator import model_path
from cartpole_sim.bags.reader import BagReader
from cartpole_sim.runtime.graph import GraphSpec, graph_env, run_graph

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def model_test_rmse_m(sensor: str, l0: float) -> float:
    with open(os.path.splitext(model_path(sensor, l0))[0] + ".json") as f:
        return json.load(f)["test_rmse_mm"] / 1e3


@pytest.mark.parametrize("sensor", ["depth", "rgb"])
def test_node_turns_sim_images_into_z_within_tolerance(tmp_path, domain_id, sensor):
    """Sim -> image -> perception process -> /cartpole/fixation, recorded: every frame gets a
    z, stamped with its image, and the RMSE against the true z of the recorded state is within
    1.5x the model's held-out test RMSE (the poses here are the ones an episode visits)."""
    bag = str(tmp_path / "bag")
    res = run_graph(GraphSpec(controller="excitation", sensor=sensor, fixation=1.0, episodes=6,
                              domain_id=domain_id, bag=bag), timeout_s=240)
    assert res["lockstep_timeouts"] == 0
    # the perception node's counters reach the run's result
    assert res["perception_stats"]["rejected_images"] == 0
    assert res["perception_stats"]["published"] >= res["steps"]
    eps = BagReader(bag).episodes()
    state = np.concatenate([e.state for e in eps])
    z = np.concatenate([e.z for e in eps])
    assert len(z) >= res["steps"]
    assert np.all(np.isfinite(z)), "a frame without a fixation estimate"
    z_true = state[:, 0] + 1.0 * np.sin(state[:, 2])
    rmse = float(np.sqrt(np.mean((z - z_true) ** 2)))
    assert rmse < 1.5 * model_test_rmse_m(sensor, 1.0), (rmse, model_test_rmse_m(sensor, 1.0))


def test_bad_images_are_rejected_counted_and_survived(tmp_path, domain_id):
    stats = tmp_path / "stats.json"
    node = subprocess.Popen([sys.executable, "-m", "cartpole_perception.perception_node", "--ros-args",
                             "-p", "sensor:=depth", "-p", "fixation:=1.0", "-p", f"stats_path:={stats}"],
                            env=graph_env(domain_id), cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        helper = subprocess.run([sys.executable, os.path.join(ROOT, "test", "publish_images.py"), "1.0"],
                                env=graph_env(domain_id), cwd=ROOT, capture_output=True, text=True, timeout=90)
        assert helper.returncode == 0, helper.stderr
        out = json.loads(helper.stdout.strip().splitlines()[-1])
        assert node.poll() is None, "the perception node died on a bad image"
    finally:
        node.send_signal(signal.SIGTERM)
        _, err = node.communicate(timeout=30)
    good = str(out["bad"] + 1)
    assert set(out["got"]) == {good}, out  # only the good image produced a z
    assert abs(out["got"][good] - out["z_true"]) < 4 * model_test_rmse_m("depth", 1.0)
    counts = json.loads(stats.read_text())
    assert counts["rejected_images"] == out["bad"] == 10 and counts["published"] == 1, counts
    assert "rejected image (1 so far)" in err and "encoding 32FC1" in err, err  # later ones throttled


def test_missing_model_fails_at_start_naming_path_and_command(domain_id):
    p = subprocess.run([sys.executable, "-m", "cartpole_perception.perception_node", "--ros-args",
                        "-p", "sensor:=rgb", "-p", "fixation:=0.55"],
                       env=graph_env(domain_id), cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert p.returncode == 2
    assert "rgb_l0_0.55.pt" in p.stderr and "scripts/train_perception.py --fixations 0.55" in p.stderr, p.stderr
