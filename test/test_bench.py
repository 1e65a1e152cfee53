"""The loop benchmark (cartpole_sim/experiments/bench.py, scripts/bench.py): the floor arithmetic, the
memory growth, and a small real run of the script."""
import json
import os
import subprocess
import sys

import pytest

from cartpole_sim.runtime.proc_memory import MemorySampler
from cartpole_sim.experiments.stage_floor import floor_by_sensor
from cartpole_sim.runtime.step_profile import split_profile, step_profile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_floor_sums_the_stages_of_each_sensor_and_names_the_largest():
    stages = {"physics_step": 0.1, "render": 0.4, "cnn_depth": 1.5, "cnn_rgb": 2.0,
              "controller_hinf": 0.01, "controller_sac": 0.2}
    f = floor_by_sensor(stages)
    assert f["true/hinf"]["floor_ms"] == pytest.approx(0.11)
    assert f["true/sac"]["slowest"] == "controller_sac"
    assert f["rgb/sac"]["floor_ms"] == pytest.approx(0.1 + 0.4 + 2.0 + 0.2)
    assert f["depth/hinf"]["slowest"] == "cnn_depth"
    assert f["depth/hinf"]["slowest_share"] == pytest.approx(1.5 / 2.01)


def test_step_profile_parts_add_up_and_name_the_largest_overhead():
    summary = {"steps": 1000, "wall_s": 2.0, "stepping_wall_s": 1.8, "latency_ms": {"mean": 1.2}}
    p = step_profile(summary)
    assert p["total"] == pytest.approx(2.0) and p["resets"] == pytest.approx(0.2)
    assert p["sim_side"] == pytest.approx(2.0 - 0.2 - 1.2)
    stages = {"physics_step": 0.1, "render": 0.4, "cnn_depth": 0.5, "cnn_rgb": 2.0,
              "controller_hinf": 0.1, "controller_sac": 0.2}
    sp = split_profile(p, stages, "depth", "hinf")
    assert sp["compute"] == pytest.approx(0.1 + 0.4 + 0.5 + 0.1)
    assert sp["transport_and_executors"] == pytest.approx(1.2 - 0.6)
    assert sp["sim_publish_and_executor"] == pytest.approx(0.6 - 0.5)
    assert sp["compute"] + sp["transport_and_executors"] + sp["sim_publish_and_executor"] + sp["resets"] == pytest.approx(2.0)
    assert sp["largest_overhead"] == "transport_and_executors"


def test_memory_growth_is_from_warm_up_to_near_the_end():
    m = MemorySampler()
    # 0..100 s: perception grows from 100 to 110 MiB after warm-up; the last sample (a node
    # exiting) is ignored
    m.samples = [(float(t), {"perception": 1024 * (100 + max(0, t - 10) / 9), "sim": 2048})
                 for t in range(0, 101)]
    m.samples[-1] = (100.0, {"perception": 10, "sim": 10})
    r = m.report()
    assert r["sim"]["growth_percent"] == pytest.approx(0.0)
    assert r["perception"]["growth_percent"] == pytest.approx(100 * (85 / 9) / 100, rel=1e-6)


def test_a_small_run_writes_the_report_and_the_json_line(tmp_path, spare_domain_id):
    p = subprocess.run([sys.executable, os.path.join(ROOT, "scripts", "bench.py"), "--sensors", "true",
                        "--controllers", "hinf", "--episodes", "1", "--stage-calls", "10", "--hop-trips", "50", "--realtime-steps", "0",
                        "--memory-steps", "0", "--domain-id", str(spare_domain_id), "--out", str(tmp_path), "--json"],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    line = json.loads(p.stdout.strip().splitlines()[-1])
    assert line["graph_steps_per_s"]["true"]["hinf"] > 50
    assert line["inprocess_steps_per_s"]["true"]["hinf"] > 50
    assert (tmp_path / "bench.md").read_text().count("| true | hinf |") == 3  # throughput, profile, transport
    assert set(line["hop_floor_ms"]) == {"point", "wrench", "joint_states", "depth", "rgb"}
    assert line["transport_ms_per_step"]["true"]["hinf"] > 0
    saved = json.loads((tmp_path / "bench.json").read_text())
    prof = saved["graph"]["true/hinf"]["profile_ms"]
    # frame -> force comes from message stamps, the total from the wall clock: a step holds its
    # own loop latency and the sim's side, and the first episode's start costs a reset
    assert 0 < prof["frame_to_force"] < prof["total"] and prof["resets"] > 0 and prof["sim_side"] > 0
    assert saved["graph"]["true/hinf"]["mean_reward"] == 500.0  # the shipped controller balances
