"""Resident memory of running processes, sampled from /proc (Linux), and its growth.

``MemorySampler`` is a run_graph monitor (cartpole_sim/runtime/graph.py): called with the graph's
{name: pid} as it runs, it records each process's VmRSS at most once a second and its peak
(VmHWM); ``report`` gives peak, after warm-up and end [MiB] and the growth between them [%].
"""
from __future__ import annotations

import time


def proc_status(pid: int) -> dict[str, int]:
    """VmRSS and VmHWM [KiB] of a process from /proc/<pid>/status ({} when it is gone)."""
    out = {}
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith(("VmRSS:", "VmHWM:")):
                    k, v = line.split(":")
                    out[k] = int(v.split()[0])
    except OSError:
        pass
    return out


class MemorySampler:
    """VmRSS / VmHWM of a set of processes from /proc, at most once a second."""

    def __init__(self, period_s: float = 1.0) -> None:
        self.period_s = period_s
        self.t0, self.last = time.monotonic(), float("-inf")
        self.samples: list[tuple[float, dict[str, int]]] = []  # (t [s] from creation, {name: rss [KiB]})
        self.peak_kib: dict[str, int] = {}

    def __call__(self, pids: dict[str, int]) -> None:
        now = time.monotonic()
        if now - self.last < self.period_s:
            return
        self.last = now
        rss = {}
        for name, pid in pids.items():
            st = proc_status(pid)
            if "VmRSS" in st:
                rss[name] = st["VmRSS"]
                self.peak_kib[name] = max(self.peak_kib.get(name, 0), st.get("VmHWM", 0))
        self.samples.append((now - self.t0, rss))

    def report(self, warmup_fraction: float = 0.1) -> dict[str, dict[str, float]]:
        """Per process: peak_mib, after_warmup_mib (the first sample at warmup_fraction of the
        sampled time), end_mib (the last sample by 95% of it: the very last may catch a node
        exiting) and growth_percent from the one to the other. {} with fewer than 3 samples."""
        if len(self.samples) < 3:
            return {}
        t_end = self.samples[-1][0]
        warm = next(s for t, s in self.samples if t >= warmup_fraction * t_end)
        end = [s for t, s in self.samples if t <= 0.95 * t_end][-1]
        return {name: {"peak_mib": self.peak_kib.get(name, 0) / 1024, "after_warmup_mib": warm[name] / 1024,
                       "end_mib": end[name] / 1024,
                       "growth_percent": 100.0 * (end[name] - warm[name]) / warm[name]}
                for name in end if name in warm and warm[name] > 0}
