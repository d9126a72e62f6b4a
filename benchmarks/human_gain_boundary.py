"""docs/stability.md's figure: the lightest stable constant load against the human's gain K (100 to 2,000 N/m).

    python benchmarks/human_gain_boundary.py [--workers 2] [--grid 60] [--out docs/figures]

The person is H(s) = K (T_z s + 1)/(T_p s + 1) (plant/human.py; the paper's K = 500 N/m, T_z = 1 s,
T_p = 0.1 s).  For each K: the lightest stable constant load over [1, 60] kg from the monodromy of the
complete sampled loop (``comanip design floquet --set Human.K=K --mass-range 1 60``), comanip run's
controller (D = D^ = 0, s = 1, h = 0.1 ms), and the same for a Jacobi host with its default
compensation (D = D^ = 1).  Writes ``lightest_load_vs_human_gain.png`` and ``.json`` (the numbers, which
tests/test_human_gain_boundary.py checks by simulation at three gains) into ``--out``, and prints the
table with the machine, its load average and the date.
"""

import argparse
import json
import os
import platform
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

GAINS = (100.0, 150.0, 200.0, 300.0, 400.0, 500.0, 700.0, 1000.0, 1400.0, 2000.0)  # [N/m]
HOSTS = ((0, 0), (1, 1))  # (D, D^): comanip run's Gauss-Seidel master; a Jacobi host, compensated
M_LO, M_HI = 1.0, 60.0  # [kg]
NAME = "lightest_load_vs_human_gain"


def _boundary(job):
    from comanip.controller.design.floquet import LoopSpec, boundary

    K, (D, D_hat), grid = job
    b = boundary(LoopSpec(m=M_HI, D=D, D_hat=D_hat, parameters={"Human.K": K}), M_LO, M_HI, n_grid=grid)
    return {"K": K, "D": D, "D_hat": D_hat, "boundary_kg": b.boundary, "lightest_stable_kg": b.lightest_stable,
            "verdict": b.verdict, "crossings": b.crossings, "monotone": b.monotone, "seconds": b.seconds}


def _figure(points, path):
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from comanip.orchestrator import files

    fig, ax = plt.subplots(figsize=(7.0, 4.4), dpi=110)
    for (D, D_hat), style in zip(HOSTS, ("o-", "s--")):
        pts = [p for p in points if (p["D"], p["D_hat"]) == (D, D_hat) and p["boundary_kg"] is not None]
        label = ("comanip run (Gauss-Seidel, D = D^ = 0)" if D == 0 else
                 f"a Jacobi host, compensated (D = D^ = {D})")
        ax.plot([p["K"] for p in pts], [p["boundary_kg"] for p in pts], style, ms=4, label=label)
    ax.axvline(500.0, color="0.5", lw=1, ls=":", label="the paper's person, K = 500 N/m")
    ax.axhspan(10.0, 50.0, color="0.5", alpha=0.12, label="the paper's load, 10-50 kg")
    ax.set_xscale("log")
    ax.set_xlabel("the human's gain K [N/m]  (H(s) = K (1 + s)/(0.1 s + 1))")
    ax.set_ylabel("lightest stable constant load [kg]")
    ax.set_title("Full-cycle stability (design floquet): stable above each curve\n"
                 "paper controller, h = 0.1 ms, T = 10 ms, T0 = 5 ms, Phi = 3, s = 1", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    files.write_atomic(path, buf.getvalue())


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--grid", type=int, default=60, help="masses on each scan grid (then bisection to 1 g)")
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "docs" / "figures")
    args = ap.parse_args(argv)
    from comanip.orchestrator import files

    load0, t0 = os.getloadavg(), time.time()
    jobs = [(K, host, args.grid) for host in HOSTS for K in GAINS]
    with ProcessPoolExecutor(args.workers) as pool:
        points = list(pool.map(_boundary, jobs))
    wall, load1 = time.time() - t0, os.getloadavg()
    machine = (f"{platform.node()} ({platform.machine()}, {os.cpu_count()} CPUs), load average "
               f"{load0[0]:.1f} -> {load1[0]:.1f}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    data = {"what": "lightest stable constant load [kg] against the human's gain K [N/m] (design floquet)",
            "command": "python benchmarks/human_gain_boundary.py", "mass_range_kg": [M_LO, M_HI],
            "grid": args.grid, "machine": machine, "wall_s": wall, "points": points}
    files.write_atomic(args.out / f"{NAME}.json", (json.dumps(data, indent=1) + "\n").encode())
    _figure(points, args.out / f"{NAME}.png")
    print("| K [N/m] | " + " | ".join(f"D = {D}, D^ = {Dh} [kg]" for D, Dh in HOSTS) + " |")
    print("|---|" + "---|" * len(HOSTS))
    for K in GAINS:
        cells = []
        for host in HOSTS:
            (p,) = [q for q in points if q["K"] == K and (q["D"], q["D_hat"]) == host]
            cells.append("unstable on [1, 60]" if p["boundary_kg"] is None else
                         f"{p['boundary_kg']:.2f}" + ("" if p["monotone"] else " (not monotone)"))
        print(f"| {K:g} | " + " | ".join(cells) + " |")
    print(f"{len(points)} boundaries in {wall:.0f} s on {machine}", file=sys.stderr)
    print(f"wrote {args.out / (NAME + '.png')} and .json", file=sys.stderr)


if __name__ == "__main__":
    main()
