"""The tests' HIL harness: ``comanip run`` in a child process, a target killed mid-run.

``TargetProcess`` (``comanip target`` as a child process) is comanip's own
(``comanip.orchestrator.hil.process``, the HIL benchmark uses it too).
"""

import subprocess
import sys
import time

from comanip.orchestrator.hil.process import TargetProcess

__all__ = ["HIL_REFERENCE_STOP", "TargetProcess", "comanip_run", "kill_target_mid_run"]

HIL_REFERENCE_STOP = 0.3  # s of the paper scenario in the HIL tests' in-process reference (tests/conftest.py): 3,000
# steps, 30 controller cycles of both phases (the bit-for-bit property needs no more)


def comanip_run(*args, timeout=300):
    """``comanip run ARGS`` in a child process, its output captured."""
    return subprocess.run([sys.executable, "-m", "comanip", "run", *args], capture_output=True, text=True,
                          timeout=timeout)


def kill_target_mid_run(target, out, timeout_s, stepping, *run_args, settle_s=0.0):
    """``comanip run --hil`` (E/S, 10 s) against ``target``, which is killed once its output matches
    ``stepping`` (and ``settle_s`` later): (the run's exit status, its stderr, seconds from the kill
    to the run's end).  Both processes are ended in any case."""
    cmd = [sys.executable, "-m", "comanip", "run", "--hil", "--mode", "es", "--stop-time", "10",
           "--no-plots", "--out", str(out), "--set", f"Controller.port={target.port}",
           "--set", f"Controller.timeout_s={timeout_s}", *run_args]
    run = None
    try:
        run = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        target.wait_for(stepping, 60)
        time.sleep(settle_s)
        target.kill()
        killed = time.monotonic()
        _, err = run.communicate(timeout=60)
        return run.returncode, err, time.monotonic() - killed
    finally:
        target.kill()
        if run is not None and run.poll() is None:
            run.kill()
            run.wait()
