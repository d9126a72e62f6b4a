"""What a component's FMU offers, as its model description declares it (``comanip info``'s content).

``describe(target, ssp)``: the plain dicts of an FMU file, one component of a system or every component;
``describe_fmu``: one FMU's (model, FMI version, tool, capabilities, platforms, default experiment, every
parameter, input and output with type, start value, unit, range and description); ``describe_text``: one of
them as the text ``comanip info`` prints.
"""

import textwrap
from pathlib import Path

from ..errors import UserError

__all__ = ["describe", "describe_fmu", "describe_text", "CAPABILITIES"]

CAPABILITIES = ("canHandleVariableCommunicationStepSize", "canInterpolateInputs", "maxOutputDerivativeOrder",
                "canRunAsynchronuously", "canBeInstantiatedOnlyOncePerProcess", "canNotUseMemoryManagementFunctions",
                "canGetAndSetFMUstate", "canSerializeFMUstate", "providesDirectionalDerivative", "needsExecutionTool")


def _number(v, text):
    from ..fmi_version import FMI3_KINDS

    if text is None:
        return None
    kind = FMI3_KINDS.get(v.type, v.type)  # an FMI 3.0 Float64 is read as a Real, Int32 as an Integer
    if kind == "Real":
        return float(text)
    if kind in ("Integer", "Enumeration", "Int64", "Int16", "Int8", "UInt64", "UInt32", "UInt16", "UInt8"):
        return int(float(text))
    if kind == "Boolean":
        return str(text).lower() in ("true", "1")
    return text


def _attr(v, name):
    value = getattr(v, name, None)
    if value is None and getattr(v, "declaredType", None) is not None:
        value = getattr(v.declaredType, name, None)
    return value


def describe_fmu(path, md, system_values=None, connected=()):
    """A plain dict of what the FMU at ``path`` (model description ``md``) declares.

    system_values: {'parameter': (value, source)} the system gives; connected: the input names it connects.
    """
    import zipfile

    from fmpy import platform, platform_tuple

    cs = md.coSimulation
    try:  # the folders of binaries/ (FMI 2.0's linux64, aarch64-linux, ...; FMI 3.0's x86_64-linux, ...), and
        with zipfile.ZipFile(str(path)) as z:  # "c-code" for an FMU that carries its sources (fmpy's name)
            names = z.namelist()
        platforms = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2
                            and n.split("/")[1] and not n.endswith("/")})
        if any(n.startswith("sources/") and n.endswith(".c") for n in names):
            platforms.insert(0, "c-code")
    except (OSError, zipfile.BadZipFile):  # not a readable zip: the model description was read, so this is unlikely
        platforms = []
    if str(md.fmiVersion).startswith("3"):
        platform = platform_tuple  # FMI 3.0 names its folders by the tuple (x86_64-linux)
    out = {
        "fmu": str(path),
        "model_name": md.modelName,
        "description": md.description,
        "fmi_version": md.fmiVersion,
        "guid": md.guid,
        "generation_tool": md.generationTool,
        "interfaces": [k for k, v in (("co-simulation", cs), ("model exchange", md.modelExchange)) if v is not None],
        "model_identifier": cs.modelIdentifier if cs is not None else None,
        "capabilities": {k: getattr(cs, k, None) for k in CAPABILITIES} if cs is not None else {},
        "platforms": platforms,
        "runs_on_this_host": platform in platforms,
        "default_experiment": None,
        "parameters": [],
        "inputs": [],
        "outputs": [],
    }
    de = md.defaultExperiment
    if de is not None:
        out["default_experiment"] = {k: None if getattr(de, a) is None else float(getattr(de, a))
                                     for k, a in (("start_time_s", "startTime"), ("stop_time_s", "stopTime"),
                                                  ("step_size_s", "stepSize"), ("tolerance", "tolerance"))}
    for v in md.modelVariables:
        if v.causality not in ("parameter", "input", "output"):
            continue
        entry = {"name": v.name, "type": v.type, "variability": v.variability, "start": _number(v, v.start),
                 "unit": _attr(v, "unit"), "min": _number(v, _attr(v, "min")), "max": _number(v, _attr(v, "max")),
                 "description": v.description}
        if v.causality == "parameter":
            if system_values and v.name in system_values:
                entry["system_value"], entry["system_source"] = system_values[v.name]
            out["parameters"].append(entry)
        elif v.causality == "input":
            entry["connected"] = v.name in connected
            out["inputs"].append(entry)
        else:
            out["outputs"].append(entry)
    return out


