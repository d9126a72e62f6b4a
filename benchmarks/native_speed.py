"""Benchmark (not a test): the native C twins against the pythonfmu FMUs, in one run (issue 30, item 6).

    python benchmarks/native_speed.py [--stop-time 10] [--repeat 3] [--points 6] [--no-sweep] [--no-real-time]

Prints the machine and its load average (before, after), then for the paper scenario (E/S, h = 0.1 ms):

* CPU µs per macro step through our master: the pythonfmu FMUs, the native FMUs, their ratio (target >= 2.5);
* of the native run, the part that is the FMI calls themselves (the native run minus the master's own
  bookkeeping, its generated loop with no-op FMI calls);
* the native controller's fmi2DoStep alone, from C (benchmarks/native/dostep_timing.c, pinned to one CPU):
  p50, p99, p99.9, max (target p99.9 < 5 µs);
* the controller alone in fmusim (where an fmusim binary is on PATH or in $COMANIP_FMUSIM), pythonfmu beside
  native; the system in libcosim (libcosimpy) on the packed .ssp, pythonfmu beside native;
* sweep points per second on one worker, ``--native`` beside pythonfmu (target >= 3x);
* ``comanip run --real-time`` lateness, native beside pythonfmu, same machine, same load.

Figures depend on the machine and its load; nothing here is asserted.
"""

import argparse
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

H = 1e-4
HERE = Path(__file__).resolve().parent


def _load():
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def _systems():
    from comanip.orchestrator import SSP_DIR
    from comanip.orchestrator.scenario.system import use_native
    from comanip.orchestrator.system.ssd import read_ssd

    python = read_ssd(SSP_DIR / "comanip.ssd")
    native = read_ssd(SSP_DIR / "comanip.ssd")
    use_native(native)
    return python, native


