"""Ctrl-C while the HIL bridge waits for its target at START, N times in a row: how many end cleanly at once.

Each run is ``comanip run --hil`` against a UDP socket that never answers (``timeout_s`` = 30 s); as
soon as the socket receives the bridge's first datagram (v1 START, or DCP's STC_register) the run gets
SIGINT.  Clean: exit status 130, exactly one line on stderr ("interrupted by SIGINT before the run
started"), no traceback, within 10 s (not the 30 s timeout), nothing in the output folder.

    python benchmarks/ctrl_c_at_start.py [--runs N] [--protocol 1|2]

Prints each run that was not clean and "clean: K of N"; exit 1 unless all N were clean.
"""

import argparse
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TIMEOUT_S = 30  # the bridge's timeout_s: a run that waits for it is not stopped by the signal
PROMPT_S = 10.0


def one_run(protocol, out):
    """(clean?, what happened) of one run."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as silent:  # a target that never answers
        silent.bind(("127.0.0.1", 0))
        port = silent.getsockname()[1]
        run = subprocess.Popen([sys.executable, "-m", "comanip", "run", "--hil", "--mode", "es", "--stop-time", "0.01",
                                "--no-plots", "--out", str(out), "--set", f"Controller.port={port}", "--set",
                                f"Controller.timeout_s={TIMEOUT_S}", "--set", f"Controller.protocol={protocol}"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            silent.settimeout(120)
            silent.recvfrom(2048)  # the bridge's START / STC_register: it is waiting now
            sent = time.monotonic()
            run.send_signal(signal.SIGINT)
            _, err = run.communicate(timeout=TIMEOUT_S + 30)
            elapsed = time.monotonic() - sent
        finally:
            if run.poll() is None:
                run.kill()
                run.wait()
    lines = err.strip().splitlines()
    clean = (run.returncode == 130 and len(lines) == 1 and "Traceback" not in err and elapsed < PROMPT_S
             and "interrupted by SIGINT before the run started" in lines[0] and not any(Path(out).iterdir()))
    return clean, f"exit {run.returncode} after {elapsed:.2f} s: {' | '.join(lines)[:300]}"


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=50)
    p.add_argument("--protocol", type=int, choices=(1, 2), default=2, help="1: v1 START, 2: DCP (default)")
    args = p.parse_args(argv)
    print(f"load average {os.getloadavg()[0]:.2f}; {args.runs} runs, protocol {args.protocol}", flush=True)
    clean = 0
    with tempfile.TemporaryDirectory(prefix="comanip_ctrl_c_") as tmp:
        for i in range(args.runs):
            out = Path(tmp) / f"run{i}"
            out.mkdir()
            ok, what = one_run(args.protocol, out)
            clean += ok
            if not ok:
                print(f"run {i + 1}: NOT clean: {what}", flush=True)
    print(f"clean: {clean} of {args.runs}")
    return 0 if clean == args.runs else 1


if __name__ == "__main__":
    sys.exit(main())
