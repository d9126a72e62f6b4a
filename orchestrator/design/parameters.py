"""The parameters a design request analyses: the run's own, or refused.

Every prediction is made at the parameters that would be simulated (issue 33): the values of ``ssv``
files and ``set`` assignments (later ones win, as in ``comanip run``), checked by the rule of every other
command against the models' parameter tables, and the options.  A value the analysis cannot honour, or one
that contradicts an option, is refused with one line (``UserError``, exit status 2), never echoed as if
analysed.  Each message names an argument as the caller wrote it: ``n(key)``, from ``namer(names)``
(``comanip design`` passes its flags, ``requests.CLI_NAMES``; a Python caller's keywords stand as written).

``floquet`` honours every Plant, Human and Controller parameter but the ones below; ``sample`` (the
estimation loop alone) honours only the estimator's: Controller.p, K_0..K_p, h and delay_steps.
"""

from comanip.plant.time_grid import MACRO_STEP
from comanip.plant.validation import require_positive

from ..errors import UserError

__all__ = ["namer", "parse_gains", "parse_delays", "parse_pose", "arm_inertia", "design_settings", "floquet_point",
           "sample_point", "certify_point", "SAMPLE_HONOURS"]

# what the estimation loop alone (controller/design/sampling.py) models: the rest is refused by ``sample``
SAMPLE_HONOURS = ("Controller.p", "Controller.h", "Controller.delay_steps") + tuple(
    f"Controller.K_{i}" for i in range(6))


def namer(names=None):
    """``n(key)``: how the caller spells the argument ``key`` (``names[key]``, else ``key`` itself)."""
    names = names or {}
    return lambda key: names.get(key, key)


def parse_gains(text, n=namer()):
    """'1e5,-5' (or a list of numbers) -> [100000.0, -5.0]; a malformed list is a UserError."""
    parts = [str(s).strip() for s in text] if isinstance(text, (list, tuple)) else \
        [s.strip() for s in str(text).split(",")]
    out = []
    for i, s in enumerate(parts):
        try:
            out.append(float(s))
        except ValueError:
            raise UserError(
                f"{n('gains')} {text!r}: K_{i} = {s!r} is not a number (expected K0,K1[,..,Kp], e.g. 1e5,-5)"
            ) from None
    return out


def parse_delays(text, n=namer()):
    """'0,1,2' (or a list of integers) -> [0, 1, 2] (None: [0]); a malformed list is a UserError."""
    if text is None:
        return [0]
    out = []
    for part in text if isinstance(text, (list, tuple)) else str(text).split(","):
        try:
            d = int(str(part).strip())
        except ValueError:
            d = -1
        if not 0 <= d <= 16:
            raise UserError(f"{n('delay_steps')} {text!r}: {str(part).strip()!r} is not an integer in [0, 16] "
                            "(host delays in macro steps, e.g. 0,1,2)")
        out.append(d)
    return out


def parse_pose(text, n=namer()):
    """'target', 'initial' or 'Q1,Q2' [rad] (or a pair of numbers) -> the pose floquet and certify linearise at."""
    if text in ("target", "initial"):
        return text
    if isinstance(text, (list, tuple)) and len(text) == 2:
        return tuple(float(q) for q in text)
    try:
        q1, q2 = (float(v) for v in str(text).split(","))
    except ValueError:
        raise UserError(f"{n('pose')} {text!r}: 'target', 'initial' or Q1,Q2 [rad]") from None
    return (q1, q2)


def arm_inertia(text, n=namer()):
    """The arm's Cartesian inertia [kg] ``sample`` compensates one step late: None 0, 'paper' its eigenvalues at
    the paper's pose, or 'KG[,KG]'."""
    if text is None:
        return 0.0
    if text.strip().lower() == "paper":
        from comanip.controller.design import cartesian_arm_inertia

        return cartesian_arm_inertia()
    try:
        return [float(s) for s in text.split(",")]
    except ValueError:
        raise UserError(f"{n('arm_inertia')} {text!r}: expected 'paper' or KG[,KG] (kg, >= 0)") from None


def design_settings(ssv=(), assignments=(), n=namer()):
    """{'Component.name': value} of the ``ssv`` files then the 'C.p=V' ``assignments``, each checked (UserError)."""
    from comanip.orchestrator.system.ssv import read_ssv

    from ..scenario.tables import model_tables
    from ..scenario.values import Setting, check_value, parse_assignment

    models = model_tables()
    out = {}
    for path in ssv or []:
        try:
            values = read_ssv(path)
        except OSError as exc:
            raise UserError(f"{n('ssv')} {path}: {exc.strerror or exc}") from None
        for key, value in values.items():
            comp = key.partition(".")[0]
            if comp not in models.fmus:
                raise UserError(f"{n('ssv')} {path}: {key}: no component {comp!r} (components: "
                                f"{', '.join(models.fmus)})")
            out[key] = check_value(key, Setting(value, f"{n('ssv')} {path} ({key})", True), models.fmus[comp])
    for text in assignments or []:
        key, value = parse_assignment(text, models, n("set"))
        out[key] = check_value(key, Setting(value, f"{n('set')} {text}", True), models.fmus[key.partition(".")[0]])
    return out


