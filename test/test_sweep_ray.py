"""The Ray backend with nodes that share nothing but the network (ray_backend.py, issue 36).

The fast tests check the pieces without Ray: provenance differences, the driver's bag inbox, the
code digest's coverage. The slow ones run a ray.cluster_utils.Cluster on this host whose worker
nodes have their own scratch directories (and, for the refused node, their own copy of the code).
"""
import os
import shutil
import threading
import time

import pytest

from cartpole_sim.experiments.ray_backend import (Inbox, ProvenanceMismatch, SCRATCH_ENV, bag_files,
                                                  check_provenance, provenance_differences)
from cartpole_sim.experiments.sweep import (SweepFailed, SweepOptions, cell_resources, failed_store, grid,
                                            package_dirs, rewards_from_bag, run_sweep, sweep_store)
from cartpole_sim.result_store import REPO_ROOT, source_files

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_provenance_differences_name_the_code_and_each_differing_file():
    driver = {"code": "aaa", "inputs": {"hinf_x.json": "111", "depth.pt": "222"}}
    assert provenance_differences(driver, driver) == []
    node = {"code": "bbb", "inputs": {"hinf_x.json": "999"}}
    diffs = provenance_differences(driver, node)
    assert diffs == ["code: driver aaa, node bbb", "depth.pt: driver 222, node missing",
                     "hinf_x.json: driver 111, node 999"]
    with pytest.raises(ProvenanceMismatch, match=r"node host/1234 refuses cell k: .*hinf_x.json: driver 111"):
        check_provenance("k", driver, node, "host/1234")
    check_provenance("k", driver, dict(driver), "host/1234")  # the same: no error


