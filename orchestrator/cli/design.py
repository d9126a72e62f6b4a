"""``comanip design``: LMI analysis/synthesis of the estimator, the sampled-data check and the cycle.

    comanip design analyze    [--gains K0,K1[,..,Kp]] [--mass MMIN MMAX] [--rho RHO] [--json] [--write-ssv FILE]
    comanip design synthesize [--p P] [--Kp KP] [--mass MMIN MMAX] [--rho RHO] [--step H]
                              [--delay-steps D[,D..]] [--compensation N] [--max-radius R] [--json] [--write-ssv FILE]
    comanip design sample     [--gains K0,..,Kp] [--mass MMIN MMAX] [--step H] [--arm-inertia paper|KG[,KG]]
                              [--delay-steps D[,D..]] [--compensation N] [--set C.p=V].. [--ssv FILE].. [--plot FILE]
                              [--json]
    comanip design cycle      [--T T] [--T0 T0] [--Phi PHI] [--settling S] [--step H] [--json]
    comanip design floquet    [--mass M | --mass-range MLO MHI] [--delay-steps D] [--compensation N] [--step H]
                              [--model-error S] [--pose target|initial|Q1,Q2] [--set C.p=V].. [--ssv FILE]..
                              [--grid N] [--json]
    comanip design certify    --mass-range MLO MHI [--human-gain-range K1 K2] [--human-tz-range T1 T2]
                              [--human-tp-range T1 T2] [--delay-steps D] [--compensation N] [--step H]
                              [--model-error S] [--pose ..] [--set C.p=V].. [--ssv FILE].. [--grid N]
                              [--gain-grid N] [--tz-grid N] [--tp-grid N] [--json]

Parsing and printing only: each subcommand calls one function of ``orchestrator.design.requests`` (what each
analyses, the defaults, the refusals: ``orchestrator.design``) and prints its answer, the text or one JSON object
(``--json``).  Exit status: 0 ok; 1 a negative answer (not certifiable, unstable); 2 a user error (one line); 3 the
SDP solver failed ("solver failed: ...").
"""

import inspect
import json
import sys

from comanip.plant.time_grid import MACRO_STEP

from ..design import requests

__all__ = ["add_parser"]

_SOLVER_FAILED = 3


def _command(function):
    """The subcommand that calls ``function`` with the flags it takes (by their argparse names) and prints its
    ``Answer``; the exit status is the answer's, 3 if the SDP solver failed."""
    keywords = inspect.signature(function).parameters

    def run(args):
        from comanip.plant.errors import Error

        extra = {"names": requests.CLI_NAMES} if "names" in keywords else {}
        try:
            answer = function(**{k: v for k, v in vars(args).items() if k in keywords}, **extra)
        except Error as exc:
            from comanip.controller.design.lmi import SolverFailed

            if not isinstance(exc, SolverFailed):
                raise
            print(f"comanip design {args.design_command}: error: {exc}", file=sys.stderr)
            return _SOLVER_FAILED
        print(json.dumps(answer.result, indent=2, allow_nan=False) if args.json else answer.text)
        if not args.json:
            for path in answer.wrote:
                print(f"wrote {path}")
        if answer.refused is not None:
            raise answer.refused
        return answer.status

    return run


