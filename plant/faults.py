"""The kinds of fault the models report, and the FMI log category that carries each (standard library only).

Every exception the models raise for a run that cannot go on has a ``fault``
(``FAULTS``), and comanip's FMUs log its message with status fmi2Error under the
FMI log category ``comanip.<fault>`` (``log_category``; every FMU carries this
module).  A host decides from the category (``fault_of``), never from the
message's words: ``comanip.orchestrator.errors`` names the same kinds.
"""

__all__ = ["FAULTS", "DESCRIPTIONS", "FAULT_DIVERGED", "FAULT_PARAMETER", "FAULT_STEP", "FAULT_CALL", "FAULT_INPUT",
           "FAULT_FAILED", "log_category", "fault_of"]

FAULT_DIVERGED = "diverged"  # the loop left its bounds (estimate, torque), a non-finite state, a singular J
FAULT_PARAMETER = "parameter"  # a parameter value refused (ParameterError: its ``name``)
FAULT_STEP = "step"  # a communication step or point refused (the step rule)
FAULT_CALL = "call"  # a call refused in the FMU's state, or one naming no variable of the FMU
FAULT_INPUT = "input"  # a non-finite input
FAULT_FAILED = "failed"  # anything else
FAULTS = (FAULT_DIVERGED, FAULT_PARAMETER, FAULT_STEP, FAULT_CALL, FAULT_INPUT, FAULT_FAILED)
DESCRIPTIONS = {  # the FMUs' LogCategories
    FAULT_DIVERGED: "Error: the loop diverged (a bound of the controller, a non-finite state, a singular Jacobian).",
    FAULT_PARAMETER: "Error: a parameter value was refused (the message begins 'parameter NAME = VALUE').",
    FAULT_STEP: "Error: a communication step or point was refused (the FMU's step rule).",
    FAULT_CALL: "Error: a call was refused in the FMU's state, or it named no variable of the FMU.",
    FAULT_INPUT: "Error: an input value was not finite.",
    FAULT_FAILED: "Error: the model could not go on for another reason.",
}
_CATEGORY = "comanip."


def log_category(fault):
    """The FMI log category of an error message reporting ``fault`` ('comanip.diverged')."""
    if fault not in FAULTS:
        raise ValueError(f"fault {fault!r}: one of {', '.join(FAULTS)}")
    return _CATEGORY + fault


def fault_of(category):
    """The fault a log category reports ('comanip.diverged' -> 'diverged'), None for any other category."""
    if isinstance(category, str) and category.startswith(_CATEGORY) and category[len(_CATEGORY):] in FAULTS:
        return category[len(_CATEGORY):]
    return None
