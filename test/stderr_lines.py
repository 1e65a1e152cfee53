"""A process's stderr read on a thread (for tests that wait for a line while it runs)."""
import threading


class StderrLines:
    """A process's stderr read on a thread, so that a chatty process never blocks on a full
    pipe; ``wait_for`` returns once a line containing a text has been read."""

    def __init__(self, p):
        self.lines, self.cond = [], threading.Condition()
        self.thread = threading.Thread(target=self._read, args=(p.stderr,), daemon=True)
        self.thread.start()

    def _read(self, stream):
        for line in stream:
            with self.cond:
                self.lines.append(line)
                self.cond.notify_all()

    def wait_for(self, text, timeout_s):
        with self.cond:
            ok = self.cond.wait_for(lambda: any(text in line for line in self.lines), timeout_s)
        assert ok, f"no line with {text!r} in {timeout_s} s: {''.join(self.lines)[-2000:]}"

    def text(self):
        self.thread.join(timeout=30)
        return "".join(self.lines)
