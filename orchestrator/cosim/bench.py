"""Benchmark (not a test): the cost of the FMI layer and real-time pacing, paper scenario, from one run.

    python -m comanip.orchestrator.cosim.bench [--stop-time 10] [--scheme gauss-seidel] [--repeat 3]
                                       [--no-libcosim] [--no-before]
                                       [--real-time [--histogram FILE] [--cpu N] [--rt-priority P]]

Prints the machine (CPUs, load average before and after) and, for the paper scenario
(estimate/scale), CPU µs per macro step (median of the repeats) of

* the three FMUs through our master (the FMU shim's direct path on);
* the same models in the in-process closed loop (no FMI) -- and their ratio, the cost
  of the FMI layer (target <= 2.0);
* the master with the direct path off (``COMANIP_SHIM_DIRECT=0``, in a subprocess):
  "before" of the direct path;
* the master's own bookkeeping: its generated step loop with every FMI call replaced
  by a no-op C function, minus those calls' own cost;
* libcosim (libcosimpy, in a subprocess) on the same packed .ssp, Jacobi, and our master
  in Jacobi on it;
* with ``--real-time``: a paced run (``comanip run --real-time``), its real-time factor
  and the distribution of each step's lateness (p50, p99, p99.9, max, steps over one
  macro step); ``--histogram FILE`` draws it.

Figures depend on the machine and its load (printed); nothing here is asserted.
"""

import argparse
import ctypes
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from comanip.plant.time_grid import MACRO_STEP

__all__ = ["main"]

H = MACRO_STEP


def _load():
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def _cpu_us(fn, steps):
    w0, c0 = time.perf_counter(), time.process_time()
    fn()
    return (time.process_time() - c0) * 1e6 / steps, (time.perf_counter() - w0) * 1e6 / steps


def _median(pairs):
    return statistics.median(p[0] for p in pairs), statistics.median(p[1] for p in pairs)


def _master(system, stop_time, scheme, repeat, loop=None):
    """(CPU, wall) µs per step of the master's run, medians; ``loop``: python or compiled (None: the default)."""
    from .master import CoSimulation, MasterOptions

    steps = int(round(stop_time / H))
    runs = []
    for _ in range(repeat):
        with CoSimulation(system, MasterOptions(stop_time=stop_time, scheme=scheme, loop=loop)) as sim:
            runs.append(_cpu_us(sim.run, steps))
    return _median(runs)


def _bookkeeping(system, stop_time):
    """(µs per step of the generated loop with no-op FMI calls, µs of those 9 calls' own cost)."""
    from .master import CoSimulation, MasterOptions

    noop = ctypes.PYFUNCTYPE(ctypes.c_int)(ctypes.cast(ctypes.pythonapi.Py_IsInitialized, ctypes.c_void_p).value)
    steps = int(round(stop_time / H))
    with CoSimulation(system, MasterOptions(stop_time=stop_time, loop="python")) as sim:  # the generated loop
        loop, names = sim._compile_loop(1, False)
        calls = [k for k in names if k.split("_")[0] in ("set", "get", "step") and k[-1] != "s"]
        for k in calls:
            names[k] = noop  # returns 1 (not an error), ignores its arguments
        import numpy as np

        data = np.zeros((steps + 2, len(sim.columns)))
        loop_us, _ = _cpu_us(lambda: loop(0, steps, data.ctypes.data + 8), steps)
    a = ctypes.c_void_p(0)
    n_calls = len(calls)
    c0 = time.process_time()
    for _ in range(steps):
        noop(a, a, a, a)
    call_us = (time.process_time() - c0) * 1e6 / steps
    return loop_us, n_calls * call_us, n_calls


def _subprocess_master(stop_time, scheme, env_extra):
    """Our master in a fresh process with extra environment (e.g. the direct path off): CPU µs per step."""
    code = ("import json,sys,time\n"
            "from comanip.orchestrator import SSP_DIR\n"
            "from comanip.orchestrator.system.ssd import read_ssd\n"
            "from comanip.orchestrator.cosim.master import CoSimulation, MasterOptions\n"
            f"with CoSimulation(read_ssd(SSP_DIR / 'comanip.ssd'), MasterOptions(stop_time={stop_time!r}, "
            f"scheme={scheme!r})) as sim:\n"
            "    c0 = time.process_time(); sim.run(); c = time.process_time() - c0\n"
            "print(json.dumps(c))\n")
    env = dict(os.environ, **env_extra)
    root = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = os.pathsep.join([root, env.get("PYTHONPATH", "")])
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=1200)
    if proc.returncode != 0 and not proc.stdout.strip():
        raise RuntimeError(proc.stderr[-2000:])
    return json.loads(proc.stdout.strip().splitlines()[-1]) * 1e6 / int(round(stop_time / H))


def _libcosim(stop_time, fmus):
    """(libcosim's wall µs per step on the packed .ssp, our Jacobi master's) or None without libcosimpy."""
    try:
        import libcosimpy  # noqa: F401
    except (ImportError, OSError):
        return None
    from ..system.archive import pack

    root = Path(__file__).resolve().parents[2]
    runner = root / "tests" / "native" / "libcosim_run.py"
    steps = int(round(stop_time / H))
    with tempfile.TemporaryDirectory(prefix="comanip_bench_") as tmp:
        ssp = pack(Path(tmp) / "comanip.ssp", fmu_paths=fmus)
        out = Path(tmp) / "libcosim.csv"
        proc = subprocess.run([sys.executable, str(runner), str(ssp), str(out), str(steps)], capture_output=True,
                              text=True, timeout=3600)
        line = [x for x in proc.stdout.splitlines() if x.startswith("stepped ")]
        if not line:
            raise RuntimeError(proc.stdout[-1000:] + proc.stderr[-2000:])
        libcosim_s = float(line[-1].split()[3])
    return libcosim_s * 1e6 / steps