def test_inbox_writes_chunks_checks_them_and_refuses_a_damaged_bag(tmp_path):
    src = tmp_path / "node" / "bag"
    src.mkdir(parents=True)
    (src / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    payload = os.urandom(10_000)
    (src / "bag_0.mcap").write_bytes(payload)
    files = bag_files(str(src))
    inbox = Inbox(str(tmp_path / "driver"))
    inbox.progress("cell", "host/1", 42)
    assert inbox.running_steps() == {"cell": ("host/1", 42)}
    for off in range(0, len(payload), 3000):  # chunks of 3,000 bytes
        inbox.write("t1", "bag_0.mcap", off, payload[off:off + 3000])
    inbox.write("t1", "metadata.yaml", 0, (src / "metadata.yaml").read_bytes())
    dst = inbox.commit("t1", "cell", files)
    assert dst == str(tmp_path / "driver" / "cell") and bag_files(dst) == files
    assert inbox.running_steps() == {}  # a committed cell is no longer running
    inbox.write("t2", "bag_0.mcap", 0, payload[:5000])  # a transfer cut short
    with pytest.raises(ValueError, match="damaged or incomplete: .*bag_0.mcap"):
        inbox.commit("t2", "cell", files)
    assert bag_files(dst) == files  # the good bag is kept
    with pytest.raises(ValueError, match="leaves its bag"):
        inbox.write("t3", "../../escape", 0, b"x")


def test_the_code_digest_covers_every_module_of_the_packages():
    covered = set(source_files(package_dirs()))
    for pkg in ("cartpole_sim", "cartpole_perception", "cartpole_control"):
        for base, dirs, files in os.walk(os.path.join(REPO_ROOT, pkg)):
            dirs[:] = [d for d in dirs if d != "__pycache__"]
            for f in files:
                if f.endswith(".py"):
                    assert os.path.relpath(os.path.join(base, f), REPO_ROOT) in covered


def test_image_cells_ask_for_more_cpus_than_true_z_cells():
    true, depth = grid([1.0], ["true", "depth"], ["hinf"], [0], 1)
    assert cell_resources(true)["num_cpus"] < cell_resources(depth)["num_cpus"]
    assert cell_resources(true)["num_gpus"] == 0


def _cells():
    # four true-z H-infinity cells: two fixations, two seeds, a few episodes each
    return grid([1.0, 0.9], ["true"], ["hinf"], [0, 1], 3)


@pytest.fixture
def cluster(tmp_path, monkeypatch):
    """A head without CPUs (so no cell runs beside the driver) and whatever workers a test adds.
    The driver runs from tmp_path: Ray puts the driver's directory first on its workers'
    sys.path, and the repository there would shadow a node's own copy of the code."""
    ray = pytest.importorskip("ray")
    from ray.cluster_utils import Cluster

    monkeypatch.chdir(tmp_path)
    c = Cluster(initialize_head=True, head_node_args={"num_cpus": 0})
    yield c
    ray.shutdown()
    c.shutdown()


def _worker(cluster, tmp_path, name, **env):
    scratch = tmp_path / name
    scratch.mkdir()
    return cluster.add_node(num_cpus=1, env_vars={SCRATCH_ENV: str(scratch), **env}), scratch


@pytest.mark.slow  # about 1-2 minutes: run with -m slow
def test_bags_travel_back_from_nodes_with_their_own_directories(cluster, tmp_path):
    import ray

    scratches = [_worker(cluster, tmp_path, f"node{k}")[1] for k in (1, 2)]
    ray.init(address=cluster.address, include_dashboard=False, log_to_driver=False)
    bags = tmp_path / "driver_bags"
    remote = run_sweep(_cells(), str(tmp_path / "ray"), SweepOptions("ray"), bag_root=str(bags))
    assert [r["key"] for r in remote] == [c.key for c in _cells()]
    assert len(sweep_store(str(tmp_path / "ray")).load()) == 4
    for r in remote:
        assert r["bag"] == str(bags / r["key"])  # the driver-side path
        assert rewards_from_bag(r["bag"]) == r["rewards"]
        assert r["node"].split("/")[1] in {n["NodeID"][:8] for n in ray.nodes()}
    for s in scratches:
        assert os.listdir(s) == []  # the nodes' copies were removed once shipped
    local = run_sweep(_cells(), str(tmp_path / "local"), SweepOptions("local", workers=2))
    assert [r["rewards"] for r in remote] == [r["rewards"] for r in local]


@pytest.mark.slow
def test_a_node_with_a_different_shipped_controller_refuses_its_cells(cluster, tmp_path):
    import ray

    from cartpole_control.synthesis.hinf import controller_path

    # the node's own copy of the packages, one shipped controller changed
    copy = tmp_path / "node_code"
    for pkg in ("cartpole_sim", "cartpole_perception", "cartpole_control"):
        shutil.copytree(os.path.join(REPO_ROOT, pkg), copy / pkg,
                        ignore=shutil.ignore_patterns("__pycache__", "policies", "models"))
    changed = os.path.relpath(controller_path("true", 1.0), REPO_ROOT)
    with open(copy / changed, "a") as f:
        f.write("\n")
    _worker(cluster, tmp_path, "odd", PYTHONPATH=str(copy))
    ray.init(address=cluster.address, include_dashboard=False, log_to_driver=False)
    cells = grid([1.0], ["true"], ["hinf"], [0], 2)
    with pytest.raises(SweepFailed, match="1 cell"):
        run_sweep(cells, str(tmp_path / "ray"), SweepOptions("ray"), bag_root=str(tmp_path / "bags"))
    (failure,) = failed_store(str(tmp_path / "ray")).load().values()
    assert "refuses cell hinf_true_l0_1.00_seed0" in failure["error"]
    assert os.path.basename(changed) in failure["error"]
    assert sweep_store(str(tmp_path / "ray")).load() == {}


@pytest.mark.slow
def test_a_node_lost_mid_sweep_costs_no_cell_and_stores_none_twice(cluster, tmp_path):
    """Both workers are running a cell (steps reported, none finished) when one is removed: its
    cell is rerun on the other, and every cell is stored once, all by the surviving node."""
    import ray

    workers = [_worker(cluster, tmp_path, f"node{k}")[0] for k in (1, 2)]
    ray.init(address=cluster.address, include_dashboard=False, log_to_driver=False)
    out = str(tmp_path / "ray")
    cells = grid([1.0, 0.9], ["true"], ["hinf"], [0, 1], 10)  # 10 episodes: long enough to be cut
    seen = {"running": 0, "finished": 0}
    result = {}

    def sweep():
        result["records"] = run_sweep(
            cells, out, SweepOptions("ray"), bag_root=str(tmp_path / "bags"),
            on_result=lambda r: seen.__setitem__("finished", seen["finished"] + 1),
            on_progress=lambda steps: seen.__setitem__("running", steps))

    thread = threading.Thread(target=sweep)
    thread.start()
    t0 = time.monotonic()
    while not seen["running"] and time.monotonic() - t0 < 180:
        time.sleep(0.2)
    assert seen["running"] and not seen["finished"], seen
    cluster.remove_node(workers[1])
    thread.join(timeout=600)
    assert not thread.is_alive()
    assert [r["key"] for r in result["records"]] == [c.key for c in cells]
    with open(sweep_store(out).path) as f:
        assert len([line for line in f if line.strip()]) == 4  # every cell stored once
    assert {r["node"].split("/")[1] for r in result["records"]} == {workers[0].node_id[:8]}


@pytest.mark.slow
def test_ctrl_c_on_a_ray_driver_keeps_finished_cells_and_the_rerun_resumes(tmp_path):
    import json
    import subprocess
    import sys

    from interrupt_sweep import interrupt_after_first_cell

    cmd = [sys.executable, os.path.join(ROOT, "scripts", "sweep.py"), "--backend", "ray", "--fixations", "1.0",
           "0.9", "0.8", "--sensors", "true", "--controllers", "hinf", "--episodes", "3", "--out",
           str(tmp_path / "out"), "--bags", str(tmp_path / "bags"), "--store", str(tmp_path / "store")]
    store = sweep_store(str(tmp_path / "store"))
    first = interrupt_after_first_cell(cmd, store, wait_s=180, cwd=str(tmp_path))
    assert 1 <= len(first) < 3
    rc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=str(tmp_path))
    assert rc.returncode == 0, rc.stderr[-2000:]
    with open(store.path) as f:
        keys = [json.loads(line)["key"] for line in f]
    assert len(keys) == len(set(keys)) == 3  # no finished cell was run again
    for k, rec in first.items():
        assert store.load()[k] == rec
        assert os.path.isdir(rec["bag"])


