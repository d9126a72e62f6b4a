"""The models' speed against a previous implementation (issue 26): the in-process loop and the co-simulation.

    python benchmarks/model_speed.py [--before PATH | --before-rev REV] [--pairs 5] [--stop-time 10]
                                     [--keep DIR]

"after" is the checkout this script is in; "before" a checkout of the previous implementation:
``--before PATH`` (any checkout), or else ``--before-rev REV`` (default 286659f, the commit before
the models' rewrite), which the script checks out itself (``git worktree add --detach`` into a
temporary folder, removed at the end).  Each side runs in processes of its own: the script gives
each checkout an import root (a folder ``comanip/`` of links to the checkout's package folders,
as pyproject.toml maps them) on PYTHONPATH, with this interpreter and its dependencies (fmpy, numpy,
pythonfmu), and builds each side's FMUs into a folder of its own (``python -m comanip build``).

It measures, for the paper scenario (estimate/scale, h = 0.1 ms, Gauss-Seidel) over ``--stop-time``
seconds, the CPU time of the thread that runs it (``time.thread_time``: the FMUs run in it too) and the
wall time of

* the in-process closed loop (``simulate_closed_loop``: plant, human and controller, no FMI);
* the co-simulation of the three FMUs through the master (``CoSimulation.run``),

each in a fresh process, in ``--pairs`` pairs of one before and one after run, the order alternating
(before first in even pairs), with the load average at each pair.  It prints the median CPU µs per
macro step of each side, the ratios before / after of the medians (targets: loop >= 1.8, co-simulation
>= 1.4) with the spread of the pairs' own ratios, and the largest difference of the load's position
between the two sides' trajectories (in-process and through the FMUs).  The machine and its load
are printed; nothing is asserted.  About a minute per pair on a 2-core machine, plus the builds.
"""

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

AFTER = Path(__file__).resolve().parents[1]
BEFORE_REV = "286659f"  # the commit before issue 26's rewrite of the models
H = 1e-4

# One measurement in a fresh process: argv = kind (loop | cosim), stop time [s], where to save x, y.
WORKER = r"""
import json, sys, time
import numpy as np
import comanip.plant
kind, stop, out = sys.argv[1], float(sys.argv[2]), sys.argv[3]
if kind == "loop":
    from comanip.orchestrator.cosim.closed_loop import simulate_closed_loop
    run = lambda: simulate_closed_loop(stop_time=stop)
    close = lambda: None
else:
    from comanip.orchestrator import SSP_DIR
    from comanip.orchestrator.cosim.master import CoSimulation, MasterOptions
    from comanip.orchestrator.system.ssd import read_ssd
    sim = CoSimulation(read_ssd(SSP_DIR / "comanip.ssd"), MasterOptions(stop_time=stop))
    run, close = sim.run, sim.close
c0, w0 = time.thread_time(), time.perf_counter()
r = run()
cpu, wall = time.thread_time() - c0, time.perf_counter() - w0
close()
np.save(out, np.column_stack([r.time, r["Plant.x"], r["Plant.y"]]))
print(json.dumps({"cpu_s": cpu, "wall_s": wall, "rows": len(r), "plant": comanip.plant.__file__}))
"""


def _load():
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def import_root(tree, folder):
    """A folder with ``comanip/`` made of links to ``tree``'s package folders (pyproject.toml's package-dir)."""
    try:
        import tomllib
    except ImportError:  # Python 3.10: the sweep extra's tomli
        import tomli as tomllib
    mapping = tomllib.loads((tree / "pyproject.toml").read_text())["tool"]["setuptools"]["package-dir"]
    root = folder / "comanip"
    root.mkdir(parents=True)
    for entry in (tree / mapping["comanip"]).iterdir():  # the top package's own files
        (root / entry.name).symlink_to(entry)
    for package, path in mapping.items():
        if package != "comanip":
            (root / package.split(".", 1)[1]).symlink_to(tree / path, target_is_directory=True)
    return folder


