"""Benchmark of ``comanip sweep``: points per second on 1 and 2 workers, and each worker's memory.

``python -m comanip.orchestrator.sweep.bench [--points-per-worker N] [--stop-time S] [--in-process]``

Each point is the paper scenario (10 s, h = 0.1 ms, Gauss-Seidel, the real FMUs through the master;
``--in-process``: the closed loop), on a LocalCluster of 1, then 2, then again 1 worker process(es)
started here (the second 1-worker run shows how far the machine drifted meanwhile).  Points per second
are counted from the moment the workers are ready to the last result (the cluster's start-up is
printed apart); the speed-up is the 2-worker rate over the mean of the two 1-worker rates.  The memory
is each worker process's resident set after its points.

What one worker's point costs is set against ``comanip run --mode es`` of the same scenario, run in
a fresh process before the first and after the last 1-worker run: in wall time, a point on one
worker counted as the span over the points (Dask's scheduling, the result's transfer and the journal
included) against the simulation's wall time that ``comanip run`` reports; in CPU time, which the
load of a shared machine disturbs less, the worker process's CPU time per point (all its threads:
the point, its event loop, heartbeats; the FMUs' loading, the metrics) against the CPU time of the
same co-simulation's run in a fresh process.  The target is at most 1.1x.  Prints, asserts nothing.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from .runner import SweepOptions, execute, prepare
from .spec import parse_spec


def _spec(n, stop_time, folder):
    # n copies of the paper scenario: the final mass differs in the 12th digit only (the points must differ)
    values = ", ".join(repr(10.0 + 1e-12 * i) for i in range(n))
    text = f'stop_time = {stop_time!r}\n[[axis]]\nname = "Plant.m_final"\nvalues = [{values}]\n'
    return parse_spec(text, Path(folder) / "bench.toml")


def _rss():
    import psutil

    return psutil.Process().memory_info().rss


def _cpu():
    import psutil

    t = psutil.Process().cpu_times()
    return t.user + t.system


def measure(workers, points, stop_time, in_process, folder, native=False, loop=None):
    """One sweep of ``points`` copies of the paper scenario on ``workers`` workers (``native``: the C twins;
    ``loop``: the master's step loop, python or compiled, None: its default)."""
    spec = _spec(points, stop_time, folder)
    options = SweepOptions(table=Path(folder) / f"bench{workers}.parquet", workers=workers, in_process=in_process,
                           native=native, loop=loop, recycle_after=0, progress=False, stream=open(os.devnull, "w"))
    plan = prepare(spec, options)
    marks = {"begin": time.perf_counter()}
    rows = []

    def started(client):
        marks["start"] = time.perf_counter()
        marks["cpu0"] = client.run(_cpu)

    def before_close(client):
        marks["end"] = time.perf_counter()
        marks["cpu1"] = client.run(_cpu)
        marks["rss"] = client.run(_rss)

    execute(plan, plan.tasks, options, rows.append, options.stream,
            hooks={"on_start": started, "before_close": before_close})
    bad = [r for r in rows if r["status"] != "ok"]
    if bad:
        print(f"  warning: {len(bad)} points were not ok: {bad[0]['message']}")
    span = marks["end"] - marks["start"]
    return {"workers": workers, "points": len(rows), "startup_s": marks["start"] - marks["begin"], "span_s": span,
            "rate": len(rows) / span, "point_wall_s": sum(r["wall_s"] for r in rows) / len(rows),
            "rss_mib": [v / 2 ** 20 for v in marks["rss"].values()],
            "cpu_per_point_s": sum(marks["cpu1"][a] - marks["cpu0"].get(a, 0.0) for a in marks["cpu1"]) / len(rows)}


# comanip run's simulation in a fresh process: CPU time of the thread that runs it (the FMUs run in it too)
RUN_CPU = """
import json, sys, time
from comanip.orchestrator import SSP_DIR
from comanip.orchestrator.cosim.master import CoSimulation, MasterOptions
from comanip.orchestrator.system.ssd import read_ssd
with CoSimulation(read_ssd(SSP_DIR / "comanip.ssd"), MasterOptions(stop_time=float(sys.argv[1]))) as sim:
    c0 = time.thread_time(); sim.run(); print(json.dumps(time.thread_time() - c0))
"""


def comanip_run(stop_time, folder):
    """(the simulation wall time [s] that ``comanip run --mode es --no-plots`` reports, the CPU time [s] of the
    same co-simulation's run), each in a fresh process."""
    out = Path(folder) / "comanip_run"
    proc = subprocess.run([sys.executable, "-m", "comanip", "run", "--mode", "es", "--no-plots", "--stop-time",
                           repr(stop_time), "--out", str(out)], capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"comanip run failed: {proc.stderr[-2000:]}")
    wall = json.loads((out / "metrics.json").read_text())["es"]["wall_time_s"]
    proc = subprocess.run([sys.executable, "-c", RUN_CPU, repr(stop_time)], capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"the co-simulation failed: {proc.stderr[-2000:]}")
    return wall, json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m comanip.orchestrator.sweep.bench", description=__doc__.splitlines()[0])
    p.add_argument("--points-per-worker", type=int, default=3, metavar="N", help="points per worker (default 3)")
    p.add_argument("--stop-time", type=float, default=10.0, metavar="S", help="simulated time per point [s]")
    p.add_argument("--in-process", action="store_true", help="the in-process closed loop instead of the FMUs")
    args = p.parse_args(argv)
    what = "in-process closed loop" if args.in_process else "FMUs through the master"
    print(f"comanip sweep benchmark: the paper scenario, {args.stop_time:g} s per point, {what}; "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}")
    results, runs = [], []
    with tempfile.TemporaryDirectory(prefix="comanip_sweep_bench_") as folder:
        if not args.in_process:
            runs.append(comanip_run(args.stop_time, folder))
        for workers in (1, 2, 1):
            r = measure(workers, workers * args.points_per_worker, args.stop_time, args.in_process, folder)
            results.append(r)
            print(f"  {workers} worker(s): {r['points']} points in {r['span_s']:.1f} s = {r['rate']:.3f} points/s "
                  f"({r['point_wall_s']:.2f} s per point on its worker; cluster start-up {r['startup_s']:.1f} s); "
                  f"worker memory {', '.join(f'{m:.0f}' for m in r['rss_mib'])} MiB; worker CPU "
                  f"{r['cpu_per_point_s']:.2f} s per point; load average {os.getloadavg()[0]:.2f}")
        if not args.in_process:
            runs.append(comanip_run(args.stop_time, folder))
    one = 2 / (results[0]["rate"] + results[2]["rate"])  # s per point on one worker (the mean rate's)
    if runs:
        run_wall = sum(w for w, _ in runs) / len(runs)
        run_cpu = sum(c for _, c in runs) / len(runs)
        cpu = (results[0]["cpu_per_point_s"] + results[2]["cpu_per_point_s"]) / 2
        print(f"  a point on one worker: wall {one:.2f} s = {one / run_wall:.2f}x `comanip run --mode es`'s "
              f"{run_wall:.2f} s ({', '.join(f'{w:.2f}' for w, _ in runs)}); CPU {cpu:.2f} s = {cpu / run_cpu:.2f}x "
              f"the run's {run_cpu:.2f} s ({', '.join(f'{c:.2f}' for _, c in runs)}); target <= 1.1x")
    speedup = results[1]["rate"] * one
    print(f"  speed-up on 2 workers: {speedup:.2f}x over the mean 1-worker rate (target >= 1.8x); "
          f"load average now {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
