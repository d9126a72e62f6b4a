"""What the FMUs log, where it enters comanip: each message as an ``FmuMessage``, a failed call as fields.

The master's FMI logger appends every message an FMU logs (its component,
status, text and log category).  When an FMI call fails, ``failure`` turns the
component's last error message into a ``SimulationError`` whose fields say what
happened: the kind from the message's log category (comanip's FMUs log each
error under ``comanip.<fault>``, ``comanip.plant.faults``), the parameter a
refusal names (``ParameterError.name_in``), the call and the time.  This is the
one place that reads an FMU's message; ``comanip run`` and ``comanip sweep``
decide from the fields.
"""

from typing import NamedTuple

from comanip.plant.faults import fault_of
from comanip.plant.validation import ParameterError

from ..errors import FAILED, PARAMETER, SimulationError

__all__ = ["FmuMessage", "failure"]

_ERROR = 3  # fmi2Error; fmi2Fatal is 4


class FmuMessage(NamedTuple):
    component: str
    status: int  # fmi2Status
    text: str
    category: str = ""


def failure(component, call, status, messages, time=None, cause=None):
    """The SimulationError of ``call`` (e.g. 'fmi2DoStep') of ``component`` that returned ``status``.

    ``messages``: what the FMUs logged (FmuMessage); the component's last error message, else its
    last message, is the detail.  ``time`` [s]: the communication point, if stepping; ``cause``: an
    exception fmpy raised for the call instead of a status.
    """
    own = [m for m in messages if m.component == component]
    errors = [m for m in own if m.status >= _ERROR]
    last = errors[-1] if errors else (own[-1] if own else None)
    detail = last.text if last is not None else (str(cause) if cause is not None else f"status {status}")
    kind = (fault_of(last.category) if last is not None else None) or FAILED
    parameter = ParameterError.name_in(last.text) if last is not None and kind == PARAMETER else None
    at = f" at t = {time:.6g} s" if time is not None else ""
    return SimulationError(f"{component}: {call}{at} failed: {detail}", kind=kind, component=component, call=call,
                           status=status, time=time, parameter=parameter)
