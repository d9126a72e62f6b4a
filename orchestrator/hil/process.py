"""``comanip target`` as a child process on a free loopback port: the HIL benchmark's and the tests' harness.

Started with ``python -m comanip target --port 0``; the address is read from its
first lines.  Always ended by whoever starts it (``stop``, ``kill`` or ``with``).
"""

import json
import re
import signal
import subprocess
import sys
import threading
import time

__all__ = ["TargetProcess"]


class TargetProcess:
    """``comanip target`` (with ``--dcp`` among ``args``: the DCP slave) as a child process on a free loopback port.

    ``host, port`` are read from its first line; its output lines are collected
    in ``lines``.  Always end it: ``stop()`` (SIGTERM, then SIGKILL) or
    ``kill()``, or use it as a context manager.
    """

    def __init__(self, *args, host="127.0.0.1", ready_timeout=30.0):
        cmd = [sys.executable, "-m", "comanip", "target", "--host", host, "--port", "0", *args]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1)
        self.lines = []
        self._cond = threading.Condition()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        try:
            m = self.wait_for(r"controller on udp (\S+) ", ready_timeout)
            self.wait_for(r"^ready$", ready_timeout)
        except BaseException:
            self.kill()
            raise
        addr = m.group(1)
        host_part, _, port = addr.rpartition(":")
        self.host, self.port = host_part.strip("[]"), int(port)

    def _read(self):
        for line in self.proc.stdout:
            with self._cond:
                self.lines.append(line.rstrip("\n"))
                self._cond.notify_all()
        with self._cond:
            self.lines.append(None)  # end of output
            self._cond.notify_all()

    def mark(self):
        """The number of output lines so far (for ``wait_for(..., since=mark)``)."""
        with self._cond:
            return len(self.lines)

    def wait_for(self, pattern, timeout=10.0, since=0):
        """The first output line from line ``since`` on that matches ``pattern`` (re.search), within ``timeout`` s."""
        rx = re.compile(pattern)
        deadline = time.monotonic() + timeout
        with self._cond:
            i = since
            while True:
                while i < len(self.lines):
                    line = self.lines[i]
                    if line is None:
                        raise RuntimeError(f"comanip target ended without printing {pattern!r}:\n" + self.output)
                    m = rx.search(line)
                    if m:
                        return m
                    i += 1
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError(f"comanip target did not print {pattern!r} within {timeout} s:\n" + self.output)
                self._cond.wait(left)

    @property
    def output(self):
        return "\n".join(line for line in list(self.lines) if line is not None)

    def stop(self, timeout=10.0):
        """SIGTERM and wait (SIGKILL if it does not end); returns the exit status."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._reader.join(timeout)
        return self.proc.returncode

    def kill(self):
        """SIGKILL and wait (the board dies)."""
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait()
        self._reader.join(10.0)
        return self.proc.returncode

    def counters(self):
        """The counters the target printed at exit (after ``stop``)."""
        return self._json_line("counters: ")

    def chaos_injected(self):
        return self._json_line("chaos injected: ")

    def _json_line(self, prefix):
        for line in self.lines:
            if line is not None and line.startswith(prefix):
                return json.loads(line[len(prefix):])
        raise RuntimeError(f"comanip target printed no {prefix!r} line:\n" + self.output)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()
        return False
