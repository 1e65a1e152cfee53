"""The package modules behind the tool scripts (bench, live bench and client, perception report,
ablation and training, bag_info): their plain logic, on made-up inputs; nothing long runs."""
import json
import os
import time
from types import SimpleNamespace

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


# ---- the loop benchmark ------------------------------------------------------------------------
def _bench_result(realtime: bool = True, memory: bool = True, hops: bool = True) -> dict:
    from cartpole_sim.experiments.stage_floor import floor_by_sensor

    stages = {"physics_step": 0.1, "render": 0.4, "cnn_depth": 0.5, "cnn_rgb": 2.0,
              "controller_hinf": 0.1, "controller_sac": 0.2}
    profile = {"total": 4.0, "resets": 0.5, "frame_to_force": 2.0, "sim_side": 1.5}
    res = {"machine": "test box", "fixation": 1.0, "episodes": 2, "seed": 0, "sac_trained": False,
           "stages": stages,
           "graph": {"depth/hinf": {"steps": 1000, "steps_per_s": 250.0, "mean_reward": 500.0,
                                    "profile_ms": profile}},
           "inprocess": {"depth/hinf": {"steps": 1000, "steps_per_s": 500.0, "mean_reward": 480.0}}}
    res["floor"] = {k: v for k, v in floor_by_sensor(stages).items() if k in res["graph"]}
    if hops:
        res["hop_floor_ms"] = {"point": 0.1, "wrench": 0.15, "joint_states": 0.2, "depth": 0.25, "rgb": 0.3}
        res["graph"]["depth/hinf"].update({"transport_ms_per_step": 1.4, "transport_floor_ms": 0.5})
    if realtime:
        res["realtime"] = {"sensor": "depth", "steps": 2000, "compute_ms": 1.0, "achieved_hz": 49.9,
                           "missed_periods": 3, "late_commands": 1,
                           "latency_ms": {"p50": 1.5, "p99": 4.25, "max": 9.0},
                           "summary": {"step_lag_ms": {"p99": 0.5, "max": 2.0}}}
    if memory:
        res["memory"] = {"sensor": "depth", "steps": 5000,
                         "processes": {"sim": {"peak_mib": 200, "after_warmup_mib": 190, "end_mib": 191,
                                               "growth_percent": 0.5},
                                       "perception": {"peak_mib": 300, "after_warmup_mib": 280, "end_mib": 287,
                                                      "growth_percent": 2.5}}}
    return res


def test_bench_markdown_has_every_section_and_the_figures_of_a_cell():
    from cartpole_sim.experiments.bench_report import markdown

    md = markdown(_bench_result())
    assert md.startswith("Machine: test box; l0 = 1.0; 2 episodes a cell, seed 0.")
    assert "untrained policy" in md
    # throughput: graph 250, in-process 500, ratio 0.50, floor 1.1 ms -> 909 steps/s, 4 - 1.1 ms beyond it
    assert "| depth | hinf | 250 | 500 | 0.50 | 909 | cnn_depth (45%) | 2.90 | 500 / 480 |" in md
    # profile: compute 1.1, transport 2.0 - 0.6, sim publish 1.5 - 0.5, resets 0.5; the largest is transport
    assert "| depth | hinf | 4.00 | 1.10 | 1.40 | 1.00 | 0.50 | transport_and_executors (35%) |" in md
    assert "missed periods 3, late commands 1" in md and "p99 4.25" in md
    assert "| perception | 300 | 280 | 287 | +2.50 |" in md
    # transport 1.4 ms a step against a three-hop floor of 0.5 ms
    assert "| depth | hinf | 1.40 | 0.50 | 2.80 |" in md and "depth 0.250" in md
    bare = markdown(_bench_result(realtime=False, memory=False, hops=False))
    assert "Realtime" not in bare and "Memory" not in bare and "Transport against" not in bare
    assert bare.count("| depth | hinf |") == 2


