"""docs/stability.md's table "The first sample of a window": the lightest stable constant load per convention.

    python benchmarks/first_sample_boundaries.py [--grid 119]

For Controller.first_sample = 0 (skip: a window's first sample applies -K_0 eta only) and 1 (stale: -K_0 eta -
K_1 x'' with the stale x'' it shows), at h = 0.1 and 0.2 ms (T = 10 ms, T0 = 5 ms: N_T = 100 and 50 steps), for
comanip run's master (D = D^ = 0) and a Jacobi host (D = 1) without and with compensation (D^ = 0, 1): the
boundary of the full-cycle analysis (``comanip design floquet``'s ``boundary``, the Python API, which honours h
where the command today does not: issue 33, item 1) over [1, 60] kg, bisected to 1 g.  Prints a Markdown table
with the machine, its load average and the date; tests/test_first_sample.py checks every boundary in the
docs' table against the tool (the radius 0.01 kg either side).
"""

import argparse
import datetime
import os
import platform
import sys
import time

M_LO, M_HI = 1.0, 60.0  # kg
HOSTS = [(0, 0), (1, 0), (1, 1)]  # (D, D^)
STEPS = [1e-4, 2e-4]  # h [s]
NAMES = {0: "skip", 1: "stale"}


def main(argv=None):
    from comanip.controller.design.floquet import LoopSpec, boundary

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grid", type=int, default=119, help="masses on the scan grid (default 119)")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    print(f"{platform.node()} ({platform.machine()}, {os.cpu_count()} cores), load average "
          f"{' '.join(f'{x:.1f}' for x in os.getloadavg())}, {datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC")
    print()
    print("| D | D^ | h [ms] | skip [kg] | stale [kg] |")
    print("|---|---|---|---|---|")
    for D, D_hat in HOSTS:
        for h in STEPS:
            cells = []
            for convention in (0, 1):
                spec = LoopSpec(m=M_HI, D=D, D_hat=D_hat, h=h, parameters={"Controller.first_sample": convention})
                b = boundary(spec, M_LO, M_HI, n_grid=args.grid)
                cells.append(f"{b.boundary:.2f}" if b.boundary is not None else f"unstable on [{M_LO:g}, {M_HI:g}]")
            print(f"| {D} | {D_hat} | {1e3 * h:g} | {cells[0]} | {cells[1]} |", flush=True)
    print(f"\n{time.perf_counter() - t0:.0f} s", file=sys.stderr)


if __name__ == "__main__":
    main()
