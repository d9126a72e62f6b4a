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
    comanip design certify    --mass-range MLO MHI [--human-gain-range K1 K2] [--delay-steps D] [--compensation N]
                              [--step H] [--model-error S] [--pose ..] [--set C.p=V].. [--ssv FILE].. [--grid N]
                              [--gain-grid N] [--json]

``sample`` covers the estimation loop alone (pure load, the estimator and the host delay); ``floquet``
the complete sampled closed loop over one cycle T (arm linearised at a pose, constant load, human,
estimator, the estimate/apply switching, host delay D, compensation D^, a nominal-model error s): the
spectral radius of its monodromy matrix and, with a mass range, the lightest stable constant mass.
Its predictions agree with simulation (docs/stability.md); the estimation loop alone misses by 0.5-14 kg.

Every flag defaults to the paper's case (gains 1e5,-5; mass 10..50 kg; h = 1e-4 s; rho = 4000 1/s;
T = 10 ms, T0 = 5 ms, Phi = 3).  ``--delay-steps`` is the host's extra delay in macro steps (0 Gauss-Seidel,
1 Jacobi-like hosts such as libcosim, ecos, Simulink); ``--compensation`` the controller's delay_steps
parameter (default: the same as each host delay).  Human-readable by default, one JSON object with ``--json``.
``floquet`` and ``sample`` analyse the parameters given (``--ssv`` files, then ``--set``, then the options) and
refuse, with one line, a value they cannot honour or one an option contradicts (``design_params``).
Exit status: 0 ok; 1 a negative answer (analyze: not certifiable, sample: unstable somewhere in
the mass range, floquet: unstable at the mass or over the whole range); 2 a user error (one line); 3 the
SDP solver failed ("solver failed: ...").
"""

import json
import sys

from comanip.plant.time_grid import MACRO_STEP

from .errors import UserError

__all__ = ["add_parser", "parse_gains", "ssv_values"]

_SOLVER_FAILED = 3


def parse_gains(text):
    """'1e5,-5' -> [100000.0, -5.0]; a malformed list is a UserError."""
    parts = [s.strip() for s in str(text).split(",")]
    out = []
    for i, s in enumerate(parts):
        try:
            out.append(float(s))
        except ValueError:
            raise UserError(
                f"--gains {text!r}: K_{i} = {s!r} is not a number (expected K0,K1[,..,Kp], e.g. 1e5,-5)"
            ) from None
    return out


def _arm_inertia(text):
    if text is None:
        return 0.0
    if text.strip().lower() == "paper":
        from comanip.controller.design import cartesian_arm_inertia

        return cartesian_arm_inertia()
    try:
        return [float(s) for s in text.split(",")]
    except ValueError:
        raise UserError(f"--arm-inertia {text!r}: expected 'paper' or KG[,KG] (kg, >= 0)") from None


def ssv_values(gains, M_min, M_max):
    """The designed Controller parameters under the names ``comanip run --ssv`` reads."""
    values = {"Controller.p": len(gains) - 1}
    values.update({f"Controller.K_{i}": float(k) for i, k in enumerate(gains)})
    values["Controller.M_min"] = float(M_min)
    values["Controller.M_max"] = float(M_max)
    return values


def _write_ssv(path, gains, M_min, M_max, description):
    from ..system.ssv import write_ssv

    try:
        write_ssv(path, ssv_values(gains, M_min, M_max), name="design", description=description)
    except OSError as exc:
        raise UserError(f"cannot write {path}: {exc.strerror or exc}") from None


def _emit_json(obj):
    print(json.dumps(obj, indent=2, allow_nan=False))


def _solver_failed(args, exc):
    print(f"comanip design {args.design_command}: error: {exc}", file=sys.stderr)
    return _SOLVER_FAILED


# ----------------------------------------------------------------------------- text output


def _g(x, unit="", digits=6):
    if x is None:
        return "n/a"
    return f"{x:.{digits}g}{(' ' + unit) if unit else ''}"


def _ms(x):
    return "n/a" if x is None else f"{x * 1e3:.4g} ms"


def _eigs(values):
    out = []
    for v in values:
        if isinstance(v, list):
            re, im = v[0] + 0.0, v[1] + 0.0  # no "-0"
            out.append(f"{re:.6g}{im:+.6g}j" if im else f"{re:.6g}")
        else:
            out.append(f"{v + 0.0:.6g}")
    return ", ".join(out)


def _analysis_text(a):
    g = ", ".join(f"K_{i} = {k:g}" for i, k in enumerate(a.gains))
    lines = [
        "Estimator certificate (Theorem 2, eqs. 15-19), one axis: the gains are the same on both axes",
        f"  gains           {g}   (p = {a.p})",
        f"  mass range      [{a.M_min:g}, {a.M_max:g}] kg, alpha = 1/(m + K_p) in [{a.alpha_lo:.6g}, {a.alpha_hi:.6g}]",
    ]
    for name, ev in a.vertex_eigenvalues.items():
        lines.append(f"  {name:15s} eigenvalues {_eigs(ev)} 1/s")
    lines.append(f"  certified       {'yes' if a.certified else 'NO'}")
    if a.reason:
        lines.append(f"  reason          {a.reason}")
    if a.rho_max > 0:
        lines.append(f"  rho_max         {a.rho_max:.6g} 1/s  (largest rho with a common P, eq. 15)")
    if a.P is not None:
        P = "[" + "; ".join(" ".join(f"{v:.6g}" for v in row) for row in a.P) + "]"
        lines += [
            f"  at rho          {a.rho:.6g} 1/s",
            f"  P               {P}  (SI units, scaled to lambda_min = 1)",
            f"  lambda min/max  {a.lambda_min:.6g} / {a.lambda_max:.6g}"
            + ("" if a.p == 1 else f"  (mixed units; in time unit 1/{a.omega:.4g} s: kappa = {a.kappa_scaled:.4g})"),
            f"  ISS gain        4/rho * lambda_max/lambda_min = {a.iss_gain:.6g} s  (eq. 19)",
            f"  beta            beta(r, t) = {a.beta_coefficient:.6g} r exp(-{a.beta_rate:.6g} t)  (eq. 18)",
            f"  settling (5 %)  bound 3*4/rho = {_ms(a.settling_time_bound_s)}"
            f" (with eq. 18's sqrt(kappa): {_ms(a.settling_time_bound_beta_s)});"
            f" exact worst {_ms(a.settling_time_exact_s)} at m = {a.settling_worst_mass_kg:g} kg"
            f" (M_min {_ms(a.settling_vertices_s.get('M_min'))}, M_max {_ms(a.settling_vertices_s.get('M_max'))})",
            f"  T0 range        {_ms(a.T0_min_s)} < T0 < T",
        ]
    return "\n".join(lines)


def _sampling_text(s, rows=9):
    lam = "pure load"
    if s.arm_inertia != [0.0]:
        lam = "arm inertia " + ", ".join(f"{v:.4g}" for v in s.arm_inertia) + " kg"
    g = ", ".join(f"K_{i} = {k:g}" for i, k in enumerate(s.gains))
    host = ""
    if s.delay_steps != [0] or s.compensation != [0]:
        host = ("; host delay [steps] " + ", ".join(f"{D}" for D in s.delay_steps) + ", controller delay_steps "
                + ", ".join(f"{c}" for c in sorted(set(s.compensation))))
        if any(s.compensation):
            host += f" (predictor mass M_min = {s.predictor_mass:g} kg)"
    lines = [
        f"Sampled-data estimator loop at h = {s.h:g} s ({g}; {lam}{host})",
        "  mass [kg]   spectral radius" + ("  (worst over the host delays)" if s.by_delay else ""),
    ]
    step = max(1, (len(s.spectral_radius) - 1) // (rows - 1))
    picked = s.spectral_radius[::step]
    if picked[-1] != s.spectral_radius[-1]:
        picked.append(s.spectral_radius[-1])
    for m, r in picked:
        lines.append(f"  {m:9.4g}   {r:.6f}{'' if r < 1 else '  UNSTABLE'}")
    lines.append(
        f"  stable over [{s.M_min:g}, {s.M_max:g}] kg: {'yes' if s.stable else 'NO'}"
        f" (worst radius {s.worst_radius:.6f} at m = {s.worst_mass:g} kg)"
    )
    if s.min_stable_mass is None:
        lines.append(f"  smallest stable mass at h: none (unstable at M_max = {s.M_max:g} kg)")
    elif s.min_stable_mass <= s.mass_search_floor:
        lines.append(f"  smallest stable mass at h: stable down to {s.mass_search_floor:g} kg (search floor)")
    else:
        lines.append(f"  smallest stable mass at h: {s.min_stable_mass:.6g} kg")
    lo, hi = s.step_search_range_s
    if s.max_stable_step_s is None:
        lines.append(f"  largest stable h at M_min: none (unstable even at h = {lo:g} s)")
    elif s.max_stable_step_s >= hi:
        lines.append(f"  largest stable h at M_min: >= {hi:g} s (search ceiling)")
    else:
        lines.append(f"  largest stable h at M_min: {s.max_stable_step_s:.6g} s")
    for d in s.by_delay or []:
        low = d["min_stable_mass"]
        low = "none" if low is None else f"{low:.4g} kg"
        lines.append(f"  host delay {d['delay_steps']} (delay_steps {d['compensation']}): "
                     f"{'stable' if d['stable'] else 'UNSTABLE'}, worst radius {d['worst_radius']:.6f} at "
                     f"m = {d['worst_mass']:g} kg, smallest stable mass {low}")
    return "\n".join(lines)


def _cycle_text(c):
    lines = [
        "Cycle (Section IV-B, eq. 31)",
        f"  T = {c.T:g} s (1/T = {c.cycle_frequency_hz:g} Hz), T0 = {c.T0:g} s, T - T0 = {c.amplification_time_s:g} s",
        f"  Phi = {c.Phi:g}  ->  Psi = (Phi T + T0)/(T - T0) = {c.Psi:.6g}",
    ]
    if c.settling_s is not None:
        lines.append(f"  estimator settling {c.settling_s:g} s")
    if c.warnings:
        lines += [f"  warning: {w}" for w in c.warnings]
    else:
        lines.append("  no rule broken")
    return "\n".join(lines)


# ----------------------------------------------------------------------------- commands


def _cmd_analyze(args):
    from comanip.controller.design import SolverFailed, analyze

    gains = parse_gains(args.gains)
    try:
        a = analyze(gains, args.mass[0], args.mass[1], rho=args.rho)
    except SolverFailed as exc:
        return _solver_failed(args, exc)
    if args.json:
        _emit_json(a.to_dict())
    else:
        print(_analysis_text(a))
    if args.write_ssv:
        if not a.certified:
            raise UserError(f"not writing {args.write_ssv}: the gains are not certified ({a.reason})")
        _write_ssv(args.write_ssv, a.gains, a.M_min, a.M_max, f"estimator gains certified for rho = {a.rho:.6g} 1/s")
        if not args.json:
            print(f"wrote {args.write_ssv}")
    return 0 if a.certified else 1


def _cmd_synthesize(args):
    from comanip.controller.design import (
        DesignInfeasible,
        SolverFailed,
        sample_analysis,
        synthesize,
        synthesize_for_delays,
    )

    delays = _delay_list(args.delay_steps)
    try:
        if args.delay_steps is None:
            s = synthesize(args.p, args.Kp, args.mass[0], args.mass[1], args.rho)
            sampled, note = sample_analysis(s.gains, s.M_min, s.M_max, args.step), None
        else:
            r = synthesize_for_delays(args.p, args.Kp, args.mass[0], args.mass[1], args.rho, args.step,
                                      delay_steps=delays, compensation=args.compensation, max_radius=args.max_radius)
            s, sampled = r.synthesis, r.sampled
            note = (f"rho lowered from {r.rho_requested:g} to {r.rho:.6g} 1/s: the largest rho whose sampled loop "
                    f"has a spectral radius below {r.max_radius:g} for host delays {delays}") if r.lowered else None
    except SolverFailed as exc:
        return _solver_failed(args, exc)
    except DesignInfeasible as exc:
        raise UserError(str(exc)) from None
    if args.json:
        d = s.to_dict()
        d["sampled"] = sampled.to_dict()
        if args.delay_steps is not None:
            d.update(rho_requested=args.rho, rho_lowered=note is not None, max_radius=args.max_radius)
        _emit_json(d)
    else:
        print(f"Synthesised gains for rho = {s.rho:g} 1/s over [{s.M_min:g}, {s.M_max:g}] kg, K_{s.p} = {s.K_p:g}:")
        print("  gains  " + ",".join(repr(k) for k in s.gains))
        if note:
            print(f"  note   {note}")
        print(_analysis_text(s.analysis))
        print(_sampling_text(sampled))
        if not sampled.stable:
            print(f"warning: the sampled loop is unstable at h = {args.step:g} s; lower rho or the step")
    if args.write_ssv:
        _write_ssv(args.write_ssv, s.gains, s.M_min, s.M_max, f"estimator gains synthesised for rho = {s.rho:g} 1/s")
        if not args.json:
            print(f"wrote {args.write_ssv}")
    return 0


def _delay_list(text):
    """'0,1,2' -> [0, 1, 2] (None: [0]); a malformed list is a UserError."""
    if text is None:
        return [0]
    out = []
    for part in str(text).split(","):
        try:
            d = int(part.strip())
        except ValueError:
            d = -1
        if not 0 <= d <= 16:
            raise UserError(f"--delay-steps {text!r}: {part.strip()!r} is not an integer in [0, 16] "
                            "(host delays in macro steps, e.g. 0,1,2)")
        out.append(d)
    return out


def _cmd_sample(args):
    from comanip.controller.design import plot_spectral_radius, sample_analysis

    from .design_params import design_settings, sample_point

    params = design_settings(args)
    gains, h, compensation = sample_point(args, params)
    inertia = _arm_inertia(args.arm_inertia)
    s = sample_analysis(gains, args.mass[0], args.mass[1], h, arm_inertia=inertia,
                        delay_steps=_delay_list(args.delay_steps), compensation=compensation)
    if args.plot:
        try:
            plot_spectral_radius(args.plot, gains, args.mass[0], args.mass[1], h, arm_inertia=inertia)
        except OSError as exc:
            raise UserError(f"cannot write {args.plot}: {exc.strerror or exc}") from None
    if args.json:
        d = s.to_dict()
        d["parameters"] = params
        if args.plot:
            d["plot"] = args.plot
        _emit_json(d)
    else:
        print(_sampling_text(s))
        if args.plot:
            print(f"wrote {args.plot}")
    return 0 if s.stable else 1


def _pose_arg(text):
    if text in ("target", "initial"):
        return text
    try:
        q1, q2 = (float(v) for v in text.split(","))
    except ValueError:
        raise UserError(f"--pose {text!r}: 'target', 'initial' or Q1,Q2 [rad]") from None
    return (q1, q2)


def _floquet_text(head, mono=None, bound=None):
    lines = [head]
    if mono is not None:
        r = mono.spectral_radius
        lead = ", ".join(f"{z:.4f}" for z in mono.eigenvalues[:6])
        lines.append(f"  spectral radius of the monodromy over one cycle: {r:.6f} "
                     f"({'stable' if r < 1 else 'UNSTABLE'}); {int(mono.live.sum())} live states of {len(mono.names)}, "
                     f"{mono.method} method, {mono.seconds:.2f} s")
        lines.append(f"  leading Floquet multipliers: {lead}")
    if bound is not None:
        if bound.verdict == "boundary" and bound.boundary is not None:
            lines.append(f"  lightest stable constant mass: {bound.boundary:.3f} kg (stable from there to "
                         f"{bound.m_hi:g} kg)")
        else:
            lines.append(f"  {bound.verdict} [{bound.m_lo:g}, {bound.m_hi:g}] kg")
        for m, kind in bound.crossings:
            lines.append(f"  the loop {kind} at {m:.3f} kg")
        lines.append(f"  {bound.n_monodromies} monodromies, {bound.seconds:.1f} s")
    return "\n".join(lines)


def _cmd_floquet(args):
    from comanip.controller.design.floquet import LoopSpec, _pose, boundary, monodromy

    from .design_params import design_settings, floquet_point

    if args.delay_steps < 0 or (args.compensation is not None and args.compensation < 0):
        raise UserError("--delay-steps and --compensation: integers >= 0 [macro steps]")
    if not args.model_error > 0:
        raise UserError(f"--model-error {args.model_error:g}: must be > 0 (the controller's arm = s x the plant's)")
    params = design_settings(args)
    mass, h, D_hat = floquet_point(args, params)
    if not mass > 0:
        raise UserError(f"--mass {mass:g}: must be > 0 kg")
    spec = LoopSpec(m=mass, D=args.delay_steps, D_hat=D_hat, s=args.model_error, pose=args.pose, h=h,
                    parameters=params)
    try:
        q = _pose(args.pose, params)
        head = (f"full-cycle stability: host delay D = {args.delay_steps}, compensation D^ = {D_hat}, model error "
                f"s = {args.model_error:g}, h = {h:g} s, pose ({q[0]:.4f}, {q[1]:.4f}) rad, constant load")
        if args.mass_range is None:
            mono = monodromy(spec, args.eps)
            result = {"spectral_radius": mono.spectral_radius, "stable": mono.spectral_radius < 1,
                      "multipliers": [[float(z.real), float(z.imag)] for z in mono.eigenvalues],
                      "mass_kg": mass, "method": mono.method, "states": len(mono.names),
                      "live_states": int(mono.live.sum()), "seconds": mono.seconds}
            text = _floquet_text(f"{head} m = {mass:g} kg", mono=mono)
            status = 0 if mono.spectral_radius < 1 else 1
        else:
            lo, hi = args.mass_range
            if not 0 < lo < hi:
                raise UserError(f"--mass-range {lo:g} {hi:g}: expected 0 < MLO < MHI [kg]")
            b = boundary(spec, lo, hi, n_grid=args.grid, eps=args.eps)
            result = {"mass_boundary_kg": b.boundary, "verdict": b.verdict, "lightest_stable_kg": b.lightest_stable,
                      "crossings": b.crossings, "stable_intervals": b.stable_intervals, "grid": b.grid,
                      "spectral_radius": b.grid[-1][1] if b.grid else None, "seconds": b.seconds,
                      "monodromies": b.n_monodromies}
            text = _floquet_text(f"{head} over [{lo:g}, {hi:g}] kg", bound=b)
            status = 1 if b.verdict == "unstable over the range" else 0
    except KeyError as exc:  # split_parameters: an unknown name
        raise UserError(f"--set: {exc.args[0]}") from None
    except ArithmeticError as exc:  # a loop that leaves its bounds at once (--mass 1e308): the value given is at fault
        from comanip.plant.errors import Error

        if not isinstance(exc, Error):
            raise
        given = f"--mass {mass:g}" if args.mass_range is None else f"--mass-range {lo:g} {hi:g}"
        raise UserError(f"{given}: the loop cannot be linearised there ({exc})") from None
    except ValueError as exc:  # a pose out of reach (ParameterError is a ValueError too: the CLI names it)
        from comanip.plant.validation import ParameterError

        if isinstance(exc, ParameterError):
            raise
        raise UserError(f"--pose: {exc}") from None
    result.update(delay_steps=args.delay_steps, compensation=D_hat, model_error=args.model_error, step_s=h,
                  pose_rad=list(q), parameters=params)
    if args.json:
        from comanip.controller.design.jsonable import jsonable

        _emit_json(jsonable(result))
    else:
        print(text)
    return status


def _certify_text(c):
    """``comanip design certify``'s answer, one line per number."""
    box = f"m in [{c.mass_range_kg[0]:g}, {c.mass_range_kg[1]:g}] kg"
    if c.human_gain_range:
        box += f", Human.K in [{c.human_gain_range[0]:g}, {c.human_gain_range[1]:g}] N/m"
    lines = [f"time-varying load certificate: {box}, any change from one cycle (T = {c.T_s:g} s) to the next",
             f"  host delay D = {c.delay_steps}, compensation D^ = {c.compensation}, model error s = "
             f"{c.model_error:g}, linearised at the pose ({c.pose_rad[0]:.4f}, {c.pose_rad[1]:.4f}) rad",
             f"  LMI grid {len(c.grid_masses_kg)} masses x {len(c.grid_gains)} gains, check grid x{c.check_refine}; "
             f"largest constant-load spectral radius {c.spectral_radius_max:.6f}",
             f"  verdict: {c.verdict.upper() if not c.certified else 'CERTIFIED'}"]
    if c.rho_grid is not None:
        lines.append(f"  common P: max ||Phi_T||_P = {c.rho_grid:.6f} on the grid, {c.rho_check:.6f} on the check "
                     f"grid, Lipschitz bound {c.rho_bound:.6f} over the box (L_m = {_g(c.lipschitz_mass)} 1/kg"
                     + (f", L_K = {_g(c.lipschitz_gain)} m/N" if c.human_gain_range else "") + ")")
        lines.append(f"  V = x^T P x falls by at least {_g(c.rho_bound if c.certified else c.rho_check)}^2 per cycle; "
                     f"cond(P) = {c.kappa:.3g}")
    if c.reason:
        lines.append(f"  reason: {c.reason}")
    for name, r in (("upper end lowered", c.sub_range_keeping_lo), ("lower end raised", c.sub_range_keeping_hi)):
        if c.sub_range_tolerance_kg is not None:
            text = "none" if r is None else f"[{r[0]:.3f}, {r[1]:.3f}] kg"
            lines.append(f"  largest certified sub-range, {name}: {text} (to {c.sub_range_tolerance_kg:g} kg)")
    if c.dwell_time_searched_to is not None:
        text = (f"none up to {c.dwell_time_searched_to} cycles" if c.dwell_time_cycles is None else
                f"{c.dwell_time_cycles} cycles ({c.dwell_time_cycles * c.T_s * 1e3:g} ms) between changes")
        lines.append(f"  smallest certified dwell time: {text}")
    if c.worst_switching:
        w = c.worst_switching
        seq = " ".join(f"{p['mass_kg']:g}" + ("" if p["human_K"] is None else f"/{p['human_K']:g}")
                       for p in w["sequence"])
        lines.append(f"  worst periodic switching found ({w['sequences_searched']} searched): [{seq}] repeated, "
                     f"growth {w['growth_per_cycle']:.6f} per cycle -- "
                     + ("it GROWS: no certificate exists" if w["grows"] else "none found that grows"))
    lines.append(f"  claims: {c.claims}")
    lines.append(f"  {c.monodromies} monodromies, {c.seconds:.1f} s")
    return "\n".join(lines)


