"""The parameters ``comanip design floquet`` and ``design sample`` analyse: the run's own, or refused.

Every prediction is made at the parameters that would be simulated (issue 33): the values of ``--ssv``
files and ``--set`` (later ones win, as in ``comanip run``), checked by the rule of every other command
against the models' parameter tables, and the options.  A value the analysis cannot honour, or one
that contradicts an option, is refused with one line (exit status 2), never echoed as if analysed.

``floquet`` honours every Plant, Human and Controller parameter but the ones below; ``sample`` (the
estimation loop alone) honours only the estimator's: Controller.p, K_0..K_p, h and delay_steps.
"""

from comanip.plant.time_grid import MACRO_STEP
from comanip.plant.validation import require_positive

from ..errors import UserError

__all__ = ["design_settings", "floquet_point", "sample_point", "certify_point"]

# what the estimation loop alone (controller/design/sampling.py) models: the rest is refused by ``sample``
SAMPLE_HONOURS = ("Controller.p", "Controller.h", "Controller.delay_steps") + tuple(
    f"Controller.K_{i}" for i in range(6))


def design_settings(args):
    """{'Component.name': value} of ``--ssv`` files then ``--set`` assignments, each checked (UserError if not)."""
    from comanip.orchestrator.system.ssv import read_ssv

    from ..scenario.tables import model_tables
    from ..scenario.values import Setting, check_value, parse_assignment

    models = model_tables()
    out = {}
    for path in getattr(args, "ssv", None) or []:
        try:
            values = read_ssv(path)
        except OSError as exc:
            raise UserError(f"--ssv {path}: {exc.strerror or exc}") from None
        for key, value in values.items():
            comp = key.partition(".")[0]
            if comp not in models.fmus:
                raise UserError(f"--ssv {path}: {key}: no component {comp!r} (components: "
                                f"{', '.join(models.fmus)})")
            out[key] = check_value(key, Setting(value, f"--ssv {path} ({key})", True), models.fmus[comp])
    for text in args.set:
        key, value = parse_assignment(text, models, "--set")
        out[key] = check_value(key, Setting(value, f"--set {text}", True), models.fmus[key.partition(".")[0]])
    return out


def _step(args, params):
    """The macro step h [s]: --step, else Controller.h given, else 1e-4; the two given and different: refused."""
    given = params.get("Controller.h")
    if args.step is not None and given is not None and float(given) != args.step:
        raise UserError(f"Controller.h = {float(given):g} s and --step {args.step:g}: the analysis "
                        "has the controller sample once per macro step (give one of them, or the same value)")
    h = args.step if args.step is not None else float(given) if given is not None else MACRO_STEP
    params["Controller.h"] = h = require_positive("h", h)  # ParameterError: one line, as the other commands
    return h


def _compensation(args, params, default):
    given = params.get("Controller.delay_steps")
    if args.compensation is not None and given is not None and int(given) != args.compensation:
        raise UserError(f"Controller.delay_steps = {given} and --compensation {args.compensation}: "
                        "give one of them, or the same value")
    if args.compensation is not None:
        return args.compensation
    return default if given is None else int(given)


def floquet_point(args, params):
    """(mass [kg], h [s], D_hat) of ``design floquet`` from its options and ``params`` (updated with h, D_hat).

    Refused: a time-varying load (Plant.m_law != 0 or Plant.m_delta != 0: the analysis has a constant one),
    Plant.m_final beside a --mass that differs or a --mass-range, Controller.h beside a --step that differs,
    Controller.delay_steps beside a --compensation that differs.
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
    if m_final is not None and args.mass_range is not None:
        raise UserError(f"Plant.m_final = {m_final:g} kg and --mass-range: give one of them")
    if m_final is not None and args.mass is not None and float(m_final) != args.mass:
        raise UserError(f"Plant.m_final = {m_final:g} kg and --mass {args.mass:g}: give one of them")
    mass = args.mass if args.mass is not None else float(m_final) if m_final is not None else 10.0
    if args.mass_range is not None:
        mass = args.mass_range[0]
    h = _step(args, params)
    D_hat = _compensation(args, params, args.delay_steps)
    params["Controller.delay_steps"] = D_hat
    return mass, h, D_hat


def sample_point(args, params):
    """(gains, h, compensation) of ``design sample`` from its options and ``params``; anything else refused."""
    from comanip.controller.parameters import CONTROLLER_PARAMETERS

    from .requests import parse_gains

    other = sorted(k for k in params if k not in SAMPLE_HONOURS)
    if other:
        raise UserError(f"{other[0]} is not in the estimation loop it analyses (the estimator's "
                        "Controller.p, K_i, h and delay_steps only): design floquet analyses the whole loop")
    named = [k for k in params if k.startswith("Controller.K_") or k == "Controller.p"]
    if named and args.gains is not None:
        raise UserError(f"--gains and {named[0]}: give the gains one way")
    if args.gains is not None:
        gains = parse_gains(args.gains)
    else:
        p = int(params.get("Controller.p", CONTROLLER_PARAMETERS["p"][0]))
        gains = [float(params.get(f"Controller.K_{i}", CONTROLLER_PARAMETERS[f"K_{i}"][0])) for i in range(p + 1)]
    h = _step(args, params)
    given = params.get("Controller.delay_steps")
    compensation = _compensation(args, params, None if given is None else int(given))
    return gains, h, compensation


def certify_point(args, params):
    """(h [s], D_hat) of ``design certify`` from its options and ``params`` (updated with h, D_hat).

    Refused: the load's law (every Plant.m_*: m_law, m_final, m_a, ...; the mass range is the load), Human.K
    beside a --human-gain-range, and what ``floquet_point`` refuses for h and the compensation.
    """
    law = sorted(k for k in params if k.startswith("Plant.m_"))  # m_law and every law's parameters
    if law:
        raise UserError(f"{law[0]}: the load is --mass-range's (any sequence of cycle-wise masses in it); "
                        "leave the mass law unset")
    if args.human_gain_range is not None and "Human.K" in params:
        raise UserError("Human.K and --human-gain-range: give the human's gain one way")
    h = _step(args, params)
    D_hat = _compensation(args, params, args.delay_steps)
    params["Controller.delay_steps"] = D_hat
    return h, D_hat