@pytest.mark.slow
def test_a_cell_that_keeps_failing_is_retried_then_recorded_with_its_log(tmp_path, monkeypatch):
    from cartpole_sim.experiments.sweep import Cell

    monkeypatch.chdir(tmp_path)
    broken = tmp_path / "broken_controller.json"
    broken.write_text("{ not json")
    good, bad = Cell(1.0, "true", "hinf", 0, 2), Cell(1.0, "true", "hinf", 0, 2, controller_file=str(broken),
                                                       label="broken")
    with pytest.raises(SweepFailed, match="1 cell.*hinf_broken_true_l0_1.00_seed0"):
        run_sweep([good, bad], str(tmp_path / "ray"), SweepOptions("ray"), bag_root=str(tmp_path / "bags"))
    assert list(sweep_store(str(tmp_path / "ray")).load()) == [good.key]  # the other cell went on
    (failure,) = failed_store(str(tmp_path / "ray")).load().values()
    assert f"cell {bad.key} failed on node" in failure["error"]
    assert "nodes' output" in failure["error"]
    assert "hinf_controller: Expecting property name" in failure["error"]  # the node's own error, from its log


def test_ship_bag_sends_every_file_in_chunks_empty_ones_included(tmp_path):
    """ship_bag against an Inbox called directly (the remote calls' stand-in): a file of 2.5
    chunks, an empty file, and the transfer committed whole."""
    from unittest import mock

    from cartpole_sim.experiments import ray_backend

    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "bag_0.mcap").write_bytes(os.urandom(2500))
    (bag / "empty").write_bytes(b"")
    inbox = Inbox(str(tmp_path / "driver"))
    writes = []

    class Remote:  # inbox.<method>.remote(*args) -> the call's result, as ray.get would return it
        def __init__(self, fn):
            self.fn = fn

        def remote(self, *args):
            if self.fn.__name__ == "write":
                writes.append((args[1], args[2], len(args[3])))
            return self.fn(*args)

    actor = mock.Mock(write=Remote(inbox.write), commit=Remote(inbox.commit))
    with mock.patch.dict("sys.modules", {"ray": mock.Mock(get=lambda x: x)}):
        dst = ray_backend.ship_bag(actor, "cell", str(bag), chunk_bytes=1000)
    assert sorted(writes) == [("bag_0.mcap", 0, 1000), ("bag_0.mcap", 1000, 1000), ("bag_0.mcap", 2000, 500),
                              ("empty", 0, 0)]
    assert bag_files(dst) == bag_files(str(bag))
