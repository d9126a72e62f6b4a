"""Parameter values: reading them from text, and checking one against its FMU's model description.

Every value a run or a sweep applies passes ``check_value`` before any FMU is
instantiated: its causality (a parameter, or an unconnected input), its type, a
32-bit range for Integers (``Plant.substeps=1e9`` would otherwise be one FMU call
that Ctrl-C cannot interrupt), the declared [min, max].  A ``Setting`` keeps where
a value came from ('--set Plant.l1=0.5', a file, a sweep's axis), for messages
and for metrics.json.
"""

import math
from dataclasses import dataclass

from ..errors import UserError
from ..system.names import normalisation_note, quoted
from ..system.ssv import (
    INTEGER_MAX,
    INTEGER_MIN,
    MAX_VALUE_CHARS,
    REAL_SPELLING,
    SpellingError,
    parse_integer,
    parse_real,
)

__all__ = ["Setting", "INT32", "FMU_DEFAULT", "parse_value", "parse_assignment", "start_value", "bounds",
           "check_value"]

INT32 = (INTEGER_MIN, INTEGER_MAX)  # fmi2Integer: the one 32-bit range (system.ssv), as a pair
FMU_DEFAULT = "the FMU's start value"


@dataclass
class Setting:
    """A parameter value and where it came from (as a user reads it: '--set Plant.l1=0.5', a file, ...)."""

    value: object
    source: str
    user: bool = False  # given by the user (not the system's own, nor derived)


def parse_value(text):
    """'true'/'false' -> bool, an integer -> int, a number -> float; ``SpellingError`` (a ValueError) otherwise.

    One grammar with the SSV reader (``system.ssv``: ASCII digits, sign, decimal point, exponent; no
    digit separators, no spaces around it, at most ``MAX_VALUE_CHARS`` characters).
    """
    if text.lower() in ("true", "false"):
        return text.lower() == "true"
    try:
        return parse_integer(text)
    except SpellingError:
        pass
    try:
        return parse_real(text)
    except SpellingError:
        if len(text) > MAX_VALUE_CHARS or text != text.strip():
            raise
        raise SpellingError(f"{text!r} is not a number or true/false (allowed: {REAL_SPELLING})") from None


def parse_assignment(text, system, option="--set"):
    """'Component.parameter=value' -> (key, value), checked against the system's parameter connectors."""
    key, eq, raw = text.partition("=")
    comp, dot, name = key.strip().partition(".")
    if not eq or not dot or not name or not raw.strip():
        raise UserError(f"{option} {_short(text)}: expected Component.parameter=value")
    if comp not in system.components:
        note = normalisation_note(comp, system.components, "component")
        raise UserError(f"{option} {_short(text)}: no component {quoted(comp)} (components: "
                        f"{', '.join(system.components)}){note}")
    connectors = system.components[comp].connectors
    params = [c.name for c in connectors.values() if c.kind == "parameter"]
    if connectors and name not in params:
        raise UserError(f"{option} {_short(text)}: component {comp} has no parameter {quoted(name)} "
                        f"(parameters: {', '.join(params)}){normalisation_note(name, params, 'parameter')}")
    con = connectors.get(name)
    if con is not None and con.type == "String":
        return f"{comp}.{name}", raw
    try:
        value = parse_value(raw)
    except SpellingError as exc:
        raise UserError(f"{option} {_short(text)}: {comp}.{name}: {exc}") from None
    if con is not None and con.type == "Integer" and not (isinstance(value, int) and not isinstance(value, bool)):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        else:
            raise UserError(f"{option} {_short(text)}: {comp}.{name} is an Integer")
    return f"{comp}.{name}", value


def _short(text, limit=80):
    """``text`` for a message: at most ``limit`` characters (a 5000-digit value is not echoed whole)."""
    return text if len(text) <= limit else f"{text[:limit - 20]}...({len(text)} characters)"