def _real_time(system, stop_time, options, histogram):
    from .master import CoSimulation, MasterOptions

    opts = MasterOptions(stop_time=stop_time, real_time=True, cpu=options.cpu, rt_priority=options.rt_priority)
    with CoSimulation(system, opts) as sim:
        r = sim.run()
        lateness = sim.lateness_s
    info = r.info
    print(f"paced run (comanip run --real-time), {stop_time:g} s: wall {info['wall_time_s']:.4f} s, "
          f"real-time factor {info['real_time_factor']:.5f}")
    print(f"  lateness of a step's start: p50 {info['lateness_p50_s'] * 1e6:.1f} µs, "
          f"p99 {info['lateness_p99_s'] * 1e6:.1f} µs, p99.9 {info['lateness_p999_s'] * 1e6:.1f} µs, "
          f"max {info['lateness_max_s'] * 1e6:.1f} µs")
    print(f"  steps later than one macro step ({info['late_budget_s'] * 1e6:.0f} µs): {info['steps_over_budget']} "
          f"of {info['steps']} ({100 * info['fraction_over_budget']:.3f} %)")
    for note in info["real_time_notes"]:
        print(f"  {note}")
    if histogram:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        import numpy as np

        fig, ax = plt.subplots(figsize=(7, 4), dpi=110)
        us = np.asarray(lateness) * 1e6
        ax.hist(us, bins=np.logspace(-1, max(1.0, np.log10(max(us.max(), 1.0)) + 0.1), 80), color="tab:blue")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.axvline(H * 1e6, color="tab:red", ls="--", label=f"one macro step ({H * 1e6:.0f} µs): overrun")
        ax.set_xlabel("lateness of a step's start [µs]")
        ax.set_ylabel("steps")
        ax.set_title(f"Paced run, {stop_time:g} s, {len(us)} steps (load {_load()})", fontsize=10)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(histogram)
        plt.close(fig)
        print(f"  histogram: {histogram}")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stop-time", type=float, default=10.0, help="simulated seconds per run (10)")
    parser.add_argument("--repeat", type=int, default=3, help="runs per figure; medians are printed (3)")
    parser.add_argument("--scheme", default="gauss-seidel", choices=("gauss-seidel", "jacobi"))
    parser.add_argument("--no-libcosim", action="store_true", help="skip the libcosim comparison")
    parser.add_argument("--no-before", action="store_true", help="skip the run with the shim's direct path off")
    parser.add_argument("--real-time", action="store_true", help="also a paced run with its lateness")
    parser.add_argument("--histogram", metavar="FILE", help="with --real-time: a PNG of the lateness")
    parser.add_argument("--cpu", type=int, default=None, help="with --real-time: pin to this CPU")
    parser.add_argument("--rt-priority", type=int, default=None, help="with --real-time: SCHED_FIFO priority")
    args = parser.parse_args(argv)

    from .. import SSP_DIR
    from ..fmu_build import fmu_paths
    from ..system.ssd import read_ssd
    from .closed_loop import simulate_closed_loop

    fmus = fmu_paths()
    system = read_ssd(SSP_DIR / "comanip.ssd")
    steps = int(round(args.stop_time / H))
    print(f"machine: {os.cpu_count()} CPUs, {platform.platform()}, Python {platform.python_version()}; "
          f"load average {_load()}")
    print(f"paper scenario (E/S), {args.stop_time:g} s simulated, h = 0.1 ms, {steps} macro steps, {args.scheme}; "
          f"CPU µs per step, median of {args.repeat}")
    master_cpu, master_wall = _master(system, args.stop_time, args.scheme, args.repeat)
    loop = _median([_cpu_us(lambda: simulate_closed_loop(stop_time=args.stop_time, scheme=args.scheme), steps)
                    for _ in range(args.repeat)])
    print(f"  FMUs through the master        {master_cpu:7.1f} µs   (wall {master_wall:.1f} µs: "
          f"{master_wall * steps * 1e-6:.2f} s for {args.stop_time:g} s, real-time factor "
          f"{args.stop_time / (master_wall * steps * 1e-6):.2f})")
    print(f"  in-process closed loop         {loop[0]:7.1f} µs")
    print(f"  ratio master / in-process      {master_cpu / loop[0]:7.2f}   (the FMI layer's cost; target <= 2.0)")
    if not args.no_before:
        before = _subprocess_master(args.stop_time, args.scheme, {"COMANIP_SHIM_DIRECT": "0"})
        print(f"  master, shim's direct path off {before:7.1f} µs   (ratio {before / loop[0]:.2f}: before)")
    book, calls, n_calls = _bookkeeping(system, args.stop_time)
    print(f"  master's bookkeeping           {book - calls:7.2f} µs   (its loop with {n_calls} no-op FMI calls: "
          f"{book:.2f} µs, of which the calls {calls:.2f} µs)")
    if not args.no_libcosim:
        lc = _libcosim(args.stop_time, fmus)
        if lc is None:
            print("  libcosim: libcosimpy is not installed")
        else:
            ours = _master(system, args.stop_time, "jacobi", 1)[1]
            print(f"  libcosim on the packed .ssp    {lc:7.1f} µs wall; our master in Jacobi {ours:.1f} µs wall: "
                  f"libcosim / ours = {lc / ours:.1f}")
    if args.real_time:
        _real_time(system, args.stop_time, args, args.histogram)
    print(f"load average after: {_load()}")


if __name__ == "__main__":
    main()
