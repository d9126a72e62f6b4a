"""50 short comanip processes must each end with their own exit status and no abort (issue 13, item 1).

pythonfmu 0.7.0's wrapper wrote into its freed PyState at exit, which corrupted
malloc's free lists; a later free() in libgfortran's destructor then aborted
("corrupted double-linked list", exit 134) in some heap layouts.  The FMU shim
now releases that state at exit before the wrapper can (fmus/native/process_exit.c).  The first
test is the small version of benchmarks/exit_stress.py, which runs 900 processes and can scan heap layouts;
the second looks for the stray write itself, with valgrind.
"""

import importlib.util
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.optional import unavailable

REPO = Path(__file__).parent.parent
STRESS = REPO / "benchmarks" / "exit_stress.py"
COUNTS = {"failing-parameter": 30, "short-run": 20}


def _stress_module():
    spec = importlib.util.spec_from_file_location("exit_stress", STRESS)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
@pytest.mark.parametrize("kind", list(COUNTS))
def test_processes_exit_cleanly(fmus, kind):
    stress = _stress_module()
    expected = stress.KINDS[kind][1]
    runs, _ = stress.run_kind(kind, COUNTS[kind], jobs=2)
    assert len(runs) == COUNTS[kind]
    bad = [r.describe() for r in runs if r.abnormal or r.returncode != expected]
    assert not bad, f"{len(bad)} of {len(runs)} {kind} runs did not exit {expected} cleanly: {bad[:3]}"
    if kind == "failing-parameter":  # the run really failed where it should, with its one line
        assert all("parameter T0 = 0.02 is out of range" in r.stderr for r in runs), runs[0].stderr


def _freed_memory_errors(log):
    """valgrind error records (from its log) about an access to freed memory."""
    records, current = [], []
    for line in log.splitlines():
        body = line.split("== ", 1)[1] if line.startswith("==") and "== " in line else line
        if not body.strip():
            if current:
                records.append("\n".join(current))
            current = []
        else:
            current.append(body)
    records.append("\n".join(current))
    return [r for r in records if r.startswith("Invalid ") and " free'd" in r]


@pytest.mark.slow
def test_no_access_to_freed_memory_at_exit(fmus, tmp_path):
    """The cause itself, in every run (the abort needs an unlucky heap layout): under valgrind, a process
    that loaded the FMUs touches no freed block.  pythonfmu's wrapper used to: "Invalid read of size 4 at
    finalizePythonInterpreter ... _dl_fini ... exit; 8 bytes inside a block of size 128 free'd by operator
    delete in __run_exit_handlers; alloc'd in pythonfmu::createInstance", once per FMU."""
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        unavailable("valgrind is not installed (Debian: apt-get install valgrind)")
    log = tmp_path / "valgrind.log"
    cmd = [valgrind, "--error-limit=no", "--num-callers=20", f"--log-file={log}", sys.executable, "-m",
           "comanip", "run", "--stop-time", "0.01", "--mode", "es", "--no-plots",
           "--set", "Controller.T0=0.02", "--out", str(tmp_path / "out")]
    run = subprocess.run(cmd, cwd=REPO, env=dict(os.environ, PYTHONMALLOC="malloc"), capture_output=True,
                         text=True, timeout=600)
    assert run.returncode == 2 and "parameter T0 = 0.02 is out of range" in run.stderr, run.stderr[-2000:]
    text = log.read_text()
    assert "ERROR SUMMARY" in text, text[-2000:]  # valgrind ran the interpreter itself, not a launcher script
    errors = _freed_memory_errors(text)
    assert not errors, f"{len(errors)} access(es) to freed memory, the first:\n{errors[0]}"
