"""Exit stress: run many short comanip processes and count the ones that do not end cleanly.

Not part of the test suite (tests/test_exit_stress.py runs a ~50-process version).
Written for issue 13 item 1: a process that loaded the FMUs used to abort at exit
with "corrupted double-linked list" (exit 134), after its work was done.  Cause:
pythonfmu 0.7.0's wrapper releases its static PyState twice at exit, the second
time after it was freed (see fmus/native/process_exit.c).

    python benchmarks/exit_stress.py            # 500 + 200 + 200 processes, one at a time
    python benchmarks/exit_stress.py --quick    # 60 + 30 + 30
    python benchmarks/exit_stress.py --jobs 2 --kinds failing-parameter
    python benchmarks/exit_stress.py --kinds many-libraries --count many-libraries=300

Whether the stray write lands on malloc's free lists, and whether a later free()
then trips over it, depends on the heap layout at exit, which depends on
everything the process did before: the size and order of the environment, the
paths in argv, whether stderr is a file or a pipe, the hash seed.  In plain runs
the abort is rare (0 in the 900 runs of the default counts here, before the
fix); in some layouts it is frequent.  --env-pad N puts a variable of N bytes
first in each child's environment, --env-pad-step S gives run i S * i more
bytes (a scan over layouts), --out DIR makes {out} one fixed folder.  Before the
fix, on the machine this was written on (Debian 12, glibc 2.36, Python 3.11.7,
numpy 2 with its libgfortran), this aborted in about 1 run in 3:

    python benchmarks/exit_stress.py --kinds failing-parameter --env-pad 2944 --out /tmp/crash/x

Another machine needs its own scan (--env-pad-step 16 --out ...) to find such a layout.

Per kind it prints: runs, exit-status histogram, abnormal exits (death by a
signal, status 134 or 139, stderr with an abort text), unexpected exit statuses,
wall time.  Exit status: 0 if every run ended with its expected status and no
abnormal exit, else 1.

The commands are in KINDS below: adjust them there (module paths, options).
"{out}" in a command is replaced by a fresh, empty folder for each run.
"""

import argparse
import collections
import os
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
PY = sys.executable

# name: (command, expected exit status, full count, --quick count, description)
KINDS = {
    "failing-parameter": (
        [PY, "-m", "comanip", "run", "--stop-time", "0.05", "--no-plots", "--set", "Controller.T0=0.02",
         "--out", "{out}"],
        2, 500, 60, "comanip run, es refused by the controller FMU at initialisation (one error line, exit 2)"),
    "short-run": (
        [PY, "-m", "comanip", "run", "--stop-time", "0.05", "--no-plots", "--out", "{out}"],
        0, 200, 30, "comanip run, both modes, 0.05 s"),
    "bench": (
        [PY, "-m", "comanip.orchestrator.cosim.bench", "--stop-time", "0.2", "--repeat", "1", "--no-libcosim",
         "--no-before"],
        0, 200, 30, "comanip.orchestrator.cosim.bench, 0.2 s"),
    # not run by default: 15 copies of each FMU (60 shim + wrapper pairs) in one fmpy process, none unloaded
    "many-libraries": (
        [PY, str(Path(__file__).resolve()), "--child-many-libraries", "15", "{out}"],
        0, 300, 30, "60 FMU copies loaded in one process (child mode of this script)"),
}
DEFAULT_KINDS = ("failing-parameter", "short-run", "bench")

ABORT_TEXTS = ("corrupted", "double free", "Fatal Python", "free(): ", "malloc(): ", "munmap_chunk",
               "Segmentation fault", "Aborted")
ABORT_STATUSES = (134, 139)  # SIGABRT / SIGSEGV as a shell reports them


@dataclass
class Run:
    kind: str
    returncode: int
    stderr: str
    seconds: float

    @property
    def abnormal(self):
        return (self.returncode < 0 or self.returncode in ABORT_STATUSES
                or any(t in self.stderr for t in ABORT_TEXTS))

    def describe(self):
        status = f"signal {-self.returncode}" if self.returncode < 0 else f"exit {self.returncode}"
        tail = " | ".join(self.stderr.strip().splitlines()[-3:])
        return f"{status}: {tail[-400:]}"


PAD_VARIABLE = "COMANIP_PAD"


