"""Benchmark (not a test): the compiled stepping loop beside the Python loop and libcosim, in one run (issue 35).

    python benchmarks/compiled_loop.py [--stop-time 10] [--repeat 3] [--points 6] [--rt-stop-time 10]
                                       [--no-sweep] [--no-real-time] [--no-libcosim] [--no-cli]

Prints the machine, its load average (before each figure and after) and the date, then for the paper scenario
(E/S, h = 0.1 ms, Gauss-Seidel) over the native FMUs (FMI 2.0):

* µs per macro step (the stepping alone, ``info["wall_time_s"]``; and CPU) and the real-time factor: the
  Python loop (``--loop python``), the compiled loop (and its own share: the table with no-op FMI calls), the
  time to write the run's CSV, their ratio (target: 10 s in < 0.1 s, <= 1 µs per step,
  >= 6x); libcosim (libcosimpy) on the same packed .ssp;
* the whole ``comanip run --native --no-plots --mode es`` (a process: imports, loading, stepping, the CSV), per loop;
* sweep points per second on one worker, compiled beside Python;
* ``--real-time`` lateness (share of steps late by more than 10 % of h, p99.9, max), the Python loop beside the
  compiled loop (``--spin-us``: sleeping to the deadline; sleeping to 10 µs (the default) or 50 µs before it, then
  spinning; spinning all the time, as the Python loop does at h = 0.1 ms), without and with two busy processes
  (``python -c 'while 1: pass'`` x2, started and stopped here).

Figures depend on the machine and its load (printed); nothing here is asserted.
"""

import argparse
import datetime
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

H = 1e-4


def _load():
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def _native_system():
    from comanip.orchestrator import SSP_DIR
    from comanip.orchestrator.scenario.system import use_native
    from comanip.orchestrator.system.ssd import read_ssd

    system = read_ssd(SSP_DIR / "comanip.ssd")
    use_native(system)
    return system


def _stepping(system, stop_time, loop, repeat):
    """(wall µs per step of the stepping, CPU µs per step of the run call, the loop that ran, the last Result)."""
    from comanip.orchestrator.cosim.master import CoSimulation, MasterOptions

    steps = int(round(stop_time / H))
    walls, cpus, ran = [], [], None
    for _ in range(repeat):
        with CoSimulation(system, MasterOptions(stop_time=stop_time, loop=loop)) as sim:
            c0 = time.process_time()
            result = sim.run()
            info = result.info
            cpus.append((time.process_time() - c0) * 1e6 / steps)
            walls.append(info["wall_time_s"] * 1e6 / steps)
            ran = info["loop"]
    return statistics.median(walls), statistics.median(cpus), ran, result


def _own_cost(system, stop_time):
    """Wall µs per step of the compiled loop itself: the same table with every FMI call a no-op C function."""
    import ctypes

    from comanip.orchestrator.cosim.master import CoSimulation, MasterOptions

    noop = ctypes.PYFUNCTYPE(ctypes.c_int)(ctypes.cast(ctypes.pythonapi.Py_IsInitialized, ctypes.c_void_p).value)
    steps = int(round(stop_time / H))
    with CoSimulation(system, MasterOptions(stop_time=stop_time, loop="compiled")) as sim:
        plan, arrays, fmi3 = sim._loop_plan()
        for name in list(arrays):
            if name.split("_")[0] in ("set", "get", "step"):
                arrays[name] = noop  # returns 1 (a warning, not a failure), ignores its arguments
        sim._loop_plan = lambda: (plan, arrays, fmi3)
        loop, _ = sim._compile_loop(1, False)
        data = np.zeros((steps + 2, len(sim.columns)))
        t0 = time.perf_counter()
        loop(0, steps, data.ctypes.data + 8)
        return (time.perf_counter() - t0) * 1e6 / steps


def _csv_seconds(result):
    """Wall seconds of writing ``result`` as comanip run writes it (``Result.to_csv``), in a temporary folder."""
    with tempfile.TemporaryDirectory(prefix="comanip_loopcsv_") as tmp:
        t0 = time.perf_counter()
        result.to_csv(os.path.join(tmp, "es.csv"))
        return time.perf_counter() - t0


def _cli_run(stop_time, loop):
    """(wall s of the whole process, its stepping wall s) of ``comanip run --native --no-plots --mode es``."""
    import json

    with tempfile.TemporaryDirectory(prefix="comanip_loopbench_") as tmp:
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "comanip", "run", "--native", "--no-plots", "--mode", "es",
                               "--stop-time", repr(stop_time), "--loop", loop, "--out", tmp], capture_output=True,
                              text=True)
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            return f"failed: {proc.stderr.strip()[-300:]}"
        with open(os.path.join(tmp, "metrics.json")) as f:
            stepping = json.load(f)["es"]["wall_time_s"]
    return wall, stepping


def _paced(system, stop_time, loop, spin_ns):
    from comanip.orchestrator.cosim import compiled
    from comanip.orchestrator.cosim.master import CoSimulation, MasterOptions

    compiled.SPIN_NS = spin_ns
    with CoSimulation(system, MasterOptions(stop_time=stop_time, real_time=True, loop=loop)) as sim:
        info = sim.run().info
        late = np.asarray(sim.lateness_s)
    info["late_10pct"] = float((late > 0.1 * H).mean())
    return info