def test_bench_json_summary_takes_the_largest_growth_and_none_for_what_did_not_run():
    from cartpole_sim.experiments.bench_report import json_summary

    s = json_summary(_bench_result(), ["depth"], ["hinf"])
    assert s == {"graph_steps_per_s": {"depth": {"hinf": 250.0}}, "inprocess_steps_per_s": {"depth": {"hinf": 500.0}},
                 "realtime_missed": 3, "latency_ms_p99": 4.25, "memory_growth_percent": 2.5,
                 "hop_floor_ms": {"point": 0.1, "wrench": 0.15, "joint_states": 0.2, "depth": 0.25, "rgb": 0.3},
                 "transport_ms_per_step": {"depth": {"hinf": 1.4}}}
    bare = json_summary(_bench_result(realtime=False, memory=False), ["depth"], ["hinf"])
    assert bare["realtime_missed"] is None and bare["latency_ms_p99"] is None
    assert bare["memory_growth_percent"] is None


def test_bench_sizes_realtime_and_memory_runs_from_the_mean_episode_and_checks_its_spec():
    from cartpole_sim.experiments.bench import BenchSpec, episodes_for

    graph = {"depth/hinf": {"steps": 2000}}  # 4 episodes of 500 steps
    assert episodes_for(10_000, graph, "depth/hinf", 4) == 26  # 1.3 x 10000 / 500
    assert episodes_for(10, graph, "depth/hinf", 4) == 1
    assert episodes_for(1000, graph, "rgb/hinf", 4) == 13  # not run: 100 steps an episode assumed
    assert BenchSpec().sensors == ["true", "depth", "rgb"] and BenchSpec().controllers == ["hinf", "sac"]
    for bad in ({"episodes": 0}, {"stage_calls": 9}, {"realtime_steps": -1}, {"memory_steps": -1}):
        with pytest.raises(ValueError, match="--episodes"):
            BenchSpec(**bad)


def test_median_ms_times_each_call_after_the_warm_up():
    from cartpole_sim.experiments.stage_floor import median_ms

    calls = []
    ms = median_ms(lambda: (calls.append(1), time.sleep(0.003)), n=5, warmup=2)
    assert len(calls) == 7
    assert 3.0 <= ms < 100.0


def test_proc_memory_reads_this_process_and_samples_at_most_once_a_period():
    from cartpole_sim.runtime.proc_memory import MemorySampler, proc_status

    st = proc_status(os.getpid())
    assert st["VmRSS"] > 1000 and st["VmHWM"] >= st["VmRSS"]  # KiB: a Python with numpy is > 1 MiB
    assert proc_status(2 ** 22 + 12345) == {}  # above pid_max's default: no such process
    m = MemorySampler(period_s=3600.0)
    m({"me": os.getpid()})
    m({"me": os.getpid()})
    assert len(m.samples) == 1 and m.peak_kib["me"] >= st["VmRSS"] // 2
    assert m.report() == {}  # fewer than 3 samples
    fast = MemorySampler(period_s=0.0)
    for _ in range(3):
        fast({"me": os.getpid(), "gone": 2 ** 22 + 12345})
    r = fast.report()
    assert set(r) == {"me"} and r["me"]["peak_mib"] > 1


# ---- the live view's client and benchmark --------------------------------------------------------
def test_live_client_values_pick_the_compared_fields_by_type():
    from cartpole_sim.live.client import values

    wrench = SimpleNamespace(wrench=SimpleNamespace(force=SimpleNamespace(x=-2.5)))
    assert values("geometry_msgs/msg/WrenchStamped", wrench) == {"force_x": -2.5}
    image = SimpleNamespace(encoding="32FC1", height=2, width=3, step=12, data=b"abc")
    v = values("sensor_msgs/msg/Image", image)
    assert v["bytes"] == 3 and v["crc32"] == 891568578 and v["width"] == 3  # zlib.crc32(b"abc")
    assert values("std_msgs/msg/String", SimpleNamespace()) == {}


class _FakeSocket:
    def __init__(self) -> None:
        self.sent = []

    def send(self, text: str) -> None:
        self.sent.append(json.loads(text))


