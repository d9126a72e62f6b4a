"""The design commands' requests: their parameters checked, the analysis run, each answer."""

import json
import sys

from ..errors import UserError
from .reports import _analysis_text, _certify_text, _cycle_text, _floquet_text, _sampling_text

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

    from .parameters import design_settings, sample_point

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


def _cmd_floquet(args):
    from comanip.controller.design.floquet import LoopSpec, _pose, boundary, monodromy

    from .parameters import design_settings, floquet_point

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
    from .parameters import certify_point, design_settings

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
