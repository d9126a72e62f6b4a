"""The design requests: each command's arguments checked, its analysis run, its answer (``Answer``).

One function per ``comanip design`` subcommand, taking keyword arguments (the CLI's flags by their
argparse names): ``analyze``, ``synthesize``, ``sample``, ``floquet``, ``certify``, ``cycle``.  What the
caller can get wrong is a ``UserError`` of one line naming the argument as the caller wrote it
(``names``: {keyword: spelling}; the CLI passes ``CLI_NAMES``, its flags; without it the keywords).
The SDP solver's own failure stays a ``SolverFailed`` (the CLI's exit status 3).  Files are written through
``orchestrator/files.py`` (the SSV writer, the figure).
"""

from dataclasses import dataclass, field

from comanip.plant.time_grid import MACRO_STEP

from ..errors import UserError
from . import reports
from .parameters import namer, parse_delays, parse_gains, parse_pose

__all__ = ["Answer", "CLI_NAMES", "analyze", "synthesize", "sample", "floquet", "certify", "cycle", "ssv_values"]

# the keywords as ``comanip design`` spells them: its flags
CLI_NAMES = {key: "--" + key.replace("_", "-") for key in (
    "gains", "mass", "mass_range", "rho", "step", "delay_steps", "compensation", "max_radius", "set", "ssv",
    "arm_inertia", "plot", "write_ssv", "model_error", "pose", "grid", "gain_grid", "refine", "human_gain_range",
    "human_tz_range", "human_tp_range", "tz_grid", "tp_grid")}


@dataclass
class Answer:
    """A design command's answer: ``result`` the JSON object, ``text`` the report, ``status`` 0 (or 1, a negative
    answer: not certified, unstable), ``wrote`` the files written, ``refused`` a UserError to raise once the
    answer is shown (a file that was not written: the analysis itself stands)."""

    result: dict
    text: str
    status: int = 0
    wrote: list = field(default_factory=list)
    refused: UserError = None


def ssv_values(gains, M_min, M_max):
    """The designed Controller parameters under the names ``comanip run --ssv`` reads."""
    values = {"Controller.p": len(gains) - 1}
    values.update({f"Controller.K_{i}": float(k) for i, k in enumerate(gains)})
    values["Controller.M_min"] = float(M_min)
    values["Controller.M_max"] = float(M_max)
    return values


def _write_ssv(answer, path, gains, M_min, M_max, description):
    """Write the gains as an SSV at ``path``: recorded in ``answer.wrote``, or its refusal in ``answer.refused``."""
    from ..system.ssv import write_ssv

    try:
        write_ssv(path, ssv_values(gains, M_min, M_max), name="design", description=description)
    except OSError as exc:
        answer.refused = UserError(f"cannot write {path}: {exc.strerror or exc}")
    else:
        answer.wrote.append(path)


def analyze(gains="1e5,-5", mass=(10.0, 50.0), rho=None, write_ssv=None, names=None):
    """Certify ``gains`` over the ``mass`` range [kg] (eq. 15): rho_max [1/s], P, ISS gain, settling; with
    ``write_ssv`` the certified gains as an SSV file.  Status 1: not certifiable."""
    from comanip.controller.design import analyze as certify_gains

    n = namer(names)
    a = certify_gains(parse_gains(gains, n), mass[0], mass[1], rho=rho)
    answer = Answer(a.to_dict(), reports.analysis_text(a), 0 if a.certified else 1)
    if write_ssv:
        if not a.certified:
            answer.refused = UserError(f"not writing {write_ssv}: the gains are not certified ({a.reason})")
        else:
            _write_ssv(answer, write_ssv, a.gains, a.M_min, a.M_max,
                       f"estimator gains certified for rho = {a.rho:.6g} 1/s")
    return answer


