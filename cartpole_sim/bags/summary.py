"""A recorded bag summarized as text: topics, types, counts, duration, episodes; the repair's
outcome. scripts/bag_info.py prints these; no ROS install needed (cartpole_sim/bags/reader.py)."""
from __future__ import annotations

import json
from collections.abc import Iterator

from cartpole_sim.bags.reader import BagReader, repair

JSON_KEYS = ("topics", "duration_s", "episodes", "messages", "truncated")  # and "run": run_info()


def repair_text(bag: str, report: dict) -> str:
    """One line on what repair(bag) did (its report: repaired, recovered, truncated, damaged_file)."""
    if not report["repaired"]:
        return f"{bag} is complete; nothing to repair"
    return (f"repaired {bag}: recovered {report['recovered']} messages "
            f"({'truncated file' if report['truncated'] else 'metadata.yaml missing'}); "
            f"damaged file kept as {report['damaged_file']}")


def info_lines(info: dict) -> list[str]:
    """BagReader.info() as lines: path, duration [s], messages, episodes, a truncation warning,
    and a line per topic (name, count, type), sorted by name."""
    lines = [f"bag:       {info['path']}",
             f"duration:  {info['duration_s']:.3f} s",
             f"messages:  {info['messages']}",
             f"episodes:  {info['episodes']}"]
    if info["truncated"]:
        lines.append("state:     TRUNCATED (recorder did not close it); read up to the last complete "
                     "chunk; run with --repair to rebuild metadata.yaml")
    lines.append("topics:")
    width = max((len(t) for t in info["topics"]), default=0)
    for name, t in sorted(info["topics"].items()):
        lines.append(f"  {name:<{width}}  {t['count']:>8}  {t['type']}")
    return lines


def run_lines(run: dict[str, str]) -> list[str]:
    """The run's record (BagReader.run_info: controller, sensor, l0, its parameters) as lines."""
    if not run:
        return []
    width = max(len(k) for k in run)
    return ["run:"] + [f"  {k:<{width}}  {v}" for k, v in run.items()]


def episode_lines(reader: BagReader) -> list[str]:
    """A line per recorded episode: its index, steps, end reason and frames."""
    return [f"  episode {ep.index}: {ep.steps} steps ({ep.reason}), {len(ep.stamp_ns)} frames"
            for ep in reader.episodes()]


def describe(bag: str, fix: bool = False, episodes: bool = False, json_line: bool = False) -> Iterator[str]:
    """The lines scripts/bag_info.py prints of the bag at `bag` (a rosbag2 directory or an .mcap
    file), each as soon as it is known: with `fix`, first the repair's line; the summary; with
    `episodes`, a line per episode; with `json_line`, last, the info's JSON_KEYS as one JSON
    line. FileNotFoundError when it is no bag."""
    if fix:
        yield repair_text(bag, repair(bag))
    reader = BagReader(bag)
    info = reader.info()
    run = reader.run_info()
    yield from info_lines(info)
    yield from run_lines(run)
    if episodes:
        yield from episode_lines(reader)
    if json_line:
        yield json.dumps({**{k: info[k] for k in JSON_KEYS}, "run": run})
