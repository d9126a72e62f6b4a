"""SIGTERM and SIGINT at random moments of ``comanip run``, from process start to the end of the run: every
outcome must be clean.

Each run is ``comanip run --mode es --stop-time S --out DIR`` (every third one from a packed .ssp, so that an
archive's temporary folder is open too) in a TMPDIR of its own; it gets SIGTERM or SIGINT (alternately) at a
moment drawn uniformly from 0 to the wall time an undisturbed run takes (measured first).  With ``--load N``,
the second half of the runs has N busy processes beside it (one per core makes the machine's load N + its own).

Clean, whatever the moment:
* stopped by comanip (exit 130 or 143): one line on stderr naming the signal, no traceback; metrics.json, if
  the folder has one, says ``interrupted`` and lists only files that are there, with their size and SHA-256
  (or ``complete`` if the run had finished, and then every file is there and the line says so);
* ended by the signal before comanip handles it (the interpreter starting: killed by SIGTERM, or Python's own
  KeyboardInterrupt message for SIGINT, with no frame of comanip's in it): nothing written;
* done before the signal (exit 0): complete;
and in every case no temporary file or folder left (TMPDIR empty, no ``*.tmp-*`` in the output folder).

    python benchmarks/signal_stress.py [--runs 200] [--stop-time 1] [--load 2] [--seed 1]

Prints every outcome that is not clean, then the counts by outcome and "clean: K of N"; exit 1 unless all are.
"""

import argparse
import collections
import hashlib
import json
import os
import random
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

COMANIP = [sys.executable, "-m", "comanip"]
ROOT = Path(__file__).resolve().parents[1]  # the checkout: comanip's own frames are in it (an editable install)


def _python_start_up(err):
    """True if ``err`` is Python's own KeyboardInterrupt from its start-up: no frame of comanip's in it."""
    frames = [Path(f) for f in re.findall(r'File "([^"]+)"', err)]
    return err.rstrip().endswith("KeyboardInterrupt") and not any(ROOT in f.parents for f in frames if f.is_absolute())


def _run_command(out, stop_time, ssp):
    cmd = [*COMANIP, "run", "--mode", "es", "--stop-time", str(stop_time), "--out", str(out)]
    return cmd + (["--ssp", str(ssp)] if ssp else [])


def _judge(status, err, out, tmp):
    """(outcome, None if clean else why)."""
    lines = err.strip().splitlines()
    left = sorted(p.name for p in Path(tmp).iterdir())
    temps = sorted(p.name for p in Path(out).glob("*.tmp-*")) if Path(out).exists() else []
    if left or temps:
        return "temporary left", f"left {left + temps}"
    files = sorted(p.name for p in Path(out).iterdir()) if Path(out).exists() else []
    if "Traceback" in err and _python_start_up(err):
        return "ended in Python's start-up by SIGINT", (None if not files else f"it wrote {files}")
    if "Traceback" in err:
        return "traceback", err[-600:]
    metrics = Path(out) / "metrics.json"
    record = json.loads(metrics.read_text()) if metrics.exists() else None
    state = (record or {}).get("provenance", {}).get("status")
    if status in (-signal.SIGTERM, -signal.SIGINT):
        return "killed before comanip handled it", (None if not files else f"it wrote {files}")
    if status == 0:
        return "finished before the signal", (None if state == "complete" else f"exit 0 but metrics.json {state}")
    if status not in (130, 143):
        return f"exit {status}", f"exit {status}: {' | '.join(lines)[:300]}"
    name = "SIGINT" if status == 130 else "SIGTERM"
    if len(lines) != 1 or f"interrupted by {name}" not in lines[0] and "interrupted at t = " not in lines[0]:
        return "stopped, message wrong", f"stderr {lines!r}"
    if record is None:
        if files:
            return "stopped, files without a record", f"{files} but no metrics.json: {lines[0]}"
        if "nothing written" not in lines[0]:
            return "stopped, message wrong", f"nothing written, but it says: {lines[0]}"
        return "stopped before the run", None
    listed = record["provenance"].get("files", [])
    for f in listed:
        path = Path(out) / f["name"]
        if not path.exists() or hashlib.sha256(path.read_bytes()).hexdigest() != f["sha256"]:
            return "stopped, record wrong", f"metrics.json lists {f['name']}, which is not as recorded"
    if state == "complete":
        return "stopped after the run completed", (None if "complete" in lines[0] else f"says: {lines[0]}")
    if state != "interrupted":
        return "stopped, record wrong", f"metrics.json says {state!r}: {lines[0]}"
    return "stopped during the run", None


def _busy(n):
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=200)
    p.add_argument("--stop-time", type=float, default=1.0, metavar="S")
    p.add_argument("--load", type=int, default=2, metavar="N", help="busy processes beside the second half (0: none)")
    p.add_argument("--seed", type=int, default=1)
    args = p.parse_args(argv)
    rng = random.Random(args.seed)
    outcomes, bad = collections.Counter(), []
    busy = []
    with tempfile.TemporaryDirectory(prefix="comanip_signal_stress_") as root:
        root = Path(root)
        ssp = root / "comanip.ssp"
        subprocess.run([*COMANIP, "ssp", "pack", "--out", str(ssp)], check=True, capture_output=True)
        (root / "cal_tmp").mkdir()
        env = dict(os.environ, TMPDIR=str(root / "cal_tmp"))
        t0 = time.monotonic()
        subprocess.run(_run_command(root / "cal", args.stop_time, None), env=env, check=True, capture_output=True)
        span = time.monotonic() - t0
        print(f"load average {os.getloadavg()[0]:.2f}; an undisturbed run takes {span:.2f} s; {args.runs} runs, "
              f"the second half beside {args.load} busy processes", flush=True)
        try:
            for i in range(args.runs):
                if i == args.runs // 2 and args.load:
                    busy = _busy(args.load)
                    time.sleep(1.0)
                    span_note = f"(from here on beside {args.load} busy processes, load average "
                    print(span_note + f"{os.getloadavg()[0]:.2f})", flush=True)
                loaded = bool(busy)
                sig = signal.SIGTERM if i % 2 == 0 else signal.SIGINT
                delay = rng.uniform(0.0, span * (2.0 if loaded else 1.0))
                out, tmp = root / f"out{i}", root / f"tmp{i}"
                tmp.mkdir()
                env = dict(os.environ, TMPDIR=str(tmp))
                proc = subprocess.Popen(_run_command(out, args.stop_time, ssp if i % 3 == 2 else None), env=env,
                                        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
                time.sleep(delay)
                try:
                    proc.send_signal(sig)
                except ProcessLookupError:
                    pass
                _, err = proc.communicate(timeout=600)
                outcome, why = _judge(proc.returncode, err, out, tmp)
                outcomes[outcome + (" (loaded)" if loaded else "")] += 1
                if why is not None:
                    bad.append(i)
                    print(f"run {i} ({sig.name} at {delay:.3f} s{', loaded' if loaded else ''}): NOT clean: {outcome}: "
                          f"{why}", flush=True)
        finally:
            for b in busy:
                b.kill()
                b.wait()
    for outcome, n in sorted(outcomes.items()):
        print(f"{n:5d}  {outcome}")
    print(f"clean: {args.runs - len(bad)} of {args.runs}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