def start_value(v):
    """The start value of an fmpy ScalarVariable as a Python value (None if it has none or it is unreadable)."""
    if v is None or v.start is None:
        return None
    try:
        if v.type == "Real":
            return float(v.start)
        if v.type in ("Integer", "Enumeration"):
            return int(v.start)
    except ValueError:
        return None
    if v.type == "Boolean":
        return str(v.start).lower() in ("true", "1")
    return v.start


def _bound(v, which):
    text = getattr(v, which, None)
    if text is None and getattr(v, "declaredType", None) is not None:
        text = getattr(v.declaredType, which, None)
    return None if text is None else float(text)


def bounds(v):
    """(min, max) an FMU declares for a variable (its own or its type's), None where it declares none."""
    return _bound(v, "min"), _bound(v, "max")


def _kind(value):
    """'a Boolean (true)', 'a number (3.0)', 'a String ('x')' for a message."""
    if isinstance(value, bool):
        return f"a Boolean ({'true' if value else 'false'})"
    if isinstance(value, (int, float)):
        return f"a number ({value!r})"
    return f"a String ({value!r})" if isinstance(value, str) else repr(value)


def _fmt(x):
    return f"{x:g}" if isinstance(x, float) else str(x)


def check_value(key, setting, fmu, connected=()):
    """The value of ``setting`` for 'Component.name' ``key`` as the FMU takes it; UserError naming its source if not.

    ``fmu``: the component's ``system.Fmu`` (its model description); ``connected``: the
    (component, variable) pairs fed by connections, which no value may set.
    """
    comp, _, name = key.partition(".")
    v = fmu.variables.get(name)
    where = setting.source
    if v is None:
        params = [x.name for x in fmu.md.modelVariables if x.causality == "parameter"]
        raise UserError(f"{where}: component {comp} ({fmu.shown}) has no parameter {quoted(name)} "
                        f"(parameters: {', '.join(params)}){normalisation_note(name, params, 'parameter')}")
    if v.causality not in ("parameter", "input") or v.variability == "constant" or (comp, name) in connected:
        what = "a connected input" if (comp, name) in connected else f"a {v.variability} {v.causality}"
        raise UserError(f"{where}: {key} is {what} of {fmu.shown}, not a parameter")
    value = setting.value
    if v.type in ("Real", "Integer"):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise UserError(f"{where}: {key} is a {v.type}, not {_kind(value)}")
        if v.type == "Real":
            if not math.isfinite(value):
                raise UserError(f"{where}: {key} = {value!r}: must be a finite number")
        else:
            if isinstance(value, float) and not value.is_integer():
                raise UserError(f"{where}: {key} = {value!r}: must be an integer")
            value = int(value)
            if not INT32[0] <= value <= INT32[1]:
                raise UserError(f"{where}: {key} = {value}: beyond a 32-bit integer [{INT32[0]}, {INT32[1]}]")
        lo, hi = bounds(v)
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            allowed = (f"[{_fmt(lo)}, {_fmt(hi)}]" if lo is not None and hi is not None
                       else f">= {_fmt(lo)}" if lo is not None else f"<= {_fmt(hi)}")
            if v.type == "Integer":
                lo, hi = (None if lo is None else int(lo)), (None if hi is None else int(hi))
                allowed = (f"an integer in [{lo}, {hi}]" if lo is not None and hi is not None
                           else f"an integer >= {lo}" if lo is not None else f"an integer <= {hi}")
            raise UserError(f"{where}: {key} = {_fmt(value)} is out of range: allowed {allowed} "
                            f"(min/max of {fmu.shown})")
    elif v.type == "Boolean":
        if not isinstance(value, bool):
            raise UserError(f"{where}: {key} is a Boolean (true or false), not {_kind(value)}")
    elif v.type == "String":
        if not isinstance(value, str):
            raise UserError(f"{where}: {key} is a String, not {_kind(value)}")
    return value