def add_parser(subparsers, name, help_text):
    """Register ``comanip design`` and its subcommands."""
    parser = subparsers.add_parser(name, help=help_text, description="comanip design: " + help_text)
    sub = parser.add_subparsers(dest="design_command", metavar="SUBCOMMAND")

    def no_subcommand(args):
        parser.print_help(sys.stderr)
        return 2

    parser.set_defaults(func=no_subcommand)

    def mass(p):
        p.add_argument("--mass", nargs=2, type=float, default=[10.0, 50.0], metavar=("MMIN", "MMAX"),
                       help="mass range [kg] (default: 10 50)")

    def delays(p):
        p.add_argument("--delay-steps", metavar="D[,D..]", default=None,
                       help="the host's extra delay in macro steps, several to check at once (default: 0; "
                            "1: Jacobi-like hosts such as libcosim, ecos, Simulink's FMU block)")
        p.add_argument("--compensation", type=int, default=None, metavar="N",
                       help="the controller's delay_steps parameter (default: the same as each host delay)")

    def settings(p, what):
        p.add_argument("--set", action="append", default=[], metavar="C.p=V", help=f"{what}; repeatable")
        p.add_argument("--ssv", action="append", default=[], metavar="FILE",
                       help="parameter values from an SSV file (before --set), repeatable")

    def out(p, ssv=False):
        p.add_argument("--json", action="store_true", help="print one JSON object")
        if ssv:
            p.add_argument("--write-ssv", metavar="FILE", help="write Controller.p, K_0..K_p, M_min, M_max as an SSV")

    a = sub.add_parser("analyze", help="certify gains over a mass range (eq. 15): rho_max, P, ISS gain, settling")
    a.add_argument("--gains", default="1e5,-5", metavar="K0,K1[,..,Kp]", help="estimator gains (default: 1e5,-5)")
    mass(a)
    a.add_argument("--rho", type=float, help="check this decay rate [1/s] and report the bounds at it "
                   "(default: the largest certified)")
    out(a, ssv=True)
    a.set_defaults(func=_command(requests.analyze))

    s = sub.add_parser("synthesize", help="gains K_0..K_{p-1} for a wanted rho (LMIs in Q = P^-1, Y = K Q)")
    s.add_argument("--p", type=int, default=1, help="integrators per axis (1..5; default 1)")
    s.add_argument("--Kp", type=float, default=-5.0, help="the fixed top gain K_p (M_min + K_p > 0; default -5)")
    mass(s)
    s.add_argument("--rho", type=float, default=4000.0,
                   help="wanted decay rate [1/s] (settling bound 12/rho; default 4000)")
    s.add_argument("--step", type=float, default=MACRO_STEP, help="macro step h [s] for the sampled-loop check (1e-4)")
    delays(s)
    s.add_argument("--max-radius", type=float, default=0.99, metavar="R",
                   help="with --delay-steps: lower rho until the sampled loop's spectral radius is below R "
                        "for every host delay (default 0.99)")
    out(s, ssv=True)
    s.set_defaults(func=_command(requests.synthesize))

    m = sub.add_parser("sample", help="stability of the sampled estimator loop alone at the macro step h (the "
                                      "estimation loop only: for the whole loop, floquet)",
                       description="The spectral radius of the sampled estimation loop alone (pure load, the "
                                   "estimator, the host delay and its compensation) at the macro step h. It does not "
                                   "cover the whole cycle (arm, human, estimate/apply switching): for that, comanip "
                                   "design floquet (docs/stability.md compares both with simulation).")
    m.add_argument("--gains", default=None, metavar="K0,..,Kp",
                   help="estimator gains (default: Controller.p, K_i of --set/--ssv, else 1e5,-5)")
    mass(m)
    m.add_argument("--step", type=float, default=None, metavar="H",
                   help="macro step h [s] (default: Controller.h of --set/--ssv, else 1e-4)")
    delays(m)
    settings(m, "Controller.p, K_0..K_p, h, delay_steps (the estimation loop's; anything else is refused)")
    m.add_argument(
        "--arm-inertia", metavar="paper|KG[,KG]",
        help="arm Cartesian inertia compensated one step late [kg]; 'paper': its eigenvalues at the paper's pose "
        "(default: pure load)",
    )  # fmt: skip
    m.add_argument("--plot", metavar="FILE", help="write a PNG of the spectral radius against mass and h")
    out(m)
    m.set_defaults(func=_command(requests.sample))

    f = sub.add_parser("floquet", help="stability of the complete sampled closed loop over one cycle (monodromy): "
                                       "its spectral radius, the lightest stable constant mass")
    f.add_argument("--mass", type=float, default=None, metavar="M",
                   help="constant load [kg] (default: Plant.m_final of --set/--ssv, else 10)")
    f.add_argument("--mass-range", nargs=2, type=float, default=None, metavar=("MLO", "MHI"),
                   help="find the lightest stable constant mass in [MLO, MHI] kg (grid, then bisection to 1 g)")
    f.add_argument("--delay-steps", type=int, default=0, metavar="D",
                   help="the host's delay in macro steps: 0 comanip run's Gauss-Seidel (default), 1 Jacobi-like "
                        "hosts (libcosim, ecos, OMSimulator), 2 ...")
    f.add_argument("--compensation", type=int, default=None, metavar="N",
                   help="the controller's delay_steps D^ (default: D, what comanip run sets)")
    f.add_argument("--model-error", type=float, default=1.0, metavar="S",
                   help="the controller's nominal arm (l, m, J of both links) = S x the plant's (default 1)")
    f.add_argument("--pose", default="target", metavar="target|initial|Q1,Q2",
                   help="the pose to linearise at: the paper's final pose (default), its initial pose, or angles")
    f.add_argument("--step", type=float, default=None, metavar="H",
                   help="macro step h [s] = the controller's sampling step (default: Controller.h, else 1e-4)")
    settings(f, "any parameter of Plant, Human or Controller (gains, T, T0, Phi, h, Human.K, T_z, T_p, ...)")
    f.add_argument("--grid", type=int, default=119, metavar="N", help="masses on the scan grid (default 119)")
    f.add_argument("--eps", type=float, default=1e-3, help="the perturbation, in scaled units (~N; default 1e-3)")
    out(f)
    f.set_defaults(func=_command(requests.floquet))

    v = sub.add_parser("certify", help="one quadratic Lyapunov function for every cycle-wise sequence of loads "
                                       "(and human gains) in a range: LMIs over the one-cycle monodromies",
                       description="Whether one quadratic Lyapunov function certifies every sequence of masses (and "
                                   "human gains) that change from one control cycle to the next within the ranges "
                                   "(the loop linearised at a pose); if not, the largest certified sub-ranges, the "
                                   "smallest certified dwell time and the worst periodic switching found.")
    v.add_argument("--mass-range", nargs=2, type=float, required=True, metavar=("MLO", "MHI"), help="load range [kg]")
    v.add_argument("--human-gain-range", nargs=2, type=float, default=None, metavar=("K1", "K2"),
                   help="Human.K range [N/m] (default: Human.K fixed, 500 unless --set)")
    v.add_argument("--human-tz-range", nargs=2, type=float, default=None, metavar=("T1", "T2"),
                   help="Human.T_z range [s] of H(s) = K(T_z s+1)/(T_p s+1) (default: fixed, 1 unless --set)")
    v.add_argument("--human-tp-range", nargs=2, type=float, default=None, metavar=("T1", "T2"),
                   help="Human.T_p range [s] (default: fixed, 0.1 unless --set)")
    v.add_argument("--delay-steps", type=int, default=0, metavar="D", help="the host's delay in macro steps (0)")
    v.add_argument("--compensation", type=int, default=None, metavar="N", help="Controller.delay_steps (default: D)")
    v.add_argument("--model-error", type=float, default=1.0, metavar="S", help="the controller's arm = S x the plant's")
    v.add_argument("--pose", default="target", metavar="target|initial|Q1,Q2",
                   help="the pose to linearise at (default: the paper's final pose)")
    v.add_argument("--step", type=float, default=None, metavar="H",
                   help="macro step h [s] = the controller's sampling step (default: Controller.h, else 1e-4)")
    settings(v, "any other parameter of Plant, Human or Controller (not the load's law: the range is the load)")
    v.add_argument("--grid", type=int, default=11, metavar="N", help="masses on the LMI grid, ends included (11)")
    v.add_argument("--gain-grid", type=int, default=3, metavar="N", help="human gains on the LMI grid (3)")
    v.add_argument("--tz-grid", type=int, default=2, metavar="N", help="Human.T_z values on the LMI grid (2: the ends)")
    v.add_argument("--tp-grid", type=int, default=2, metavar="N", help="Human.T_p values on the LMI grid (2: the ends)")
    v.add_argument("--refine", type=int, default=2, metavar="R", help="the check grid is R times denser (2)")
    v.add_argument("--tol", type=float, default=0.25, metavar="KG", help="sub-range bisection tolerance [kg] (0.25)")
    v.add_argument("--dwell-max", type=int, default=256, metavar="C", help="dwell-time search limit [cycles] (256)")
    v.add_argument("--switching-length", type=int, default=10, metavar="L",
                   help="periodic switching search: every sequence of the vertices up to L cycles (10)")
    v.add_argument("--no-search", action="store_true", help="no sub-range or dwell-time search when not certified")
    v.add_argument("--no-sub-ranges", action="store_true", help="no sub-range search (the costly part) when not "
                   "certified")
    v.add_argument("--eps", type=float, default=1e-3, help="floquet's perturbation, scaled units (1e-3)")
    out(v)
    v.set_defaults(func=_command(requests.certify))

    c = sub.add_parser("cycle", help="check T and T0 (human bandwidth, vibration, settling) and compute Psi")
    c.add_argument("--T", type=float, default=0.01, help="cycle period [s] (default 0.01)")
    c.add_argument("--T0", type=float, default=0.005, help="estimation window [s] (default 0.005)")
    c.add_argument("--Phi", type=float, default=3.0, help="wanted average amplification (default 3)")
    c.add_argument("--settling", type=float, help="estimator settling time [s] (e.g. analyze's bound)")
    c.add_argument("--step", type=float, help="macro step h [s]: T and T0 must be multiples of it")
    out(c)
    c.set_defaults(func=_command(requests.cycle))
    return parser
