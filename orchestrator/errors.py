"""comanip's exceptions, in one module: what went wrong, as fields.

* ``UserError``: something the user gave is wrong (an option, a file, a parameter value); its
  message is one line that names it and what is allowed.  The command line prints it and exits 2.
* ``SimulationError``: a co-simulation that could not be set up or did not finish.  Its fields
  say where and why, so that ``comanip run``, ``comanip sweep`` and Python callers decide from
  them, never from the message's words: ``kind`` (one of ``KINDS``), ``component``, ``call``
  (the FMI function, e.g. ``fmi2DoStep``), ``status`` (the FMI status it returned), ``time``
  [s], ``parameter`` (a refused parameter's name), ``result`` (what was simulated, if anything).
* ``Error`` (``comanip.Error``): the base of all of them and of every other exception comanip raises on
  purpose (the models', the wire protocols', the system readers'; ``plant/errors.py``).
* ``Interrupted``: Ctrl-C (SIGINT) or SIGTERM; exit status 128 + the signal's number (130, 143).

The kinds come from the FMUs themselves: comanip's FMUs log each error under an FMI log
category ``comanip.<fault>`` (``comanip.plant.validation.FAULTS``), which the master reads
where the message enters (``cosim.fmu_messages``).  An FMU from elsewhere gives ``failed``.
"""

__all__ = ["Error", "ComanipError", "UserError", "SimulationError", "Interrupted", "KINDS", "DIVERGED", "PARAMETER",
           "STEP", "CALL", "INPUT", "SETUP", "INTERRUPTED", "FAILED"]

from comanip.plant.faults import FAULT_CALL as CALL  # an FMU refused a call in its state, or an unknown variable
from comanip.plant.faults import FAULT_DIVERGED as DIVERGED  # the loop left its bounds, a non-finite state
from comanip.plant.faults import FAULT_FAILED as FAILED  # anything else, also any error of an FMU from elsewhere
from comanip.plant.faults import FAULT_INPUT as INPUT  # an FMU refused a non-finite input value
from comanip.plant.faults import FAULT_PARAMETER as PARAMETER  # an FMU refused a parameter value
from comanip.plant.faults import FAULT_STEP as STEP  # an FMU refused the communication step or point

# kinds of SimulationError: the faults an FMU reports (above), and the master's own
SETUP = "setup"  # the system cannot be put together (a missing FMU, a bad connection, an FMU that will not load)
INTERRUPTED = "interrupted"  # Ctrl-C or SIGTERM between steps
KINDS = (DIVERGED, PARAMETER, STEP, CALL, INPUT, SETUP, INTERRUPTED, FAILED)


# the base of every exception comanip raises on purpose (comanip.Error): it lives in plant/ because the FMUs,
# which carry plant/ but not the orchestrator, raise it too (plant/errors.py)
from comanip.plant.errors import Error  # noqa: E402

ComanipError = Error  # the older name


class UserError(ComanipError):
    """An error the user caused: printed as one line, exit status 2."""


class SimulationError(ComanipError):
    """A co-simulation that failed or was interrupted; the fields say where and why (module doc)."""

    def __init__(self, message, result=None, *, kind=FAILED, component=None, call=None, status=None, time=None,
                 parameter=None):
        if kind not in KINDS:
            raise ValueError(f"kind {kind!r}: one of {', '.join(KINDS)}")
        super().__init__(message)
        self.result = result
        self.kind = kind
        self.component = component
        self.call = call
        self.status = status
        self.time = time
        self.parameter = parameter

    @property
    def message(self):
        return str(self)

    def fields(self):
        """The fields as plain data (metrics.json, a sweep row)."""
        return {"kind": self.kind, "component": self.component, "call": self.call, "status": self.status,
                "time_s": self.time, "parameter": self.parameter, "message": str(self)}


class Interrupted(KeyboardInterrupt):
    """Ctrl-C (SIGINT) or SIGTERM: the command stops cleanly; exit status 128 + the signal's number."""

    def __init__(self, signum=2, message=None):
        super().__init__(message or "interrupted")
        self.signum = signum
