"""The table of docs/stability.md: the full-cycle prediction (``comanip design floquet``) beside simulation.

    python benchmarks/stability_grid.py [--workers 2] [--grid 119] [--out FILE]

For every cell of the host delay D x the compensation D^ (``Controller.delay_steps``) x the nominal-model
error s (the controller's arm = s x the plant's), D, D^ in {0, 1, 2}, s in {0.8, 1.0, 1.2}: the lightest
stable constant load over [1, 60] kg from the monodromy of the complete sampled loop, the estimation-only
analysis's (``comanip design sample``, which knows no s), and two 10 s simulations of the paper scenario
(the in-process closed loop, the operator's minimum-jerk move) with a constant load 0.3 kg above and
below the predicted boundary, each classified by the sweep's rule (``orchestrator/sweep/classes.py``):
stable above, not stable below, is agreement.  A cell unstable over the whole range is simulated at the
range's top.  It prints a Markdown table (and writes it to ``--out``); about 700 s on 2 cores.
"""

import argparse
import sys
import time
from concurrent.futures import ProcessPoolExecutor

M_LO, M_HI, OFFSET = 1.0, 60.0, 0.3  # kg
CELLS = [(D, D_hat, s) for D in (0, 1, 2) for D_hat in (0, 1, 2) for s in (0.8, 1.0, 1.2)] + [(1, 2, 1.6)]


def _simulate(D, D_hat, s, m):
    """The sweep's class of the paper scenario with a constant load m [kg] (and when it diverged)."""
    from comanip.controller.design.floquet import scheme_for_delay
    from comanip.orchestrator.cosim.closed_loop import simulate_closed_loop
    from comanip.orchestrator.cosim.metrics import mode_metrics
    from comanip.orchestrator.sweep.classes import SATURATED, point_class
    from comanip.plant.parameters import ARM_PARAMETERS

    scheme, extra = scheme_for_delay(D)
    params = {"Plant.m_final": m, "Plant.m_delta": 0.0, "Controller.delay_steps": D_hat}
    params.update({f"Controller.{k}": s * v[0] for k, v in ARM_PARAMETERS.items()})
    try:
        r = simulate_closed_loop(params, stop_time=10.0, scheme=scheme, extra_delay=extra)
    except ArithmeticError as exc:
        return f"{m:.2f} kg: diverged at {getattr(exc, 'time', float('nan')):.2f} s", False
    met = mode_metrics(r, 0.01, 0.005, 100.0)
    cls = point_class("ok", met)
    detail = (f"{100 * met['saturated_fraction']:.0f} % of the steps" if cls == SATURATED
              else f"error growth {met['estimate_error_growth']:.2f}")
    return f"{m:.2f} kg: {cls} ({detail})", cls == "stable"


def _cell(cell, grid):
    from comanip.controller.design.floquet import LoopSpec, boundary, mass_boundary
    from comanip.controller.design.sampling import spectral_radius

    D, D_hat, s = cell
    t0 = time.perf_counter()
    b = boundary(LoopSpec(m=M_HI, D=D, D_hat=D_hat, s=s), M_LO, M_HI, n_grid=grid)
    # the estimation loop alone (pure load, the paper's gains, the predictor's mass M_min = 10 kg)
    est = mass_boundary(lambda m: spectral_radius((1e5, -5.0), m, 1e-4, 0.0, D, D_hat, 10.0), M_LO, M_HI,
                        n_grid=grid)
    est_text = f"{est.boundary:.2f}" if est.boundary is not None else f"unstable on [{M_LO:g}, {M_HI:g}]"
    if b.boundary is None:
        above, ok_above = "-", True
        below, stable_below = _simulate(D, D_hat, s, M_HI)
        full = f"unstable on [{M_LO:g}, {M_HI:g}]"
    else:
        above, ok_above = _simulate(D, D_hat, s, b.boundary + OFFSET)
        below, stable_below = _simulate(D, D_hat, s, b.boundary - OFFSET) if b.boundary - OFFSET > M_LO else ("-",
                                                                                                              False)
        full = f"**{b.boundary:.2f}**"
    agree = ok_above and not stable_below
    return (f"| {D} | {D_hat} | {s:g} | {est_text} | {full} | {above} | {below} | {'yes' if agree else 'NO'} |",
            agree, time.perf_counter() - t0)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--grid", type=int, default=119, help="masses on the scan grid over [1, 60] kg")
    p.add_argument("--out", default=None, help="also write the table to this file")
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(_cell, CELLS, [args.grid] * len(CELLS)))
    head = ["| D | D^ | s | estimation loop only [kg] | full cycle [kg] | simulated 0.3 kg above | "
            "simulated 0.3 kg below | agree |", "|---|---|---|---|---|---|---|---|"]
    lines = head + [r[0] for r in rows]
    agree = sum(r[1] for r in rows)
    lines.append(f"\n{agree} of {len(rows)} cells agree; {time.perf_counter() - t0:.0f} s on {args.workers} "
                 f"workers.")
    text = "\n".join(lines) + "\n"
    sys.stdout.write(text)
    if args.out:
        with open(args.out, "w") as fh:
            fh.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
