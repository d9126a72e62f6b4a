"""The Python API's arguments checked for their types before anything is read or run (issue 31, item 10).

``comanip.simulate`` takes numbers, paths and names; a value of another type is a ``UserError`` (one line)
naming the keyword as the caller wrote it (``stop_time``, not ``--stop-time``) and what it takes:

* ``stop_time``, ``step`` [s]: a real number (``int``, ``float``, numpy's floating and integer types), not a
  bool and not a string (``stop_time=True`` ran 1 s, ``stop_time="0.01"`` raised a TypeError);
* ``output_every``: an integer (numpy's too), not 2.5 and not a bool;
* ``ssp``: None or a path (``str`` or ``os.PathLike``); ``ssv``: a path or a list of paths (``ssv="paper.ssv"``
  is one file, never its characters);
* ``parameters``: a mapping whose keys are names ``'Component.parameter'`` and whose values are numbers, bools
  or strings; numpy's scalars become Python's (``np.int64`` for an Integer, ``np.float64`` for a Real,
  ``np.bool_`` for a Boolean), so that the values are then checked as ``comanip run`` checks them.
"""

import numbers
import os
from collections.abc import Mapping

from ..errors import UserError

__all__ = ["real_number", "integer", "path", "paths", "components", "parameter_values", "plain"]


def _is_bool(value):
    return isinstance(value, bool) or type(value).__name__ in ("bool_", "bool") and hasattr(value, "dtype")


def _shown(value, limit=60):
    text = repr(value)
    return text if len(text) <= limit else f"{text[:limit - 3]}..."


def real_number(name, value):
    """``value`` as a float (None stays None); a UserError naming ``name`` unless it is a real number."""
    if value is None:
        return None
    if _is_bool(value) or not isinstance(value, numbers.Real):
        raise UserError(f"{name}={_shown(value)}: expected a number of seconds (int or float), "
                        f"not {type(value).__name__}")
    return float(value)


def integer(name, value):
    """``value`` as an int (None stays None); a UserError naming ``name`` unless it is an integer."""
    if value is None:
        return None
    if _is_bool(value) or not isinstance(value, numbers.Integral):
        raise UserError(f"{name}={_shown(value)}: expected an integer, not {type(value).__name__}")
    return int(value)


def path(name, value):
    """``value`` (None, a str or an os.PathLike) as given; a UserError naming ``name`` otherwise."""
    if value is None or isinstance(value, (str, os.PathLike)):
        return value
    raise UserError(f"{name}={_shown(value)}: expected a path (str or os.PathLike), not {type(value).__name__}")


def paths(name, value):
    """A path or a list (tuple, ...) of paths as a list; a UserError naming ``name`` (and the item) otherwise."""
    if value is None:
        return []
    if isinstance(value, (str, os.PathLike)):
        return [value]  # one file, not its characters
    if isinstance(value, (bytes, Mapping)) or not hasattr(value, "__iter__"):
        raise UserError(f"{name}={_shown(value)}: expected a path or a list of paths, not {type(value).__name__}")
    out = list(value)
    for i, item in enumerate(out):
        if not isinstance(item, (str, os.PathLike)):
            raise UserError(f"{name}[{i}]={_shown(item)}: expected a path (str or os.PathLike), "
                            f"not {type(item).__name__}")
    return out


def plain(value):
    """numpy's scalars as Python's (bool, int, float); anything else unchanged."""
    if _is_bool(value):
        return bool(value)
    if isinstance(value, numbers.Integral) and not isinstance(value, int):
        return int(value)
    if isinstance(value, numbers.Real) and not isinstance(value, float) and not isinstance(value, int):
        return float(value)
    return value


def components(name, value):
    """``native=``: a bool (every component, or none), a component's name, or a non-empty list of names; a
    UserError naming ``name`` otherwise (a str is one name, never its characters)."""
    if _is_bool(value):
        return bool(value)
    if isinstance(value, str):
        return [value]
    if isinstance(value, (bytes, Mapping)) or not hasattr(value, "__iter__"):
        raise UserError(f"{name}={_shown(value)}: expected True, False, a component's name or a list of names, "
                        f"not {type(value).__name__}")
    out = list(value)
    if not out:
        raise UserError(f"{name}=[]: names no component (True: every one, False: none)")
    for i, item in enumerate(out):
        if not isinstance(item, str):
            raise UserError(f"{name}[{i}]={_shown(item)}: expected a component's name (str), not {type(item).__name__}")
    return out


def parameter_values(name, value):
    """``parameters``: {'Component.parameter': a number, bool or str} with numpy's scalars made Python's."""
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise UserError(f"{name}={_shown(value)}: expected a mapping {{'Component.parameter': value}}, "
                        f"not {type(value).__name__}")
    out = {}
    for key, v in value.items():
        if not isinstance(key, str):
            raise UserError(f"{name}: key {_shown(key)}: expected a name 'Component.parameter' (a str), "
                            f"not {type(key).__name__}")
        comp, dot, par = key.partition(".")
        if not (comp and dot and par):
            raise UserError(f"{name}: key {key!r}: expected a name 'Component.parameter'")
        v = plain(v)
        if not isinstance(v, (bool, int, float, str)):
            raise UserError(f"{name}[{key!r}]={_shown(v)}: expected a number, a bool or a str, "
                            f"not {type(v).__name__}")
        out[key] = v
    return out