def synthesize(p=1, Kp=-5.0, mass=(10.0, 50.0), rho=4000.0, step=MACRO_STEP, delay_steps=None, compensation=None,
               max_radius=0.99, write_ssv=None, names=None):
    """Gains K_0..K_{p-1} for the decay rate ``rho`` [1/s] with the top gain ``Kp`` over ``mass`` [kg], checked on
    the sampled loop at ``step`` [s]; with ``delay_steps`` rho is lowered until that loop's spectral radius is below
    ``max_radius`` for every host delay.  An infeasible design is a UserError."""
    from comanip.controller.design import DesignInfeasible, sample_analysis, synthesize_for_delays
    from comanip.controller.design import synthesize as synthesize_gains

    n = namer(names)
    delays = parse_delays(delay_steps, n)
    try:
        if delay_steps is None:
            s = synthesize_gains(p, Kp, mass[0], mass[1], rho)
            sampled, note = sample_analysis(s.gains, s.M_min, s.M_max, step), None
        else:
            r = synthesize_for_delays(p, Kp, mass[0], mass[1], rho, step, delay_steps=delays,
                                      compensation=compensation, max_radius=max_radius)
            s, sampled = r.synthesis, r.sampled
            note = (f"rho lowered from {r.rho_requested:g} to {r.rho:.6g} 1/s: the largest rho whose sampled loop "
                    f"has a spectral radius below {r.max_radius:g} for host delays {delays}") if r.lowered else None
    except DesignInfeasible as exc:
        raise UserError(str(exc)) from None
    result = s.to_dict()
    result["sampled"] = sampled.to_dict()
    if delay_steps is not None:
        result.update(rho_requested=rho, rho_lowered=note is not None, max_radius=max_radius)
    answer = Answer(result, reports.synthesis_text(s, sampled, note, step))
    if write_ssv:
        _write_ssv(answer, write_ssv, s.gains, s.M_min, s.M_max, f"estimator gains synthesised for rho = {s.rho:g} 1/s")
    return answer


def sample(gains=None, mass=(10.0, 50.0), step=None, delay_steps=None, compensation=None, set=(), ssv=(),
           arm_inertia=None, plot=None, names=None):
    """The sampled estimation loop alone at the macro step (``step`` [s], else Controller.h of ``ssv``/``set``,
    else 1e-4) over ``mass`` [kg]; ``plot`` a PNG of its spectral radius.  Status 1: unstable somewhere."""
    from comanip.controller.design import plot_spectral_radius, sample_analysis

    from .parameters import arm_inertia as inertia_of
    from .parameters import design_settings, sample_point

    n = namer(names)
    params = design_settings(ssv, set, n)
    gains, h, compensation = sample_point(params, gains, step, compensation, n)
    inertia = inertia_of(arm_inertia, n)
    s = sample_analysis(gains, mass[0], mass[1], h, arm_inertia=inertia, delay_steps=parse_delays(delay_steps, n),
                        compensation=compensation)
    answer = Answer(s.to_dict(), reports.sampling_text(s), 0 if s.stable else 1)
    answer.result["parameters"] = params
    if plot:
        try:
            plot_spectral_radius(plot, gains, mass[0], mass[1], h, arm_inertia=inertia)
        except OSError as exc:
            raise UserError(f"cannot write {plot}: {exc.strerror or exc}") from None
        answer.result["plot"] = plot
        answer.wrote.append(plot)
    return answer


def _delays_and_model_error(delay_steps, compensation, model_error, n):
    if delay_steps < 0 or (compensation is not None and compensation < 0):
        raise UserError(f"{n('delay_steps')} and {n('compensation')}: integers >= 0 [macro steps]")
    if not model_error > 0:
        raise UserError(f"{n('model_error')} {model_error:g}: must be > 0 (the controller's arm = s x the plant's)")


def _mass_range(mass_range, n):
    lo, hi = mass_range
    if not 0 < lo < hi:
        raise UserError(f"{n('mass_range')} {lo:g} {hi:g}: expected 0 < MLO < MHI [kg]")
    return lo, hi