def environment(pad=0):
    env = {PAD_VARIABLE: "x" * pad} if pad else {}  # first, as a shell puts a variable set on its command line
    env.update((k, v) for k, v in os.environ.items() if k != PAD_VARIABLE)
    paths = [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
    if str(REPO) not in paths:  # this checkout's packages, also when comanip is pip-installed from elsewhere
        env["PYTHONPATH"] = os.pathsep.join([str(REPO)] + paths)
    env.pop("PYTHONMALLOC", None)
    return env


def run_once(kind, pad=0, timeout=600, out=None):
    command = KINDS[kind][0]
    if out:  # a fixed folder (one run at a time): its path is part of the heap layout too
        shutil.rmtree(out, ignore_errors=True)
        os.makedirs(out)
    else:
        out = tempfile.mkdtemp(prefix="comanip_exit_stress_")
    try:
        argv = [c.replace("{out}", out) for c in command]
        start = time.perf_counter()
        # stderr into a file, as a shell redirection does (a pipe gives another heap layout)
        with tempfile.TemporaryFile(prefix="comanip_exit_stress_stderr_") as err:
            try:
                code = subprocess.run(argv, cwd=REPO, env=environment(pad), stdout=subprocess.DEVNULL, stderr=err,
                                      timeout=timeout).returncode
                note = ""
            except subprocess.TimeoutExpired:
                code, note = -9, f"\ntimeout after {timeout} s"
            err.seek(0)
            text = err.read().decode(errors="replace") + note
        return Run(kind, code, text, time.perf_counter() - start)
    finally:
        shutil.rmtree(out, ignore_errors=True)


def run_kind(kind, count, jobs=1, progress=None, pad=0, pad_step=0, out=None):
    """Run ``count`` processes of ``kind`` (``jobs`` at a time); returns (runs, wall seconds).

    Run i gets an environment padding of ``pad + pad_step * i`` bytes."""
    start = time.perf_counter()
    runs = []
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        for run in pool.map(lambda i: run_once(kind, pad + pad_step * i, out=out), range(count)):
            runs.append(run)
            if progress:
                progress(kind, len(runs), count, run)
    return runs, time.perf_counter() - start


def summary(kind, runs, wall):
    expected = KINDS[kind][1]
    histogram = collections.Counter(r.returncode for r in runs)
    abnormal = [r for r in runs if r.abnormal]
    unexpected = [r for r in runs if not r.abnormal and r.returncode != expected]
    lines = [f"{kind}: {len(runs)} runs, exit statuses {dict(sorted(histogram.items()))} (expected {expected}), "
             f"abnormal {len(abnormal)}, unexpected status {len(unexpected)}, wall {wall:.1f} s "
             f"({wall / max(len(runs), 1):.2f} s/run)"]
    for r in (abnormal + unexpected)[:5]:
        lines.append(f"    {r.describe()}")
    return "\n".join(lines), len(abnormal), len(unexpected)


def _progress(kind, done, count, run):
    if sys.stderr.isatty():
        sys.stderr.write(f"\r{kind}: {done}/{count}")
        if done == count:
            sys.stderr.write("\n")
    if run.abnormal:
        sys.stderr.write(f"\n{kind} run {done}: ABNORMAL {run.describe()}\n")


def many_libraries_child(copies, folder):
    """Child mode: load ``copies`` extracted copies of each FMU with fmpy, instantiate and initialise, exit."""
    import zipfile

    import numpy as np
    from comanip.orchestrator.cosim.master import fmi2_callbacks
    from comanip.orchestrator.fmu_build import fmu_paths
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave

    np.linalg.solve(np.eye(50) + 0.1, np.ones(50))  # OpenBLAS up, as in a comanip run
    kept = []
    for name, path in fmu_paths().items():
        md = read_model_description(str(path))
        with zipfile.ZipFile(path) as z:
            for k in range(copies):
                unzipped = Path(folder) / f"{name}_{k}"
                z.extractall(unzipped)
                slave = FMU2Slave(guid=md.guid, unzipDirectory=str(unzipped), modelIdentifier=name,
                                  instanceName=f"{name}{k}")
                messages = []
                callbacks = fmi2_callbacks(f"{name}{k}", messages)
                slave.instantiate(callbacks=callbacks)
                if name != "ComanipBridge":  # the bridge needs a HIL target to initialise
                    slave.setupExperiment(startTime=0.0)
                    slave.enterInitializationMode()
                    slave.exitInitializationMode()
                kept.append((slave, callbacks, messages))
    return 0


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the small counts (a smoke test)")
    parser.add_argument("--kinds", default=",".join(DEFAULT_KINDS),
                        help=f"comma-separated, of {', '.join(KINDS)} (default: %(default)s)")
    parser.add_argument("--count", action="append", default=[], metavar="KIND=N", help="override a count")
    parser.add_argument("--env-pad", type=int, default=0, metavar="BYTES",
                        help="add a variable of BYTES bytes to each child's environment (heap layout)")
    parser.add_argument("--env-pad-step", type=int, default=0, metavar="BYTES",
                        help="run i gets BYTES * i more bytes of padding (a scan over heap layouts)")
    parser.add_argument("--out", metavar="DIR", help="use this folder (emptied before each run) as {out}; --jobs 1")
    parser.add_argument("--jobs", type=int, default=1, choices=(1, 2), help="processes at a time (default 1)")
    parser.add_argument("--child-many-libraries", nargs=2, metavar=("COPIES", "FOLDER"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child_many_libraries:
        return many_libraries_child(int(args.child_many_libraries[0]), args.child_many_libraries[1])

    if args.out and args.jobs != 1:
        parser.error("--out needs --jobs 1")
    kinds = [k.strip() for k in args.kinds.split(",") if k.strip()]
    unknown = [k for k in kinds if k not in KINDS]
    if unknown:
        parser.error(f"unknown kind(s) {unknown}; known: {list(KINDS)}")
    counts = {k: KINDS[k][3 if args.quick else 2] for k in kinds}
    for item in args.count:
        k, _, n = item.partition("=")
        if k not in counts or not n.isdigit():
            parser.error(f"--count {item}: expected KIND=N with KIND one of {kinds}")
        counts[k] = int(n)

    # the FMUs once, before timing (build_fmus only rebuilds what changed)
    subprocess.run([PY, "-c", "from comanip.orchestrator.fmu_build import build_fmus; build_fmus()"], cwd=REPO,
                   env=environment(), check=True)
    print(f"exit stress in {REPO} ({PY}), {args.jobs} process(es) at a time"
          + (f", environment padding {args.env_pad} + {args.env_pad_step} * i bytes"
             if args.env_pad or args.env_pad_step else ""))
    failures = 0
    for kind in kinds:
        runs, wall = run_kind(kind, counts[kind], args.jobs, _progress, args.env_pad, args.env_pad_step, args.out)
        text, abnormal, unexpected = summary(kind, runs, wall)
        print(text, flush=True)
        failures += abnormal + unexpected
    print("PASS: no abnormal exit" if failures == 0 else f"FAIL: {failures} run(s) abnormal or unexpected")
    return 0 if failures == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
