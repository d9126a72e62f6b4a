"""``comanip.simulate``: the main job as a function, the library session without an output folder.

The paper scenario (or any system) with the caller's changes, every check of ``make_plan`` first, the
results and metrics.json's numbers back::

    import comanip
    outcome = comanip.simulate(mode="es", stop_time=2.0, parameters={"Controller.Phi": 2.0})
    outcome.metrics["es"]["amplification_commanded"]      # per-cycle median of mean F_R / mean F_H, x and y
    outcome.results["es"]["Plant.x"]            # the load's x [m] at every macro step

It raises ``UserError`` (a bad value or file, one line, also a value an FMU refuses at initialisation)
before anything runs, and ``SimulationError`` (with ``kind``, ``component``, ``time``, ... and the partial
``result``) for a run that fails.  The run is ``comanip run``'s session (``session.Session``).
"""

from ..cosim.loop_build import LOOPS
from ..scenario.plan import MODES, PYTHON_NAMES, RunRequest
from .session import Session

__all__ = ["simulate"]


def simulate(ssp=None, *, mode="es", stop_time=None, step=None, scheme=None, ssv=(), parameters=None,
             output_every=None, native=False, loop=None):
    """Co-simulate a system (default: the paper scenario) and return its ``Outcome``.

    ssp: an .ssp archive or .ssd file; mode: 'es', 'baseline' or 'both'; stop_time, step [s];
    scheme: 'gauss-seidel' or 'jacobi'; ssv: parameter set files; parameters: {'Component.name':
    value} over the system's and the files'.  Values are checked as ``comanip run`` checks them.
    native: True for the native C twins of comanip's FMUs, or the component names that take theirs
    (docs/native-twins.md; comanip's own system only).  loop: 'python' or 'compiled', the master's step loop
    (default: compiled where every FMU is native; docs/design.md, "The stepping loop"); each result's
    ``info["loop"]`` names the loop that ran.  The run is ``comanip run``'s session
    (``session.Session``) without an output folder; a mode that fails raises its SimulationError.
    """
    from ..errors import UserError
    from ..scenario import arguments as a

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
    outcome = Session(request, ssp=a.path("ssp", ssp), native=a.components("native", native),
                      runtime={"loop": loop}).run()
    if outcome.error is not None:
        raise outcome.error
    return outcome