class Side:
    def __init__(self, name, tree, work):
        self.name, self.tree = name, Path(tree).resolve()
        # one BLAS thread: numpy's idle pool would otherwise spin beside the run on the same cores
        self.env = dict(os.environ, PYTHONPATH=str(import_root(self.tree, work / name / "import")),
                        COMANIP_FMU_DIR=str(work / name / "fmus"), OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
        self.out = work / name
        self.cpu = {"loop": [], "cosim": []}
        self.wall = {"loop": [], "cosim": []}

    def build(self):
        proc = subprocess.run([sys.executable, "-m", "comanip", "build"], env=self.env, capture_output=True,
                              text=True, cwd=self.out)
        if proc.returncode != 0:
            raise SystemExit(f"{self.name}: comanip build failed:\n{proc.stdout[-2000:]}{proc.stderr[-2000:]}")

    def measure(self, kind, stop_time, i):
        out = self.out / f"{kind}_{i}.npy"
        proc = subprocess.run([sys.executable, "-c", WORKER, kind, repr(stop_time), str(out)], env=self.env,
                              capture_output=True, text=True, cwd=self.out)
        if proc.returncode != 0:
            raise SystemExit(f"{self.name} {kind}: failed:\n{proc.stderr[-3000:]}")
        r = json.loads(proc.stdout.strip().splitlines()[-1])
        if not Path(r["plant"]).resolve().is_relative_to(self.tree):
            raise SystemExit(f"{self.name}: imported comanip from {r['plant']}, not from {self.tree}")
        self.cpu[kind].append(r["cpu_s"])
        self.wall[kind].append(r["wall_s"])
        return out


def _checkout(rev, folder):
    path = folder / "before-checkout"
    proc = subprocess.run(["git", "-C", str(AFTER), "worktree", "add", "--detach", str(path), rev],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"git worktree add {rev}: {proc.stderr.strip()}")
    return path


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--before", type=Path, help="a checkout of the previous implementation")
    p.add_argument("--before-rev", default=BEFORE_REV, help=f"else: the commit to check out (default {BEFORE_REV})")
    p.add_argument("--pairs", type=int, default=5, help="before/after pairs of runs per figure (default 5)")
    p.add_argument("--stop-time", type=float, default=10.0, help="simulated seconds per run (default 10)")
    p.add_argument("--keep", type=Path, help="keep the work folder (import roots, FMUs, trajectories) here")
    args = p.parse_args(argv)

    work = Path(tempfile.mkdtemp(prefix="comanip_model_speed_")) if args.keep is None else args.keep.resolve()
    work.mkdir(parents=True, exist_ok=True)
    checkout = None
    try:
        before_tree = args.before
        if before_tree is None:
            before_tree = checkout = _checkout(args.before_rev, work)
        before, after = Side("before", before_tree, work), Side("after", AFTER, work)
        steps = int(round(args.stop_time / H))
        print(f"machine: {os.cpu_count()} CPUs, {platform.platform()}, Python {platform.python_version()}; "
              f"load average {_load()}")
        print(f"before: {before.tree}; after: {after.tree}")
        for side in (before, after):
            side.build()
        print(f"paper scenario (E/S), {args.stop_time:g} s simulated, {steps} macro steps, Gauss-Seidel; "
              f"{args.pairs} pairs, fresh process per run")
        loads, files = [], {}
        for i in range(args.pairs):
            order = (before, after) if i % 2 == 0 else (after, before)
            loads.append(os.getloadavg()[0])
            for kind in ("loop", "cosim"):
                for side in order:
                    files[side.name, kind, i] = side.measure(kind, args.stop_time, i)
            print(f"  pair {i + 1}: load average {_load()}; CPU s before / after: loop "
                  f"{before.cpu['loop'][-1]:.3f} / {after.cpu['loop'][-1]:.3f}, co-simulation "
                  f"{before.cpu['cosim'][-1]:.3f} / {after.cpu['cosim'][-1]:.3f}", flush=True)
        loads.append(os.getloadavg()[0])
        print(f"CPU µs per macro step, median of {args.pairs} (wall in brackets):")
        for kind, label, target in (("loop", "in-process closed loop", 1.8), ("cosim", "FMUs through the master", 1.4)):
            b, a = statistics.median(before.cpu[kind]), statistics.median(after.cpu[kind])
            bw, aw = statistics.median(before.wall[kind]), statistics.median(after.wall[kind])
            pairs = [x / y for x, y in zip(before.cpu[kind], after.cpu[kind])]
            print(f"  {label:25s} before {b * 1e6 / steps:6.2f} ({bw * 1e6 / steps:6.2f})   after "
                  f"{a * 1e6 / steps:6.2f} ({aw * 1e6 / steps:6.2f})   ratio {b / a:.2f}x (target >= {target}; "
                  f"pairs {min(pairs):.2f}-{max(pairs):.2f}; wall {bw / aw:.2f}x)")
        import numpy as np

        for kind, label in (("loop", "in-process"), ("cosim", "through the FMUs")):
            x0, x1 = np.load(files["before", kind, 0]), np.load(files["after", kind, 0])
            if x0.shape != x1.shape or not np.array_equal(x0[:, 0], x1[:, 0]):
                print(f"  trajectories {label}: different time grids ({x0.shape} vs {x1.shape})")
                continue
            dx, dy = np.abs(x0[:, 1] - x1[:, 1]).max(), np.abs(x0[:, 2] - x1[:, 2]).max()
            print(f"  trajectories {label}, before vs after over {args.stop_time:g} s: max |dx| = {dx:.1e} m, "
                  f"max |dy| = {dy:.1e} m")
        print(f"load average over the pairs (1 min): {min(loads):.2f}-{max(loads):.2f}; now {_load()}")
    finally:
        if checkout is not None:
            subprocess.run(["git", "-C", str(AFTER), "worktree", "remove", "--force", str(checkout)],
                           capture_output=True)
        if args.keep is None:
            shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