def test_live_client_subscribes_to_the_wanted_topics_and_counts_and_decodes_messages(tmp_path):
    import io

    from cartpole_sim.live.client import Client

    c = Client("127.0.0.1", 1, topics=["/a"])
    ws = _FakeSocket()
    c.on_text(ws, json.dumps({"op": "serverInfo", "name": "live"}))
    c.on_text(ws, json.dumps({"op": "advertise", "channels": [
        {"id": 7, "topic": "/a", "encoding": "json", "schemaName": "x", "schema": ""},
        {"id": 8, "topic": "/b", "encoding": "json", "schemaName": "x", "schema": ""}]}))
    assert ws.sent == [{"op": "subscribe", "subscriptions": [{"id": 1, "channelId": 7}]}]
    payload = json.dumps({"k": 1}).encode()
    frame = bytes([0x01]) + (1).to_bytes(4, "little") + (123).to_bytes(8, "little") + payload
    out = io.StringIO()
    c.on_binary(frame, out)
    c.on_binary(bytes([0x02]) + frame[1:], out)  # not messageData: ignored
    c.on_binary(bytes([0x01]) + (9).to_bytes(4, "little") + frame[5:], out)  # no such subscription
    assert c.counts == {"/a": 1} and c.nbytes == {"/a": len(payload)}
    assert json.loads(out.getvalue()) == {"topic": "/a", "log_time_ns": 123, "json": {"k": 1}}


def test_live_client_receive_raises_when_nothing_listens():
    from cartpole_sim.experiments.live_bench import free_port
    from cartpole_sim.live.client import receive

    with pytest.raises(OSError):
        receive("127.0.0.1", free_port(), duration_s=1.0, connect_timeout_s=0.0)


def test_live_bench_spec_checks_its_flags_and_an_rgb_sensor_renders_both_images():
    from cartpole_sim.experiments.live_bench import LiveBenchSpec

    assert LiveBenchSpec(sensor="rgb").images == "both" and LiveBenchSpec().images == "depth"
    g = LiveBenchSpec(sensor="true", episodes=3, domain_id=5).graph_spec()
    assert (g.sensor, g.episodes, g.domain_id, g.live) == ("true", 3, 5, False)
    with pytest.raises(ValueError, match="--runs"):
        LiveBenchSpec(runs=0)
    with pytest.raises(ValueError, match="--fixation"):
        LiveBenchSpec(fixation_m=1.5)
    with pytest.raises(ValueError, match="unknown"):
        LiveBenchSpec(client="some")


def test_live_bench_medians_lines_and_client_counts():
    from cartpole_sim.runtime import protocol as proto
    from cartpole_sim.experiments.live_bench import client_counts, medians, run_line

    rows = [{"live": False, "steps_per_s": s} for s in (100.0, 300.0, 200.0)] + \
           [{"live": True, "steps_per_s": s} for s in (90.0, 180.0, 170.0)]
    assert medians(rows) == (200.0, 170.0)
    counts = client_counts({"messages": {proto.DEPTH_TOPIC: 40, "/x": 2}, "receiving_s": 1.5},
                           {"forwarded": {proto.DEPTH_TOPIC: 41}, "missed": 0})
    assert counts["client_depth_frames"] == 40 and counts["client_messages"] == 42
    assert counts["live_forwarded_depth"] == 41 and counts["live_throttled_depth"] is None
    row = {"live": True, "steps_per_s": 512.34, "steps": 1000, "mean_reward": 500.0, **counts}
    assert run_line(0, row) == ("run 1 with --live: 512.3 steps/s (1000 steps, reward 500.0, client: 40 depth "
                                "frames of 42 messages)")