def describe(target=None, ssp=None, on_build=None):
    """[(component or None, description)] of ``target`` (an .fmu file, or a component of the system ``ssp``;
    None: every component).  ``on_build(system)``: before comanip's FMUs are built.  UserError for a file that is
    not a readable FMU, a component the system does not have, an FMU not found."""
    from fmpy import read_model_description

    from ..cosim.master import SimulationError, resolve_fmu
    from .plan import system_settings
    from .system import open_system

    items = []  # (component or None, path, system values, connected inputs)
    if target is not None and (target.lower().endswith(".fmu") or Path(target).is_file()):
        if ssp is not None:
            raise UserError(f"{target}: give an FMU or --ssp with a component name, not both")
        if not Path(target).is_file():
            raise UserError(f"{target}: no such file")
        items.append((None, Path(target), None, ()))
        return list(zip([None], _describe(items, read_model_description, str)))
    with open_system(ssp) as opened:
        system, ssd_shown, show = opened.system, opened.shown, opened.show
        names = list(system.components)
        if target is not None:
            if target not in system.components:
                raise UserError(f"{target}: not an FMU file nor a component of {ssd_shown} "
                                f"(components: {', '.join(names)})")
            names = [target]
        if on_build is not None:
            on_build(system)
        for name in names:
            try:
                path = resolve_fmu(system, system.components[name])
            except SimulationError as exc:
                raise UserError(show(str(exc))) from None
            values = {k.partition(".")[2]: (s.value, s.source)
                      for k, s in system_settings(system, ssd_shown, show).items() if k.partition(".")[0] == name}
            connected = {c.end_connector for c in system.connections if c.end_element == name}
            items.append((name, Path(path), values, connected))
        return list(zip(names, _describe(items, read_model_description, show)))


def _describe(items, read_model_description, show):
    out = []
    for _component, path, values, connected in items:
        try:
            md = read_model_description(str(path))
        except Exception as exc:  # fmpy: not a zip, no or a malformed model description
            raise UserError(show(f"{path}: not a readable FMU: {' '.join(str(exc).split())[:300]}")) from None
        d = describe_fmu(path, md, values, connected)
        d["fmu"] = show(d["fmu"])
        out.append(d)
    return out


def _range(e):
    lo, hi = e["min"], e["max"]
    if lo is None and hi is None:
        return ""
    if lo is not None and hi is not None:
        return f"[{lo:g}, {hi:g}]"
    return f">= {lo:g}" if lo is not None else f"<= {hi:g}"


def _value(x):
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "true" if x else "false"
    return f"{x:g}" if isinstance(x, float) else str(x)


def _table(rows, header):
    widths = [max(len(header[i]), *(len(r[i]) for r in rows)) for i in range(len(header) - 1)]
    lines = ["    " + "  ".join(h.ljust(w) for h, w in zip(header, widths)) + "  " + header[-1]]
    for r in rows:
        lines.append("    " + "  ".join(c.ljust(w) for c, w in zip(r, widths)) + "  " + r[-1])
    return lines


def describe_text(component, d):
    """``describe``'s dict ``d`` of one FMU (of ``component``, or None for a file) as the lines ``comanip info``
    prints."""
    head = f"{component}: {d['fmu']}" if component else d["fmu"]
    lines = [head, f"  model {d['model_name']} (FMI {d['fmi_version']} {', '.join(d['interfaces'])}, "
                   f"{d['generation_tool'] or 'unknown tool'})"]
    if d["description"]:
        lines.append(f"  {d['description']}")
    caps = ", ".join(f"{k} {_value(v) if not isinstance(v, bool) else ('yes' if v else 'no')}"
                     for k, v in d["capabilities"].items() if v is not None)
    lines += textwrap.wrap(f"capabilities: {caps}", 100, initial_indent="  ", subsequent_indent="    ")
    lines.append(f"  platforms: {', '.join(d['platforms']) or 'none'} "
                 f"({'runs on' if d['runs_on_this_host'] else 'no binary for'} this host)")
    de = d["default_experiment"]
    if de:
        lines.append(f"  default experiment: {_value(de['start_time_s'])} to {_value(de['stop_time_s'])} s, "
                     f"step {_value(de['step_size_s'])} s")
    system_col = any("system_value" in e for e in d["parameters"])
    lines.append(f"  parameters ({len(d['parameters'])}):")
    if d["parameters"]:
        header = ["name", "type", "default", *(["system"] if system_col else []), "unit", "range", "description"]
        rows = [[e["name"], e["type"], _value(e["start"]),
                 *([_value(e["system_value"]) if "system_value" in e else ""] if system_col else []),
                 e["unit"] or "", _range(e),
                 (e["description"] or "") + ("" if e["variability"] != "tunable" else " (tunable during a run)")]
                for e in d["parameters"]]
        lines += _table(rows, header)
    for kind in ("inputs", "outputs"):
        lines.append(f"  {kind} ({len(d[kind])}):")
        if d[kind]:
            header = ["name", "type", "start", "unit", "description"]
            rows = [[e["name"], e["type"], _value(e["start"]), e["unit"] or "",
                     (e["description"] or "") + (" (connected)" if e.get("connected") else "")] for e in d[kind]]
            lines += _table(rows, header)
    return "\n".join(lines)
