"""The rules a system's connections obey: one copy for ``comanip ssp validate`` and the master.

A connection goes from an output to an input, both of one type that the master
can connect (Real, Integer, Boolean); a LinearTransformation needs Real
connectors; without one, the units must agree where both ends declare one; an
input is driven by one connection at most.  ``connection_problems`` names every
broken rule: the archive's validation reports them all, the master refuses a
system with the first.
"""

from .names import escaped, normalisation_note, quoted

__all__ = ["CONNECTABLE_TYPES", "arrow", "connection_problems"]

CONNECTABLE_TYPES = ("Real", "Integer", "Boolean")


def arrow(connection):
    """``Start.connector -> End.connector``, for messages (a name that is not printable as its repr: one line)."""
    c = connection
    a, b, x, y = (n if isinstance(n, str) and n.isprintable() else quoted(n) if isinstance(n, str) else repr(n)
                  for n in (c.start_element, c.start_connector, c.end_element, c.end_connector))
    return f"{a}.{b} -> {x}.{y}"


def connection_problems(system, connector):
    """Yield (index, connection, problem) for every rule a connection of ``system`` breaks, in order.

    ``connector(component, name)``: the connector ``name`` of a component of the
    system, as an ``ssd.Connector`` (its kind is the causality), or None if it
    has none of that name.
    """
    driven = set()
    for i, c in enumerate(system.connections):
        ends = []
        for element, name, role in ((c.start_element, c.start_connector, "start"),
                                    (c.end_element, c.end_connector, "end")):
            con = None
            if element not in system.components:
                note = normalisation_note(element, system.components, "component")
                yield i, c, f"no component {quoted(element)} ({role}Element){note}"
            else:
                con = connector(element, name)
                if con is None:
                    yield i, c, f"component {quoted(element)} has no connector {quoted(name)}"
            ends.append(con)
        start, end = ends
        if start is None or end is None:
            continue
        transformed = c.factor is not None or c.offset is not None
        for problem in _pair_problems(start, end, transformed):
            yield i, c, problem
        key = (c.end_element, c.end_connector)
        if key in driven:
            yield i, c, f"input {escaped(c.end_element)}.{escaped(c.end_connector)} is driven twice"
        driven.add(key)


def _pair_problems(start, end, transformed):
    if start.kind != "output" or end.kind != "input":
        yield f"must go from an output to an input (is {start.kind} -> {end.kind})"
    if start.type != end.type:
        yield f"type mismatch {start.type} -> {end.type}"
    elif start.type not in CONNECTABLE_TYPES:
        yield f"type {start.type} cannot be connected ({', '.join(CONNECTABLE_TYPES)})"
    elif transformed and start.type != "Real":
        yield "a LinearTransformation needs Real connectors"
    elif not transformed and start.unit and end.unit and start.unit != end.unit:
        yield f"unit mismatch {start.unit!r} -> {end.unit!r} (and no LinearTransformation)"