def _step(step, params, n):
    """The macro step h [s]: ``step``, else Controller.h given, else 1e-4; the two given and different: refused."""
    given = params.get("Controller.h")
    if step is not None and given is not None and float(given) != step:
        raise UserError(f"Controller.h = {float(given):g} s and {n('step')} {step:g}: the analysis "
                        "has the controller sample once per macro step (give one of them, or the same value)")
    h = step if step is not None else float(given) if given is not None else MACRO_STEP
    params["Controller.h"] = h = require_positive("h", h)  # ParameterError: one line, as the other commands
    return h


def _compensation(compensation, params, default, n):
    given = params.get("Controller.delay_steps")
    if compensation is not None and given is not None and int(given) != compensation:
        raise UserError(f"Controller.delay_steps = {given} and {n('compensation')} {compensation}: "
                        "give one of them, or the same value")
    if compensation is not None:
        return compensation
    return default if given is None else int(given)


def floquet_point(params, mass, mass_range, step, delay_steps, compensation, n=namer()):
    """(mass [kg], h [s], D_hat) of ``design floquet`` from its options and ``params`` (updated with h, D_hat).

    Refused: a time-varying load (Plant.m_law != 0 or Plant.m_delta != 0: the analysis has a constant one),
    Plant.m_final beside a ``mass`` that differs or a ``mass_range``, Controller.h beside a ``step`` that differs,
    Controller.delay_steps beside a ``compensation`` that differs.
    """
    law = params.get("Plant.m_law", 0)
    if law != 0:
        raise UserError(f"Plant.m_law = {law:g}: the analysis has a constant load (the exponential law's "
                        "m_final); for a load that switches or follows a table: comanip design certify")
    delta = params.get("Plant.m_delta", 0.0)
    if delta != 0:
        raise UserError(f"Plant.m_delta = {delta:g} kg: the analysis has a constant load (the mass "
                        "law's m_final); leave Plant.m_delta unset or 0")
    m_final = params.pop("Plant.m_final", None)
    if m_final is not None and mass_range is not None:
        raise UserError(f"Plant.m_final = {m_final:g} kg and {n('mass_range')}: give one of them")
    if m_final is not None and mass is not None and float(m_final) != mass:
        raise UserError(f"Plant.m_final = {m_final:g} kg and {n('mass')} {mass:g}: give one of them")
    mass = mass if mass is not None else float(m_final) if m_final is not None else 10.0
    if mass_range is not None:
        mass = mass_range[0]
    h = _step(step, params, n)
    D_hat = _compensation(compensation, params, delay_steps, n)
    params["Controller.delay_steps"] = D_hat
    return mass, h, D_hat


def sample_point(params, gains, step, compensation, n=namer()):
    """(gains, h, compensation) of ``design sample`` from its options and ``params``; anything else refused."""
    from comanip.controller.parameters import CONTROLLER_PARAMETERS

    other = sorted(k for k in params if k not in SAMPLE_HONOURS)
    if other:
        raise UserError(f"{other[0]} is not in the estimation loop it analyses (the estimator's "
                        "Controller.p, K_i, h and delay_steps only): design floquet analyses the whole loop")
    named = [k for k in params if k.startswith("Controller.K_") or k == "Controller.p"]
    if named and gains is not None:
        raise UserError(f"{n('gains')} and {named[0]}: give the gains one way")
    if gains is not None:
        gains = parse_gains(gains, n)
    else:
        p = int(params.get("Controller.p", CONTROLLER_PARAMETERS["p"][0]))
        gains = [float(params.get(f"Controller.K_{i}", CONTROLLER_PARAMETERS[f"K_{i}"][0])) for i in range(p + 1)]
    h = _step(step, params, n)
    given = params.get("Controller.delay_steps")
    compensation = _compensation(compensation, params, None if given is None else int(given), n)
    return gains, h, compensation


def certify_point(params, human_gain_range, step, delay_steps, compensation, n=namer(), human_times=()):
    """(h [s], D_hat) of ``design certify`` from its options and ``params`` (updated with h, D_hat).

    Refused: the load's law (every Plant.m_*: m_law, m_final, m_a, ...; the mass range is the load), Human.K
    beside a ``human_gain_range`` (Human.T_z, Human.T_p beside theirs: ``human_times``, the names of the human's
    times given as ranges), and what ``floquet_point`` refuses for h and the compensation.
    """
    law = sorted(k for k in params if k.startswith("Plant.m_"))  # m_law and every law's parameters
    if law:
        raise UserError(f"{law[0]}: the load is {n('mass_range')}'s (any sequence of cycle-wise masses in it); "
                        "leave the mass law unset")
    if human_gain_range is not None and "Human.K" in params:
        raise UserError(f"Human.K and {n('human_gain_range')}: give the human's gain one way")
    for name in human_times:
        if f"Human.{name}" in params:
            key = "human_" + name.replace("_", "").lower() + "_range"
            raise UserError(f"Human.{name} and {n(key)}: give the human's {name} one way")
    h = _step(step, params, n)
    D_hat = _compensation(compensation, params, delay_steps, n)
    params["Controller.delay_steps"] = D_hat
    return h, D_hat
