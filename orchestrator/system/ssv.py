"""SSP 1.0 parameter sets (SSV files): read and write ``{'Component.parameter': value}``; how a value is spelled.

Names use SSP's dot notation from the system level ("Controller.K_0").
Values are Real, Integer, Boolean or String.

Spelling (``parse_real``, ``parse_integer``, ``parse_boolean``; the one grammar for SSV files and for
``--set``/``--start-values``, ``scenario.values.parse_value``): what FMI, SSP and Python users write,
in ASCII — an Integer ``[+-]digits`` (``10``, ``-3``), a Real that and optionally a fraction and an
exponent (``1.0``, ``.5``, ``1e3``, ``-2.5E-4``) or ``inf``/``nan`` (refused later as not finite),
a Boolean ``true``/``false`` (SSV also ``1``/``0``).  Refused, naming the value: anything else,
among them Python's digit separators (``1_0``), other Unicode digits (``１０``), spaces around the
value (``" 10 "``) and values longer than ``MAX_VALUE_CHARS`` characters (a 5000-digit number is no
value anyone means; Python would read it as ``inf``).
"""

import re
import xml.etree.ElementTree as ET

from comanip.plant.errors import Error

from ..files import write_atomic
from .xmlsafe import UnsafeXML, parse_xml_file

__all__ = ["SSV_NS", "SSC_NS", "read_ssv", "write_ssv", "ssv_values", "parameter_set_element", "SSVError",
           "INTEGER_MIN", "INTEGER_MAX", "MAX_VALUE_CHARS", "SpellingError", "parse_real", "parse_integer",
           "parse_boolean"]

SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"


INTEGER_MIN, INTEGER_MAX = -(2 ** 31), 2 ** 31 - 1  # SSP's and FMI 2.0's Integer is 32 bits (xs:int, fmi2Integer)


class SSVError(Error, ValueError):
    """A malformed or unreadable parameter set; the message names the file (and the parameter)."""


# ------------------------------------------------------------------------------------------ spelling

MAX_VALUE_CHARS = 100  # a double needs at most 24 (repr); its exact decimal expansion fits too
_INTEGER = re.compile(r"[+-]?[0-9]+", re.ASCII)
_REAL = re.compile(r"[+-]?(?:(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|inf|infinity|nan)",
                   re.ASCII | re.IGNORECASE)
REAL_SPELLING = "digits with an optional sign, decimal point and exponent, e.g. 10, -0.5, 1e3"
INTEGER_SPELLING = "digits with an optional sign, e.g. 10 or -3"


class SpellingError(Error, ValueError):
    """A value's text that is not one of the spellings (module doc); the message says what it is and what is allowed."""


def _checked_text(text, kind):
    if not isinstance(text, str):
        raise SpellingError(f"no {kind} value")
    if len(text) > MAX_VALUE_CHARS:
        raise SpellingError(f"a value of {len(text)} characters: at most {MAX_VALUE_CHARS}")
    if text != text.strip():
        raise SpellingError(f"{text!r} has spaces around it")
    return text


def parse_integer(text):
    """The int an Integer's text spells (``INTEGER_SPELLING``); SpellingError otherwise."""
    _checked_text(text, "Integer")
    if not _INTEGER.fullmatch(text):
        raise SpellingError(f"{text!r} is not an integer (allowed: {INTEGER_SPELLING})")
    return int(text)


def parse_real(text):
    """The float a Real's text spells (``REAL_SPELLING``, or inf/nan); SpellingError otherwise."""
    _checked_text(text, "Real")
    if not _REAL.fullmatch(text):
        raise SpellingError(f"{text!r} is not a number (allowed: {REAL_SPELLING})")
    return float(text)


def parse_boolean(text, digits=True):
    """True/False of 'true'/'false' (and '1'/'0' if ``digits``: xs:boolean); SpellingError otherwise."""
    _checked_text(text, "Boolean")
    allowed = ("true", "false", "1", "0") if digits else ("true", "false")
    if text not in allowed:
        raise SpellingError(f"{text!r} is not a Boolean (allowed: {', '.join(allowed)})")
    return text in ("true", "1")


def _fmt(value):
    if isinstance(value, str):
        return "String", value
    if isinstance(value, bool):
        return "Boolean", "true" if value else "false"
    if isinstance(value, int):
        return "Integer", str(value)
    return "Real", repr(float(value))


def parameter_set_element(values, name="parameters", description=None):
    """An ssv:ParameterSet element holding ``values``."""
    ET.register_namespace("ssv", SSV_NS)
    ET.register_namespace("ssc", SSC_NS)
    root = ET.Element(f"{{{SSV_NS}}}ParameterSet", {"version": "1.0", "name": name})
    if description:
        root.set("description", description)
    params = ET.SubElement(root, f"{{{SSV_NS}}}Parameters")
    for key, value in values.items():
        p = ET.SubElement(params, f"{{{SSV_NS}}}Parameter", {"name": key})
        kind, text = _fmt(value)
        ET.SubElement(p, f"{{{SSV_NS}}}{kind}", {"value": text})
    return root


def ssv_text(values, name="parameters", description=None):
    root = parameter_set_element(values, name, description)
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def write_ssv(path, values, name="parameters", description=None):
    """Write ``values`` ({'Component.parameter': value}) as an SSV parameter set."""
    write_atomic(path, ssv_text(values, name, description))
    return path


def read_ssv(path):
    """{'Component.parameter': value} from an SSV file (Real: float, Integer: int, Boolean: bool, String: str).

    SSVError for anything malformed or unsafe (xmlsafe's rules: no DTDs or entities, size and
    depth limits, a regular file only); OSError if the file cannot be opened.
    """
    try:
        root = parse_xml_file(path)
    except UnsafeXML as exc:
        raise SSVError(str(exc)) from None
    return ssv_values(root, path)


def ssv_values(root, path):
    """{'name': value} of an ssv:ParameterSet element; ``path`` names its source in errors."""
    if root.tag != f"{{{SSV_NS}}}ParameterSet":
        raise SSVError(f"{path}: not an SSV ParameterSet (root element {root.tag!r})")
    out = {}
    for p in root.iter(f"{{{SSV_NS}}}Parameter"):
        name = p.get("name")
        if not name:
            raise SSVError(f"{path}: a Parameter has no name")
        kids = list(p)
        if len(kids) != 1:
            raise SSVError(f"{path}: parameter {name!r} must hold exactly one value element")
        kind = kids[0].tag.rpartition("}")[2]
        text = kids[0].get("value")
        try:
            if kind == "Real":
                value = parse_real(text)
            elif kind == "Integer":
                value = parse_integer(text)
                if not INTEGER_MIN <= value <= INTEGER_MAX:
                    raise SSVError(f"{path}: parameter {name!r}: Integer {text!r} is out of range: allowed a 32-bit "
                                   f"integer in [{INTEGER_MIN}, {INTEGER_MAX}]")
            elif kind == "Boolean":
                value = parse_boolean(text)
            elif kind == "String":
                if text is None:
                    raise SpellingError("no String value")
                value = text
            else:
                raise SSVError(f"{path}: parameter {name!r} has unsupported type {kind!r} "
                               "(Real, Integer, Boolean, String)")
        except SSVError:
            raise
        except SpellingError as exc:
            raise SSVError(f"{path}: parameter {name!r} has a bad {kind} value: {exc}") from None
        if name in out:
            raise SSVError(f"{path}: parameter {name!r} is given twice")
        out[name] = value
    return out
