"""Running a plan: one co-simulation per mode through the master, its metrics; the Python API's ``simulate``.

``simulate`` is the main job as a function: the paper scenario (or any system)
with the caller's changes, every check of ``make_plan`` first, the results and
metrics.json's numbers back::

    import comanip
    outcome = comanip.simulate(mode="es", stop_time=2.0, parameters={"Controller.Phi": 2.0})
    outcome.metrics["es"]["amplification_commanded"]      # per-cycle median of mean F_R / mean F_H, x and y
    outcome.results["es"]["Plant.x"]            # the load's x [m] at every macro step

It raises ``UserError`` (a bad value or file, one line) before anything runs, and
``SimulationError`` (with ``kind``, ``component``, ``time``, ... and the partial
``result``) for a run that fails.
"""

from dataclasses import dataclass, field

from .plan import MODES, PYTHON_NAMES, RunRequest, make_plan
from .system import open_system

LOOPS = ("python", "compiled")  # the master's step loops (cosim.compiled, cosim.engine)

__all__ = ["Outcome", "simulate", "master_options", "cycle_settings", "run_metrics", "run_mode"]


def cycle_settings(values):
    """(T, T0, Phi, F_max) of a run: the controller's cycle [s], its Phi, the human's saturation [N].

    ``values``: {'Component.name': value} applied (missing or non-numeric: the FMUs' defaults).
    """
    from comanip.controller.parameters import CONTROLLER_PARAMETERS as C
    from comanip.plant.parameters import HUMAN_PARAMETERS as H

    def value(key, default):
        v = values.get(key)
        return v if isinstance(v, (int, float)) and not isinstance(v, bool) else default

    return (value("Controller.T", C["T"][0]), value("Controller.T0", C["T0"][0]),
            value("Controller.Phi", C["Phi"][0]), value("Human.F_max", H["F_max"][0]))


def run_metrics(result, values, every_step=True):
    """metrics.json's numbers of one run (``cosim.metrics.mode_metrics``) with the cycle of ``values``."""
    from ..cosim.metrics import mode_metrics

    T, T0, _, F_max = cycle_settings(values)
    return mode_metrics(result, T, T0, F_max, every_step=every_step)


def master_options(plan, mode, **runtime):
    """The master's options for ``mode`` of ``plan``; ``runtime``: progress, real_time, late_budget, cpu, ...."""
    from ..cosim.master import MasterOptions

    return MasterOptions(step_size=plan.step, stop_time=plan.stop, start_time=plan.start, scheme=plan.scheme,
                         output_interval=plan.every, parameters=plan.parameters(mode), **runtime)


def run_mode(plan, mode, **runtime):
    """(result, applied) of one mode: the co-simulation through the master, the FMUs freed afterwards."""
    from ..cosim.master import CoSimulation

    with CoSimulation(plan.system, master_options(plan, mode, **runtime)) as sim:
        applied = plan.applied(mode, getattr(sim, "applied_delays", {}))
        return sim.run(), applied


@dataclass
class Outcome:
    """What ``simulate`` returns: per mode ('es', 'baseline', or 'run'), the result, metrics and values applied."""

    plan: object
    results: dict = field(default_factory=dict)  # mode -> cosim.results.Result
    metrics: dict = field(default_factory=dict)  # mode -> metrics.json's numbers
    applied: dict = field(default_factory=dict)  # mode -> {'C.name': {'value', 'source'}}


def simulate(ssp=None, *, mode="es", stop_time=None, step=None, scheme=None, ssv=(), parameters=None,
             output_every=None, native=False, loop=None):
    """Co-simulate a system (default: the paper scenario) and return its ``Outcome``.

    ssp: an .ssp archive or .ssd file; mode: 'es', 'baseline' or 'both'; stop_time, step [s];
    scheme: 'gauss-seidel' or 'jacobi'; ssv: parameter set files; parameters: {'Component.name':
    value} over the system's and the files'.  Values are checked as ``comanip run`` checks them.
    native: True for the native C twins of comanip's FMUs, or the component names that take theirs
    (docs/native-twins.md; comanip's own system only).  loop: 'python' or 'compiled', the master's step loop
    (default: compiled where every FMU is native; docs/design.md, "The stepping loop"); each result's
    ``info["loop"]`` names the loop that ran.
    """
    from ..errors import UserError
    from . import arguments as a

    if mode not in (None, "both", *MODES):
        raise UserError(f"mode={mode!r}: 'es', 'baseline' or 'both'")
    if scheme is not None and not isinstance(scheme, str):
        raise UserError(f"scheme={scheme!r}: 'gauss-seidel' or 'jacobi'")
    if loop not in (None, *LOOPS):
        raise UserError(f"loop={loop!r}: 'python' or 'compiled'")
    request = RunRequest(mode=mode, stop_time=a.real_number("stop_time", stop_time), step=a.real_number("step", step),
                         scheme=scheme, ssv=a.paths("ssv", ssv),
                         parameters=a.parameter_values("parameters", parameters),
                         output_every=a.integer("output_every", output_every), names=dict(PYTHON_NAMES))
    with open_system(a.path("ssp", ssp), option="ssp", native=a.components("native", native),
                     native_option="native") as opened:
        plan = make_plan(request, opened)
        outcome = Outcome(plan)
        for m in plan.modes:
            result, applied = run_mode(plan, m, loop=loop)
            values = {k: a["value"] for k, a in applied.items()}
            outcome.results[m], outcome.applied[m] = result, applied
            outcome.metrics[m] = run_metrics(result, values, every_step=plan.every == 1)
    return outcome