def _loop_errors(exc, given, n):
    """The UserError of an analysis of the loop that failed because of what was given (``given``: the mass or
    range), or None (a bug: the caller re-raises)."""
    from comanip.plant.errors import Error
    from comanip.plant.validation import ParameterError

    if isinstance(exc, KeyError):  # split_parameters: an unknown name
        return UserError(f"{n('set')}: {exc.args[0]}")
    if isinstance(exc, ArithmeticError) and isinstance(exc, Error):  # the loop leaves its bounds at once
        return UserError(f"{given}: the loop cannot be linearised there ({exc})")
    if isinstance(exc, ValueError) and not isinstance(exc, (ArithmeticError, ParameterError)):  # a pose out of reach
        return UserError(f"{n('pose')}: {exc}")
    return None  # a ParameterError names itself (the caller re-raises it), anything else is a bug


def floquet(mass=None, mass_range=None, delay_steps=0, compensation=None, model_error=1.0, pose="target", step=None,
            set=(), ssv=(), grid=119, eps=1e-3, names=None):
    """The complete sampled loop over one cycle: the spectral radius of its monodromy at the constant load ``mass``
    [kg] (default Plant.m_final of ``ssv``/``set``, else 10), or the lightest stable mass in ``mass_range`` [kg];
    host delay ``delay_steps``, compensation D^ (default: D), model error s, the ``pose`` linearised at.  Status 1:
    unstable at the mass, or over the whole range."""
    from comanip.controller.design.floquet import LoopSpec, _pose, boundary, monodromy
    from comanip.controller.design.jsonable import jsonable

    from .parameters import design_settings, floquet_point

    n = namer(names)
    _delays_and_model_error(delay_steps, compensation, model_error, n)
    pose = parse_pose(pose, n)
    params = design_settings(ssv, set, n)
    mass, h, D_hat = floquet_point(params, mass, mass_range, step, delay_steps, compensation, n)
    if not mass > 0:
        raise UserError(f"{n('mass')} {mass:g}: must be > 0 kg")
    given = f"{n('mass')} {mass:g}"
    spec = LoopSpec(m=mass, D=delay_steps, D_hat=D_hat, s=model_error, pose=pose, h=h, parameters=params)
    try:
        q = _pose(pose, params)
        head = reports.floquet_head(delay_steps, D_hat, model_error, h, q)
        if mass_range is None:
            mono = monodromy(spec, eps)
            result = {"spectral_radius": mono.spectral_radius, "stable": mono.spectral_radius < 1,
                      "multipliers": [[float(z.real), float(z.imag)] for z in mono.eigenvalues],
                      "mass_kg": mass, "method": mono.method, "states": len(mono.names),
                      "live_states": int(mono.live.sum()), "seconds": mono.seconds}
            text = reports.floquet_text(f"{head} m = {mass:g} kg", mono=mono)
            status = 0 if mono.spectral_radius < 1 else 1
        else:
            lo, hi = _mass_range(mass_range, n)
            given = f"{n('mass_range')} {lo:g} {hi:g}"
            b = boundary(spec, lo, hi, n_grid=grid, eps=eps)
            result = {"mass_boundary_kg": b.boundary, "verdict": b.verdict, "lightest_stable_kg": b.lightest_stable,
                      "crossings": b.crossings, "stable_intervals": b.stable_intervals, "grid": b.grid,
                      "spectral_radius": b.grid[-1][1] if b.grid else None, "seconds": b.seconds,
                      "monodromies": b.n_monodromies}
            text = reports.floquet_text(f"{head} over [{lo:g}, {hi:g}] kg", bound=b)
            status = 1 if b.verdict == "unstable over the range" else 0
    except (KeyError, ArithmeticError, ValueError) as exc:
        refusal = _loop_errors(exc, given, n)
        if refusal is None:
            raise
        raise refusal from None
    result.update(delay_steps=delay_steps, compensation=D_hat, model_error=model_error, step_s=h,
                  pose_rad=list(q), parameters=params)
    return Answer(jsonable(result), text, status)


