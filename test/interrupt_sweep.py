"""Test helper: start a sweep script, Ctrl-C it once its first cell is stored (test_sweep.py,
test_sweep_ray.py: a rerun must then resume without running that cell again)."""
import signal
import subprocess
import time


def interrupt_after_first_cell(cmd: list[str], store, wait_s: float, cwd: str | None = None) -> dict:
    """Run `cmd`, send SIGINT as soon as `store` (a sweep ResultStore) holds a record, assert the
    script exits 130; returns the records stored by then."""
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=cwd,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        t0 = time.monotonic()
        while not store.load() and time.monotonic() - t0 < wait_s:
            time.sleep(0.2)
        assert store.load(), f"no cell finished within {wait_s} s"
        p.send_signal(signal.SIGINT)
        assert p.wait(timeout=60) == 130
    finally:
        if p.poll() is None:
            p.kill()
    return store.load()
