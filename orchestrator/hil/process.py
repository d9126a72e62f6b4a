"""``comanip target`` as a child process on a free loopback port: the HIL benchmark's and the tests' harness.

Started with ``python -m comanip target --port 0``; the address is read from its
first lines.  Always ended by whoever starts it (``stop``, ``kill`` or ``with``).
``DcpMasterProcess`` is a DCP master in a child process on a fixed port (as DCPLib's
example master), to kill mid-run and start again.
"""

import json
import re
import signal
import subprocess
import sys
import threading
import time

__all__ = ["TargetProcess", "DcpMasterProcess", "free_udp_port"]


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


_MASTER_SCRIPT = """
import math, sys
from comanip.controller.interface import CONTROLLER_INPUTS, CONTROLLER_OUTPUTS
from comanip.hil_link import comanip_dcp as cd
host, port, local_port, steps = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
from comanip.plant.time_grid import MACRO_STEP as h
desc = cd.controller_description(CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, h, host, port)
link = cd.DcpLink(host, port, 2.0, 1, 0, desc, list(CONTROLLER_INPUTS), list(CONTROLLER_OUTPUTS), local_port=local_port)
link.start(0.0)
k = 0
while steps < 0 or k < steps:
    link.step(k, k * h, h, math.pi / 6, 2 * math.pi / 3, 0.0, 0.0)
    k += 1
    if k == 100:
        print("stepping", flush=True)
print("stopped" if link.stop() else "not stopped", flush=True)
"""


def free_udp_port(host="127.0.0.1"):
    """A UDP port free on ``host`` now."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


class DcpMasterProcess:
    """The bridge's DCP master (``DcpLink``, NRT) in a child process bound to ``local_port``, driving ``target``.

    It steps until killed (``steps`` < 0) or ``steps`` steps and then stops and deregisters; it prints
    ``stepping`` after 100 steps and ``stopped`` (or ``not stopped``) at the end.  Always end it (``kill``,
    ``finish``).
    """

    def __init__(self, target, local_port, steps=-1):
        self.proc = subprocess.Popen([sys.executable, "-c", _MASTER_SCRIPT, target.host, str(target.port),
                                      str(local_port), str(steps)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     text=True)

    def wait_stepping(self):
        """Block until it has made 100 steps; False if it ended first."""
        return self.proc.stdout.readline().strip() == "stepping"

    def finish(self, timeout=60.0):
        """(exit status, stdout, stderr) once it has ended by itself."""
        out, err = self.proc.communicate(timeout=timeout)
        return self.proc.returncode, out, err

    def kill(self):
        """SIGKILL and wait (a master that crashed); returns the monotonic time of the kill."""
        killed = time.monotonic()
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait()
        return killed