def _cmd_certify(args):
    from comanip.controller.design.certify import certify
    from comanip.controller.design.floquet import LoopSpec
    from comanip.controller.design.lmi import SolverFailed

    lo, hi = args.mass_range
    if not 0 < lo < hi:
        raise UserError(f"--mass-range {lo:g} {hi:g}: expected 0 < MLO < MHI [kg]")
    gains = args.human_gain_range
    if gains is not None and not 0 < gains[0] <= gains[1]:
        raise UserError(f"--human-gain-range {gains[0]:g} {gains[1]:g}: expected 0 < K1 <= K2 [N/m]")
    if args.delay_steps < 0 or (args.compensation is not None and args.compensation < 0):
        raise UserError("--delay-steps and --compensation: integers >= 0 [macro steps]")
    if not args.model_error > 0:
        raise UserError(f"--model-error {args.model_error:g}: must be > 0 (the controller's arm = s x the plant's)")
    if args.grid < 2 or args.gain_grid < 2 or args.refine < 1:
        raise UserError("--grid and --gain-grid: at least 2 points (the vertices); --refine: at least 1")
    from .design_params import certify_point, design_settings

    params = design_settings(args)
    h, D_hat = certify_point(args, params)
    spec = LoopSpec(m=lo, D=args.delay_steps, D_hat=D_hat, s=args.model_error, pose=args.pose, h=h,
                    parameters=params)
    try:
        c = certify(spec, (lo, hi), gains, n_mass=args.grid, n_gain=args.gain_grid, refine=args.refine,
                    sub_ranges=not (args.no_search or args.no_sub_ranges), dwell=not args.no_search,
                    dwell_max=args.dwell_max,
                    switching_length=args.switching_length, tol=args.tol, eps=args.eps)
    except SolverFailed as exc:
        return _solver_failed(args, exc)
    except KeyError as exc:  # split_parameters: an unknown name
        raise UserError(f"--set: {exc.args[0]}") from None
    except ArithmeticError as exc:  # the loop leaves its bounds at once: the range given is at fault
        from comanip.plant.errors import Error

        if not isinstance(exc, Error):
            raise
        raise UserError(f"--mass-range {lo:g} {hi:g}: the loop cannot be linearised there ({exc})") from None
    except ValueError as exc:  # a pose out of reach (a ParameterError names itself)
        from comanip.plant.validation import ParameterError

        if isinstance(exc, ParameterError):
            raise
        raise UserError(f"--pose: {exc}") from None
    if args.json:
        _emit_json(c.to_dict())
    else:
        print(_certify_text(c))
    return 0 if c.certified else 1


