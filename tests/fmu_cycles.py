"""Instantiate/free cycles of one FMU in a fresh fmpy process, and what they leave behind (test and benchmark helper).

``tests/test_fmu_robustness.py`` checks 200 cycles; ``benchmarks/instance_cycles.py`` prints 1,000.
"""

import subprocess
import sys

__all__ = ["instance_cycles"]

CHILD = r"""
import gc, os, sys, time
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
fmu, cycles, warm = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
md = read_model_description(fmu)
name = md.coSimulation.modelIdentifier
d = extract(fmu)
def rss_mib():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
def cycle(i):
    s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=name, instanceName=f"i{i}")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    if name != "ComanipBridge":  # its initialisation needs a HIL target: freed in initialisation mode
        s.exitInitializationMode()
        for k in range(5):
            s.doStep(currentCommunicationPoint=k * 1e-4, communicationStepSize=1e-4)
        s.terminate()
    s.freeInstance()
for i in range(warm):
    cycle(i)
gc.collect()
before, path, start = rss_mib(), len(sys.path), time.perf_counter()
for i in range(cycles):
    cycle(warm + i)
gc.collect()
print(name, rss_mib() - before, len(sys.path) - path, time.perf_counter() - start, before)
"""


def instance_cycles(fmu, cycles, warm=10, timeout=3600):
    """``fmu``'s instantiate, setup, initialise, 5 steps of 1e-4 s, terminate, free (the bridge: instantiate,
    setup, enter initialisation, free), ``cycles`` times after ``warm`` cycles, in a fresh fmpy process.

    Returns {"rss_mib": RSS growth over the cycles [MiB], "sys_path": growth of sys.path [entries],
    "seconds": their wall time [s], "rss_before_mib": RSS after the warm-up [MiB]}.
    """
    proc = subprocess.run([sys.executable, "-c", CHILD, str(fmu), str(cycles), str(warm)], capture_output=True,
                          text=True, timeout=timeout)
    if proc.returncode != 0:
        raise RuntimeError(f"{fmu}: {cycles} cycles ended with exit {proc.returncode}:\n{proc.stderr[-3000:]}")
    _, growth, paths, seconds, before = proc.stdout.split()
    return {"rss_mib": float(growth), "sys_path": int(paths), "seconds": float(seconds),
            "rss_before_mib": float(before)}