# ---- the perception report, ablation and training ---------------------------------------------------
def _report_row(closed_loop: bool = True) -> dict:
    row = {"fixation": 0.9, "modality": "rgb", "nrmse_percent": 0.1234, "paper_nrmse_percent": 0.25,
           "rmse_mm": 1.234, "bias_mm": -0.05, "max_abs_mm": 9.87, "infer_ms": 1.5,
           "infer_ms_by_threads": {"1": 1.4, "4": 0.61}, "dataset_size": 40000, "epochs": 40, "train_time_s": 1800}
    if closed_loop:
        row["closed_loop"] = {"rmse_mm": 0.8, "rho_lag1": 0.71, "white_fraction": 0.5}
    return row


def test_perception_table_has_a_column_per_extra_thread_count_and_dashes_without_a_closed_loop():
    from cartpole_sim.experiments.perception_report import table

    lines = table([_report_row(), _report_row(closed_loop=False)], [1, 4]).splitlines()
    assert "infer ms (4 threads)" in lines[0] and lines[1].count("---") == 13
    assert lines[2] == ("| 0.9 | rgb | 0.123 | 0.25 | 1.23 | -0.05 | 9.9 | 0.80 | 0.71 | 0.50 | 1.50 | 0.61 | "
                        "40000 x 40, 30 |")
    assert "| - | - | - |" in lines[3]
    assert all(len(line.split("|")) == len(lines[0].split("|")) for line in lines)


def test_closed_loop_row_of_white_and_of_slow_errors():
    from cartpole_sim.experiments.perception_report import MAX_LAG, closed_loop_row

    rng = np.random.default_rng(0)
    z = [rng.uniform(-0.5, 0.5, 1000) for _ in range(2)]
    white = [{"z": zi, "z_hat": zi + 1e-3 * rng.standard_normal(len(zi))} for zi in z]
    row, rho, steps = closed_loop_row(white)
    assert steps == 2000 and row["episodes"] == 2 and len(rho) == MAX_LAG + 1
    assert row["rmse_mm"] == pytest.approx(1.0, rel=0.1) and abs(row["rho_lag1"]) < 0.1
    assert row["white_fraction"] > 0.8
    slow = [{"z": zi, "z_hat": zi + 1e-3 * np.sin(np.arange(len(zi)) / 100)} for zi in z]
    row, _, _ = closed_loop_row(slow)
    assert row["rho_lag1"] > 0.9 and row["white_fraction"] < 0.1


def test_report_spec_and_training_meta():
    from cartpole_perception.estimator import model_path
    from cartpole_sim.experiments.perception_report import ReportSpec, training_meta

    with pytest.raises(ValueError, match="--images"):
        ReportSpec(images=9)
    with pytest.raises(ValueError, match="--threads"):
        ReportSpec(threads=[0])
    assert training_meta("depth", 0.33) == {"train_test_rmse_mm": None, "dataset_size": None, "epochs": None,
                                            "train_time_s": None, "arch": None}
    if not os.path.exists(os.path.splitext(model_path("depth", 1.0))[0] + ".json"):
        pytest.skip("no shipped depth l0=1.0 model metadata")
    meta = training_meta("depth", 1.0)
    assert meta["dataset_size"] > 0 and meta["epochs"] > 0 and meta["arch"] in ("roi", "paper_code")