def _cmd_cycle(args):
    from comanip.controller.design import cycle_check

    c = cycle_check(args.T, args.T0, args.Phi, settling=args.settling, h=args.step)
    if args.json:
        _emit_json(c.to_dict())
    else:
        print(_cycle_text(c))
    return 0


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
    a.set_defaults(func=_cmd_analyze)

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
    s.set_defaults(func=_cmd_synthesize)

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
    m.set_defaults(func=_cmd_sample)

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
    f.add_argument("--pose", type=_pose_arg, default="target", metavar="target|initial|Q1,Q2",
                   help="the pose to linearise at: the paper's final pose (default), its initial pose, or angles")
    f.add_argument("--step", type=float, default=None, metavar="H",
                   help="macro step h [s] = the controller's sampling step (default: Controller.h, else 1e-4)")
    settings(f, "any parameter of Plant, Human or Controller (gains, T, T0, Phi, h, Human.K, T_z, T_p, ...)")
    f.add_argument("--grid", type=int, default=119, metavar="N", help="masses on the scan grid (default 119)")
    f.add_argument("--eps", type=float, default=1e-3, help="the perturbation, in scaled units (~N; default 1e-3)")
    out(f)
    f.set_defaults(func=_cmd_floquet)

    v = sub.add_parser("certify", help="one quadratic Lyapunov function for every cycle-wise sequence of loads "
                                       "(and human gains) in a range: LMIs over the one-cycle monodromies",
                       description="Whether one quadratic Lyapunov function certifies every sequence of masses (and "
                                   "human gains) that change from one control cycle to the next within the ranges "
                                   "(the loop linearised at a pose); if not, the largest certified sub-ranges, the "
                                   "smallest certified dwell time and the worst periodic switching found.")
    v.add_argument("--mass-range", nargs=2, type=float, required=True, metavar=("MLO", "MHI"), help="load range [kg]")
    v.add_argument("--human-gain-range", nargs=2, type=float, default=None, metavar=("K1", "K2"),
                   help="Human.K range [N/m] (default: Human.K fixed, 500 unless --set)")
    v.add_argument("--delay-steps", type=int, default=0, metavar="D", help="the host's delay in macro steps (0)")
    v.add_argument("--compensation", type=int, default=None, metavar="N", help="Controller.delay_steps (default: D)")
    v.add_argument("--model-error", type=float, default=1.0, metavar="S", help="the controller's arm = S x the plant's")
    v.add_argument("--pose", type=_pose_arg, default="target", metavar="target|initial|Q1,Q2",
                   help="the pose to linearise at (default: the paper's final pose)")
    v.add_argument("--step", type=float, default=None, metavar="H",
                   help="macro step h [s] = the controller's sampling step (default: Controller.h, else 1e-4)")
    settings(v, "any other parameter of Plant, Human or Controller (not the load's law: the range is the load)")
    v.add_argument("--grid", type=int, default=11, metavar="N", help="masses on the LMI grid, ends included (11)")
    v.add_argument("--gain-grid", type=int, default=3, metavar="N", help="human gains on the LMI grid (3)")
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
    v.set_defaults(func=_cmd_certify)

    c = sub.add_parser("cycle", help="check T and T0 (human bandwidth, vibration, settling) and compute Psi")
    c.add_argument("--T", type=float, default=0.01, help="cycle period [s] (default 0.01)")
    c.add_argument("--T0", type=float, default=0.005, help="estimation window [s] (default 0.005)")
    c.add_argument("--Phi", type=float, default=3.0, help="wanted average amplification (default 3)")
    c.add_argument("--settling", type=float, help="estimator settling time [s] (e.g. analyze's bound)")
    c.add_argument("--step", type=float, help="macro step h [s]: T and T0 must be multiples of it")
    out(c)
    c.set_defaults(func=_cmd_cycle)
    return parser
