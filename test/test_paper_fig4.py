"""Fig. 4 by the paper's protocol (cartpole_sim/experiments/paper_fig4.py): the target check, the curves,
and one real point on generated data."""
import pytest

from cartpole_sim.experiments import paper_fig4 as f4
from cartpole_control.sysid.cell_data import CellData
from cartpole_control.studies.result_cache import ResultCache
from test_sysid import linear_episodes


def _rows(rewards_by_budget, sensor="true", l0=1.0, method="arxhk"):
    return [{"sensor": sensor, "fixation": l0, "method": method, "samples": b, "reward": r, "angle_deg": 1.0}
            for b, rs in rewards_by_budget.items() for r in rs]


def test_the_target_needs_a_positive_median_by_1000_and_10_percent_by_5000():
    held = _rows({100: [0, 0, 0], 1000: [0, 50, 200], 5000: [460, 480, 500], 20000: [480, 500, 500]})
    late = _rows({100: [0, 0, 0], 1000: [0, 0, 10], 5000: [460, 480, 500], 20000: [480, 500, 500]})
    slow = _rows({100: [0, 0, 0], 1000: [0, 50, 200], 5000: [300, 400, 440], 20000: [480, 500, 500]})
    never = _rows({1000: [0, 0, 0], 5000: [0, 0, 0], 20000: [0, 0, 0]})
    got = [f4.fig4_targets(r, [("true", 1.0)])[0] for r in (held, late, slow, never)]
    assert [t["held"] for t in got] == [True, False, False, False]
    assert not got[1]["positive_by_1000"] and got[1]["within_10pct_by_5000"]
    assert got[2]["positive_by_1000"] and not got[2]["within_10pct_by_5000"]
    assert f4.fig4_targets(_rows({1000: [1.0]}), [("true", 1.0)]) == []  # budgets missing: not judged
    assert f4.curves(held + _rows({1000: [7]}, method="n4sid"), "true", 1.0, "n4sid", "reward") == {1000: [7]}


def test_a_point_on_generated_data_is_cached_and_scores_zero_without_enough_samples(tmp_path):
    cell = CellData("linear", linear_episodes(300, seed=4), "digest-fig4-test")
    cache = ResultCache(str(tmp_path / "fig4.jsonl"))
    few = f4.fig4_point(cache, cell, "true", 1.0, "arxhk", 30, 0, order=20, trials=2)  # < 2p rows
    assert not few["stable"] and few["reward"] == 0.0 and few["angle_deg"] == 0.0
    ok = f4.fig4_point(cache, cell, "true", 1.0, "arxhk", 5000, 0, order=20, trials=2)
    assert ok["stable"] and ok["reward"] > 0 and ok["angle_deg"] > 0
    assert f4.fig4_point(cache, cell, "true", 1.0, "arxhk", 5000, 0, order=20, trials=2) == ok  # cached
    with pytest.raises(FileNotFoundError):
        f4.protocol_orders(str(tmp_path / "missing.json"))