def certify(mass_range, human_gain_range=None, delay_steps=0, compensation=None, model_error=1.0, pose="target",
            step=None, set=(), ssv=(), grid=11, gain_grid=3, refine=2, tol=0.25, dwell_max=256, switching_length=10,
            no_search=False, no_sub_ranges=False, eps=1e-3, names=None, human_tz_range=None, human_tp_range=None,
            tz_grid=2, tp_grid=2):
    """Whether one quadratic Lyapunov function certifies every cycle-wise sequence of masses in ``mass_range`` [kg]
    (and of Human.K in ``human_gain_range`` [N/m], Human.T_z in ``human_tz_range`` and Human.T_p in
    ``human_tp_range`` [s], gridded at ``tz_grid``, ``tp_grid`` points, default 2: the ends); if not, the largest
    certified sub-ranges (``tol`` [kg]), the smallest certified dwell time (up to ``dwell_max`` cycles) and the
    worst periodic switching found.  Status 1: not certified."""
    from comanip.controller.design.certify import certify as certify_loop
    from comanip.controller.design.floquet import LoopSpec

    from .parameters import certify_point, design_settings

    n = namer(names)
    lo, hi = _mass_range(mass_range, n)
    gains = human_gain_range
    if gains is not None and not 0 < gains[0] <= gains[1]:
        raise UserError(f"{n('human_gain_range')} {gains[0]:g} {gains[1]:g}: expected 0 < K1 <= K2 [N/m]")
    times = _human_times(human_tz_range, human_tp_range, tz_grid, tp_grid, n)
    _delays_and_model_error(delay_steps, compensation, model_error, n)
    if grid < 2 or gain_grid < 2 or refine < 1:
        raise UserError(f"{n('grid')} and {n('gain_grid')}: at least 2 points (the vertices); {n('refine')}: "
                        "at least 1")
    pose = parse_pose(pose, n)
    params = design_settings(ssv, set, n)
    h, D_hat = certify_point(params, gains, step, delay_steps, compensation, n, times)
    spec = LoopSpec(m=lo, D=delay_steps, D_hat=D_hat, s=model_error, pose=pose, h=h, parameters=params)
    try:
        c = certify_loop(spec, (lo, hi), gains, n_mass=grid, n_gain=gain_grid, refine=refine,
                         sub_ranges=not (no_search or no_sub_ranges), dwell=not no_search, dwell_max=dwell_max,
                         switching_length=switching_length, tol=tol, eps=eps, human_tz_range=human_tz_range,
                         human_tp_range=human_tp_range, n_tz=tz_grid, n_tp=tp_grid)
    except (KeyError, ArithmeticError, ValueError) as exc:
        refusal = _loop_errors(exc, f"{n('mass_range')} {lo:g} {hi:g}", n)
        if refusal is None:
            raise
        raise refusal from None
    return Answer(c.to_dict(), reports.certify_text(c), 0 if c.certified else 1)


def _human_times(tz_range, tp_range, tz_grid, tp_grid, n):
    """The human's times given as ranges ({'T_z': range, 'T_p': range}), checked: 0 <= T_z lo <= hi, 0 < T_p lo <= hi
    [s] (H(s) = K (T_z s + 1)/(T_p s + 1), plant/ranges.py), grids of at least 2 points."""
    for key, r, least, word in (("human_tz_range", tz_range, 0.0, "0 <="), ("human_tp_range", tp_range, None, "0 <")):
        if r is not None and not ((r[0] >= 0.0 if least is not None else r[0] > 0.0) and r[0] <= r[1]):
            raise UserError(f"{n(key)} {r[0]:g} {r[1]:g}: expected {word} T1 <= T2 [s]")
    if tz_grid < 2 or tp_grid < 2:
        raise UserError(f"{n('tz_grid')} and {n('tp_grid')}: at least 2 points (the ends)")
    return {name: r for name, r in (("T_z", tz_range), ("T_p", tp_range)) if r is not None}


def cycle(T=0.01, T0=0.005, Phi=3.0, settling=None, step=None):
    """Check the cycle T [s] and estimation window T0 [s] (human bandwidth, vibration, settling [s]) and compute
    Psi for the wanted amplification ``Phi`` (Section IV-B, eq. 31)."""
    from comanip.controller.design import cycle_check

    c = cycle_check(T, T0, Phi, settling=settling, h=step)
    return Answer(c.to_dict(), reports.cycle_text(c))