def _dostep_timing(controller_fmu, steps, cpu):
    """(p50, p99, p99.9, max) [ns] of the native controller's fmi2DoStep, or the reason it could not run."""
    import fmpy
    from fmpy import extract, read_model_description

    cc = shutil.which(os.environ.get("CC", "cc"))
    if cc is None:
        return "no C compiler"
    md = read_model_description(str(controller_fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    with tempfile.TemporaryDirectory(prefix="comanip_dostep_") as tmp:
        exe = Path(tmp) / "dostep_timing"
        headers = Path(fmpy.__file__).parent / "c-code"
        build = subprocess.run([cc, "-O2", f"-I{headers}", "-o", str(exe), str(HERE / "native" / "dostep_timing.c"),
                                "-ldl", "-lm"], capture_output=True, text=True)
        if build.returncode != 0:
            return f"the timing host did not build: {build.stderr.strip()[:300]}"
        folder = extract(str(controller_fmu), unzipdir=str(Path(tmp) / "fmu"))
        env = dict(os.environ, GUID=md.guid, VR_Q1=str(vr["q1"]), VR_Q2=str(vr["q2"]), VR_DQ1=str(vr["dq1"]),
                   VR_DQ2=str(vr["dq2"]))
        run = subprocess.run([str(exe), folder, str(steps), str(cpu)], capture_output=True, text=True, env=env)
        if run.returncode != 0:
            return f"the timing host failed: {run.stderr.strip()[:300]}"
        words = run.stdout.split()
        return tuple(int(words[words.index(k) + 1]) for k in ("p50", "p99", "p99.9", "max"))


def _fmusim_seconds(fmu, stop_time):
    """Wall seconds of fmusim running ``fmu`` alone for stop_time at h, or None without fmusim."""
    exe = os.environ.get("COMANIP_FMUSIM") or shutil.which("fmusim")
    if not exe:
        return None
    with tempfile.TemporaryDirectory(prefix="comanip_fmusim_") as tmp:
        t0 = time.perf_counter()
        run = subprocess.run([exe, "--interface-type", "cs", "--output-interval", repr(H), "--stop-time",
                              repr(stop_time), "--output-file", str(Path(tmp) / "out.csv"), str(fmu)],
                             capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if run.returncode != 0:
            return f"failed: {(run.stderr or run.stdout).strip()[-200:]}"
    return wall


def _sweep_rate(points, stop_time, native):
    from comanip.orchestrator.sweep.bench import measure

    with tempfile.TemporaryDirectory(prefix="comanip_sweepbench_") as tmp:
        return measure(1, points, stop_time, False, tmp, native=native)


def _paced(system, stop_time):
    from comanip.orchestrator.cosim.master import CoSimulation, MasterOptions

    with CoSimulation(system, MasterOptions(stop_time=stop_time, real_time=True, loop="python")) as sim:
        info = sim.run().info
    return info


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stop-time", type=float, default=10.0, help="simulated seconds per run (10)")
    parser.add_argument("--repeat", type=int, default=3, help="runs per master figure; medians printed (3)")
    parser.add_argument("--points", type=int, default=6, help="sweep points per kind of FMU (6)")
    parser.add_argument("--cpu", type=int, default=1, help="the CPU the doStep timing is pinned to (1)")
    parser.add_argument("--no-sweep", action="store_true")
    parser.add_argument("--no-real-time", action="store_true")
    parser.add_argument("--no-libcosim", action="store_true")
    args = parser.parse_args(argv)

    from comanip.orchestrator.cosim.bench import _bookkeeping, _libcosim, _master
    from comanip.orchestrator.fmu_build import fmu_paths
    from comanip.orchestrator.native_build import native_fmu_paths

    python_fmus, native_fmus = fmu_paths(), native_fmu_paths()
    python, native = _systems()
    stop, steps = args.stop_time, int(round(args.stop_time / H))
    print(f"machine: {os.cpu_count()} CPUs, {platform.platform()}, Python {platform.python_version()}; "
          f"load average {_load()}")
    print(f"paper scenario (E/S), {stop:g} s simulated, h = 0.1 ms, {steps} macro steps, Gauss-Seidel")

    py_cpu, py_wall = _master(python, stop, "gauss-seidel", args.repeat)
    nat_cpu, nat_wall = _master(native, stop, "gauss-seidel", args.repeat, loop="python")  # compiled_loop.py: C
    print(f"  pythonfmu FMUs through the master {py_cpu:7.2f} µs CPU per step (wall {py_wall:.2f} µs)")
    print(f"  native FMUs through the master    {nat_cpu:7.2f} µs CPU per step (wall {nat_wall:.2f} µs: "
          f"{nat_wall * steps * 1e-6:.3f} s for {stop:g} s, real-time factor {stop / (nat_wall * steps * 1e-6):.1f})")
    print(f"  ratio pythonfmu / native          {py_cpu / nat_cpu:7.2f}   (target >= 2.5)")
    book, calls, n_calls = _bookkeeping(native, stop)
    own = book - calls
    print(f"  of the native run: the master's bookkeeping {own:.2f} µs, the {n_calls} FMI calls with the models "
          f"{nat_cpu - own:.2f} µs")

    timing = _dostep_timing(native_fmus["ComanipController"], steps, args.cpu)
    if isinstance(timing, str):
        print(f"  native controller's fmi2DoStep alone: {timing}")
    else:
        p50, p99, p999, peak = (v / 1000 for v in timing)
        print(f"  native controller's fmi2DoStep alone, from C on CPU {args.cpu}: p50 {p50:.3f} µs, p99 {p99:.3f} µs, "
              f"p99.9 {p999:.3f} µs, max {peak:.1f} µs   (target p99.9 < 5 µs)")

    for label, fmus in (("pythonfmu", python_fmus), ("native", native_fmus)):
        wall = _fmusim_seconds(fmus["ComanipController"], stop)
        if wall is None:
            print("  fmusim: not on PATH (set COMANIP_FMUSIM to its binary)")
            break
        print(f"  the {label} controller alone in fmusim: {wall if isinstance(wall, str) else f'{wall:.3f} s wall'}")

    if not args.no_libcosim:
        for label, fmus in (("pythonfmu", python_fmus), ("native", native_fmus)):
            lc = _libcosim(stop, fmus)
            print(f"  libcosim, {label} FMUs: " + ("libcosimpy is not installed" if lc is None else
                                                  f"{lc:.1f} µs wall per step"))

    if not args.no_sweep:
        rates = {}
        for label, flag in (("pythonfmu", False), ("native", True)):
            m = _sweep_rate(args.points, stop, flag)
            rates[label] = m["rate"]
            print(f"  sweep, 1 worker, {m['points']} points of {stop:g} s, {label}: {m['rate']:.3f} points/s "
                  f"(start-up {m['startup_s']:.1f} s apart)")
        print(f"  sweep ratio native / pythonfmu {rates['native'] / rates['pythonfmu']:.2f}   (target >= 3)")

    if not args.no_real_time:
        for label, system in (("pythonfmu", python), ("native", native)):
            info = _paced(system, stop)
            print(f"  paced run ({label}): real-time factor {info['real_time_factor']:.5f}; lateness p50 "
                  f"{info['lateness_p50_s'] * 1e6:.1f} µs, p99.9 {info['lateness_p999_s'] * 1e6:.1f} µs, max "
                  f"{info['lateness_max_s'] * 1e6:.1f} µs; {info['steps_over_budget']} of {info['steps']} steps "
                  f"over one macro step (load {_load()})")
    print(f"load average after: {_load()}")


if __name__ == "__main__":
    sys.exit(main())
