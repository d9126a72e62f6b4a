"""OMSimulator: the packed .ssp's 10 s (100,000 steps at 1e-4 s) in its CLI and its Python API, timed.

Not part of the test suite (tests/test_hosts_omsimulator.py checks the results).  Each configuration
runs ``--repeat`` times, one after the other; printed per configuration: the median and range of
the wall time and of the CPU time (user + sys of the OMSimulator process) [s].  Configurations:

* ``cli``, ``api``: the archive as ``comanip ssp pack`` writes it (every output declares
  ``dependencies=""``: no algebraic loop);
* ``cli-no-deps``, ``api-no-deps``: the same FMUs with the attribute removed, as pythonfmu writes
  them: every output depends on every input, and OMSimulator solves a loop (KINSOL) after each step;
* ``comanip``: ``comanip run --scheme jacobi --mode es --no-plots``, our own master, the same system.

    python benchmarks/omsimulator_runs.py                  # 3 runs of each
    python benchmarks/omsimulator_runs.py --repeat 8 --configs cli,cli-no-deps

OMSimulator is built (or found) as the tests do it (tests/omsimulator_support.py, the pytest cache).
Every run is checked as the tests check it (exit 0, no error in the log).
"""

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from tests import omsimulator_support as OMS  # noqa: E402
from tests.test_hosts_omsimulator import API_RUN, _without_dependencies  # noqa: E402

STOP, H = 10.0, 1e-4
CONFIGS = ("cli", "cli-no-deps", "api", "api-no-deps", "comanip")


def timed(cmd, cwd, env):
    """The wall time [s] of ``cmd``; SystemExit if it fails (its exit status, or an error in its log)."""
    start = time.perf_counter()
    proc = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - start
    text = proc.stdout + proc.stderr
    if proc.returncode != 0 or OMS.failures(text):
        raise SystemExit(f"{' '.join(map(str, cmd))} failed (exit {proc.returncode}):\n{text[-2000:]}")
    return wall


def run(config, oms, archives, folder):
    cwd = Path(tempfile.mkdtemp(dir=folder))
    env = oms.env(TMPDIR=str(cwd))
    if config.startswith("cli"):
        cmd = [oms.cli, archives[config.endswith("no-deps")], f"--stopTime={STOP!r}", f"--resultFile={cwd / 'r.mat'}"]
    elif config.startswith("api"):
        cmd = [sys.executable, "-c", API_RUN, archives[config.endswith("no-deps")], cwd / "r.mat", repr(STOP),
               repr(H), "terminate"]
    else:
        cmd = [sys.executable, "-m", "comanip", "run", "--scheme", "jacobi", "--mode", "es", "--no-plots", "--out",
               cwd / "out"]
        env = dict(os.environ, TMPDIR=str(cwd))
    before = os.times()
    wall = timed(cmd, cwd, env)
    after = os.times()
    cpu = (after.children_user - before.children_user) + (after.children_system - before.children_system)
    return wall, cpu


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--configs", default=",".join(CONFIGS))
    args = parser.parse_args(argv)
    from comanip.orchestrator.fmu_build import fmu_paths
    from comanip.orchestrator.system.archive import pack

    oms = OMS.omsimulator_build(OMS.RepositoryCache(REPO))
    with tempfile.TemporaryDirectory(prefix="comanip-oms-bench-") as tmp:
        folder = Path(tmp)
        packed = Path(pack(folder / "comanip.ssp", fmu_paths=fmu_paths()))
        archives = {False: packed, True: _without_dependencies(packed, folder / "no-deps.ssp")}
        print(f"{STOP:g} s at h = {H:g} s ({round(STOP / H)} steps), {args.repeat} runs each; "
              f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
        for config in args.configs.split(","):
            walls, cpus = zip(*(run(config, oms, archives, folder) for _ in range(args.repeat)))
            print(f"{config:12} wall {statistics.median(walls):6.2f} s ({min(walls):.2f}-{max(walls):.2f}), "
                  f"CPU {statistics.median(cpus):6.2f} s ({min(cpus):.2f}-{max(cpus):.2f})", flush=True)


if __name__ == "__main__":
    main()
