"""Benchmark of ``comanip sweep``: points per second on 1 and 2 workers, and each worker's memory.

``python -m comanip.orchestrator.sweep.bench [--points-per-worker N] [--stop-time S] [--in-process]``

Each point is the paper scenario (10 s, h = 0.1 ms, Gauss-Seidel, the real FMUs through the master;
``--in-process``: the closed loop), on a LocalCluster of 1, then 2, then again 1 worker process(es)
started here (the second 1-worker run shows how far the machine drifted meanwhile).  Points per second
are counted from the moment the workers are ready to the last result (the cluster's start-up is
printed apart); the speed-up is the 2-worker rate over the mean of the two 1-worker rates.  The memory
is each worker process's resident set after its points.  Prints, asserts nothing.
"""

import argparse
import os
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


def measure(workers, points, stop_time, in_process, folder):
    spec = _spec(points, stop_time, folder)
    options = SweepOptions(table=Path(folder) / f"bench{workers}.parquet", workers=workers, in_process=in_process,
                           recycle_after=0, progress=False, stream=open(os.devnull, "w"))
    plan = prepare(spec, options)
    marks = {"begin": time.perf_counter()}
    rows = []

    def started():
        marks["start"] = time.perf_counter()

    def before_close(client):
        marks["end"] = time.perf_counter()
        marks["rss"] = client.run(_rss)

    execute(plan, plan.tasks, options, rows.append, options.stream,
            hooks={"on_start": started, "before_close": before_close})
    bad = [r for r in rows if r["status"] != "ok"]
    if bad:
        print(f"  warning: {len(bad)} points were not ok: {bad[0]['message']}")
    span = marks["end"] - marks["start"]
    return {"workers": workers, "points": len(rows), "startup_s": marks["start"] - marks["begin"], "span_s": span,
            "rate": len(rows) / span, "point_wall_s": sum(r["wall_s"] for r in rows) / len(rows),
            "rss_mib": [v / 2 ** 20 for v in marks["rss"].values()]}


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m comanip.orchestrator.sweep.bench", description=__doc__.splitlines()[0])
    p.add_argument("--points-per-worker", type=int, default=3, metavar="N", help="points per worker (default 3)")
    p.add_argument("--stop-time", type=float, default=10.0, metavar="S", help="simulated time per point [s]")
    p.add_argument("--in-process", action="store_true", help="the in-process closed loop instead of the FMUs")
    args = p.parse_args(argv)
    what = "in-process closed loop" if args.in_process else "FMUs through the master"
    print(f"comanip sweep benchmark: the paper scenario, {args.stop_time:g} s per point, {what}; "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}")
    results = []
    with tempfile.TemporaryDirectory(prefix="comanip_sweep_bench_") as folder:
        for workers in (1, 2, 1):
            r = measure(workers, workers * args.points_per_worker, args.stop_time, args.in_process, folder)
            results.append(r)
            print(f"  {workers} worker(s): {r['points']} points in {r['span_s']:.1f} s = {r['rate']:.3f} points/s "
                  f"({r['point_wall_s']:.2f} s per point on its worker; cluster start-up {r['startup_s']:.1f} s); "
                  f"worker memory {', '.join(f'{m:.0f}' for m in r['rss_mib'])} MiB")
    speedup = results[1]["rate"] / ((results[0]["rate"] + results[2]["rate"]) / 2)
    print(f"  speed-up on 2 workers: {speedup:.2f}x over the mean 1-worker rate (target >= 1.8x); "
          f"load average now {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