def test_report_figures_are_written(tmp_path):
    from cartpole_sim.experiments.perception_report import MAX_LAG
    from cartpole_sim.experiments.perception_figures import plot_closed_loop, plot_error_maps

    rng = np.random.default_rng(1)
    h, th = rng.uniform(-0.6, 0.6, 300), rng.uniform(-0.26, 0.26, 300)
    poses = {"h": h, "theta": th, "z": h, "z_hat": h + 1e-3 * rng.standard_normal(300)}
    rows = [_report_row(), {**_report_row(), "modality": "depth", "fixation": 1.0}]
    figs = [{"poses": poses, "rho": np.linspace(1, 0, MAX_LAG + 1), "steps": 1000}] * 2
    plot_error_maps(rows, figs, str(tmp_path / "maps.png"))
    plot_closed_loop(rows, figs, str(tmp_path / "cl.png"))
    for name in ("maps.png", "cl.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_ablation_variants_change_only_their_fields_and_files_are_named_by_cell():
    from cartpole_perception.ablation import VARIANTS, AblationSpec, base_config, dataset_dir, model_file, \
        variant_config

    base = base_config(10, 3)
    assert (base.batch_size, base.lr, base.schedule, base.seed, base.epochs) == (64, 1e-3, "cosine", 3, 10)
    for name, changes in VARIANTS.items():
        cfg = variant_config(name, 10, 3).__dict__
        assert {k: v for k, v in cfg.items() if base.__dict__[k] != v} == \
               {k: v for k, v in changes.items() if base.__dict__[k] != v}, name
    spec = AblationSpec(fixation_m=0.9, modality="rgb", images=500, epochs=3, seed=2)
    assert dataset_dir("/d", spec) == "/d/rgb_l0_0.90_n500_seed2"
    assert model_file("/w", spec, "roi") == "/w/rgb_l0_0.90_n500_roi_e3.pt"
    with pytest.raises(ValueError, match="--fixation"):
        AblationSpec(fixation_m=0.0)
    with pytest.raises(ValueError, match="variants"):
        AblationSpec(variants=["nope"])


def test_ablation_table_of_the_committed_rows_is_the_committed_table(tmp_path):
    from cartpole_perception.ablation import TABLE_CAPTION, load_rows, table

    store = os.path.join(ROOT, "reports", "perception", "ablation.jsonl")
    if not os.path.exists(store):
        pytest.skip("no committed ablation")
    rows = load_rows(store)
    assert len(rows) == sum(1 for _ in open(store))
    with open(os.path.join(ROOT, "reports", "perception", "ablation.md")) as f:
        assert f.read() == TABLE_CAPTION + "\n\n" + table(list(rows.values())) + "\n"
    assert load_rows(str(tmp_path / "none.jsonl")) == {}


def test_train_cells_paths_device_check_and_run_record(tmp_path):
    import torch

    from cartpole_perception.estimator import model_path
    from cartpole_perception.train_cells import PAPER_BUDGET, check_device, model_out, record_run

    assert model_out("depth", 0.8) == model_path("depth", 0.8)
    assert model_out("rgb", 0.8, "/m") == "/m/rgb_l0_0.80.pt"
    check_device("cpu")
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match="CUDA"):
            check_device("cuda:1")
    meta = tmp_path / "m.json"
    meta.write_text(json.dumps({"test_rmse_mm": 0.4}))
    record_run(str(meta), "python scripts/train_perception.py", 7, "cpu")
    got = json.loads(meta.read_text())
    assert got["test_rmse_mm"] == 0.4 and got["seed"] == 7 and got["paper_budget"] == PAPER_BUDGET
    assert got["command"] == "python scripts/train_perception.py" and got["device_name"]


# ---- bag_info's summary ----------------------------------------------------------------------------
def test_bag_summary_lines():
    from cartpole_sim.bags.summary import describe, info_lines, repair_text

    info = {"path": "b", "duration_s": 1.23456, "messages": 12, "episodes": 2, "truncated": True,
            "topics": {"/z": {"count": 10, "type": "T/Z"}, "/a_long": {"count": 2, "type": "T/A"}}}
    lines = info_lines(info)
    assert lines[:4] == ["bag:       b", "duration:  1.235 s", "messages:  12", "episodes:  2"]
    assert lines[4].startswith("state:     TRUNCATED") and lines[5] == "topics:"
    assert lines[6:] == ["  /a_long         2  T/A", "  /z" + " " * 13 + "10  T/Z"]
    assert "TRUNCATED" not in "".join(info_lines({**info, "truncated": False}))
    assert repair_text("b", {"repaired": False}) == "b is complete; nothing to repair"
    assert repair_text("b", {"repaired": True, "recovered": 5, "truncated": True, "damaged_file": "f.damaged"}) == \
        "repaired b: recovered 5 messages (truncated file); damaged file kept as f.damaged"
    with pytest.raises(FileNotFoundError):
        list(describe(os.path.join(ROOT, "test")))  # a directory, not a bag