class Busy:
    """Two processes spinning (``python -c 'while 1: pass'``), started on enter and stopped on exit."""

    def __enter__(self):
        self.procs = [subprocess.Popen([sys.executable, "-c", "while 1: pass"]) for _ in range(2)]
        time.sleep(1.0)  # let them reach the run queue
        return self

    def __exit__(self, *exc):
        for p in self.procs:
            p.terminate()
        for p in self.procs:
            p.wait()
        return False


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stop-time", type=float, default=10.0, help="simulated seconds per run (10)")
    parser.add_argument("--repeat", type=int, default=3, help="runs per stepping figure; medians printed (3)")
    parser.add_argument("--points", type=int, default=6, help="sweep points per loop (6)")
    parser.add_argument("--rt-stop-time", type=float, default=10.0, help="simulated (and wall) s per paced run (10)")
    parser.add_argument("--spin-us", type=float, nargs="+", default=[0, 10, 50, 1e6], metavar="US",
                        help="paced compiled runs: spin this long before each deadline after sleeping "
                             "(0: sleep to it; 1e6: spin all the time) (0 10 50 1e6; the default of comanip run: 10)")
    parser.add_argument("--no-sweep", action="store_true")
    parser.add_argument("--no-real-time", action="store_true")
    parser.add_argument("--no-libcosim", action="store_true")
    parser.add_argument("--no-cli", action="store_true")
    args = parser.parse_args(argv)

    from comanip.orchestrator.cosim.bench import _libcosim
    from comanip.orchestrator.cosim.loop_build import library
    from comanip.orchestrator.native_build import native_fmu_paths

    native_fmus = native_fmu_paths()
    lib, why = library()
    if lib is None:
        print(f"the compiled loop is not available: {why}")
        return 1
    system = _native_system()
    stop, steps = args.stop_time, int(round(args.stop_time / H))
    print(f"machine: {os.cpu_count()} CPUs, {platform.platform()}, {platform.processor() or platform.machine()}, "
          f"Python {platform.python_version()}; {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC; "
          f"load average {_load()}")
    print(f"paper scenario (E/S), {stop:g} s simulated, h = 0.1 ms, {steps} macro steps, Gauss-Seidel, native FMUs")

    figures = {}
    for loop in ("python", "compiled"):
        wall, cpu, ran, result = _stepping(system, stop, loop, args.repeat)
        figures[loop] = wall
        print(f"  {ran:8} loop: {wall:6.3f} µs per step wall ({cpu:6.3f} µs CPU of the run call), "
              f"{wall * steps * 1e-6:.3f} s for {stop:g} s, real-time factor {stop / (wall * steps * 1e-6):,.0f}"
              f"   (load {_load()})")
    print(f"  of the compiled step, the loop's own work (no-op FMI calls): {_own_cost(system, stop):.3f} µs   "
          f"(load {_load()})")
    print(f"  writing that run's CSV ({len(result)} rows, Result.to_csv): {_csv_seconds(result):.2f} s wall   "
          f"(load {_load()})")
    print(f"  ratio python / compiled: {figures['python'] / figures['compiled']:.1f}   (target >= 6; compiled "
          "<= 1 µs per step)")
    if not args.no_libcosim:
        lc = _libcosim(stop, native_fmus)
        print("  libcosim on the packed .ssp (native FMUs): " + ("libcosimpy is not installed" if lc is None else
              f"{lc:.1f} µs wall per step, real-time factor {stop / (lc * steps * 1e-6):.1f}   (load {_load()})"))

    if not args.no_cli:
        for loop in ("python", "compiled"):
            out = _cli_run(stop, loop)
            print(f"  comanip run --native --no-plots --mode es --loop {loop}: " + (out if isinstance(out, str) else
                  f"{out[0]:.2f} s wall in all, of which stepping {out[1]:.3f} s   (load {_load()})"))

    if not args.no_sweep:
        from comanip.orchestrator.sweep.bench import measure

        rates = {}
        for loop in ("python", "compiled"):
            with tempfile.TemporaryDirectory(prefix="comanip_loopsweep_") as tmp:
                m = measure(1, args.points, stop, False, tmp, native=True, loop=loop)
            rates[loop] = m["rate"]
            print(f"  sweep, 1 worker, {m['points']} points of {stop:g} s, {loop} loop: {m['rate']:.3f} points/s "
                  f"({m['point_wall_s']:.3f} s per point)   (load {_load()})")
        print(f"  sweep ratio compiled / python: {rates['compiled'] / rates['python']:.2f}")

    if not args.no_real_time:
        rt = args.rt_stop_time
        print(f"  --real-time, {rt:g} s paced (late: share of steps starting more than 10 % of h = 10 µs after "
              "their deadline)")
        for label, busy in (("no added load", None), ("two busy processes", Busy)):
            ctx = busy() if busy else _Nothing()
            with ctx:
                for loop, spin in (("python", None), *(("compiled", int(us * 1000)) for us in args.spin_us)):
                    info = _paced(system, rt, loop, spin or 0)
                    how = ("" if spin is None else " (clock_nanosleep to the deadline)" if spin == 0 else
                           " (spinning all the time, as the Python loop)" if spin >= 10 ** 8 else
                           f" (sleep to {spin // 1000} µs before, then spin)")
                    print(f"    {label:18} {loop:8}{how:44}: late {info['late_10pct'] * 100:6.2f} %, p99.9 "
                          f"{info['lateness_p999_s'] * 1e6:8.1f} µs, max {info['lateness_max_s'] * 1e6:9.1f} µs, "
                          f"p50 {info['lateness_p50_s'] * 1e6:6.2f} µs   (load {_load()})")
    print(f"load average after: {_load()}")
    return 0


class _Nothing:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


if __name__ == "__main__":
    sys.exit(main())
