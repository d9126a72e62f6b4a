"""SSP 1.0 system structure descriptions (SSD): a plain data model, a reader and a writer.

The reader supports what the master can run and names everything else in a
clear ``SSPError`` rather than ignoring it: FMU components; Real, Integer and
Boolean connectors (String ones for parameters); connections between component connectors, optionally with a
LinearTransformation; parameter bindings on the system or on a component, inline
(ssd:ParameterValues) or external (an SSV file), with an optional prefix; the
DefaultExperiment with the OSP step-size annotation; comanip's master
annotation (Gauss-Seidel order and scheme).  The writer also puts OMSimulator's
system annotation first among the system's annotations (``OMS_NS``: OMSimulator's
importer needs it there to run the SSD at all); the reader ignores it.
"""

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

from comanip.plant.errors import Error

from ..files import write_atomic
from .names import escaped, normalisation_note
from .ssv import SSC_NS, SSV_NS, SpellingError, SSVError, parse_real, read_ssv, ssv_values
from .xmlsafe import UnsafeXML, parse_xml_file

__all__ = [
    "SSD_NS",
    "OSP_NS",
    "COMANIP_NS",
    "OMS_NS",
    "SSPError",
    "Connector",
    "Component",
    "Connection",
    "System",
    "read_ssd",
    "write_ssd",
    "ssd_text",
    "BASE_UNITS_OF",
]

SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"
OSP_ANNOTATION = "com.opensimulationplatform"
COMANIP_NS = "https://comanip.invalid/ssp/master"
COMANIP_ANNOTATION = "org.comanip.master"
# OMSimulator (OpenModelica's SSP tool) decides a system's type from the *first* ssc:Annotation of the system's
# ssd:Annotations: unless it is type="org.openmodelica" with oms:SimulationInformation, its importer fails
# ("[NewSystem] internal error") and its command line aborts.  It matches the names literally (pugixml), so the
# prefix must be "oms"; FixedStepMaster needs description="oms-ma" (its fixed-step master) and a stepSize.
OMS_NS = "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"
OMS_ANNOTATION = "org.openmodelica"
FMU_TYPE = "application/x-fmu-sharedlibrary"
VALUE_TYPES = ("Real", "Integer", "Boolean", "String")  # String: parameters only (the master connects no Strings)


class SSPError(Error, ValueError):
    """A malformed or unsupported system description; the message names the file and the place."""


@dataclass
class Connector:
    name: str
    kind: str  # input, output, parameter, calculatedParameter, inout
    type: str  # Real, Integer, Boolean, String (String: parameters only)
    unit: str = None


@dataclass
class Component:
    name: str
    source: str
    connectors: dict = field(default_factory=dict)
    type: str = FMU_TYPE


@dataclass
class Connection:
    start_element: str
    start_connector: str
    end_element: str
    end_connector: str
    factor: float = None  # LinearTransformation: end = factor * start + offset
    offset: float = None


@dataclass
class System:
    name: str
    components: dict = field(default_factory=dict)
    connections: list = field(default_factory=list)
    parameters: dict = field(default_factory=dict)  # {'Component.connector': value}
    parameter_sources: list = field(default_factory=list)  # external SSV files bound (relative), for repacking
    start_time: float = 0.0
    stop_time: float = None
    step_size: float = None
    order: list = None  # Gauss-Seidel order of component names
    scheme: str = None  # "gauss-seidel" or "jacobi"
    base_dir: Path = None
    units: dict = field(default_factory=dict)  # unit name -> {base unit: exponent}
    ssd_path: Path = None
    description: str = None


def BASE_UNITS_OF(unit):
    """{base unit: exponent} of an fmpy Unit (its BaseUnit exponents that are not zero)."""
    base = getattr(unit, "baseUnit", None)
    if base is None:
        return {}
    names = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
    return {n: getattr(base, n) for n in names if getattr(base, n, 0)}


def _q(ns, tag):
    return f"{{{ns}}}{tag}"


def _local(tag):
    return tag.rpartition("}")[2]


def _where(path, *parts):
    return f"{path}: " + "/".join(parts)


def _float(text, where):
    """A finite number from an attribute's text; SSPError naming ``where`` otherwise."""
    try:
        value = parse_real(text)  # the spelling of SSV values (ssv.py): no '1_0', no spaces, ASCII digits
    except SpellingError as exc:
        raise SSPError(f"{where}: {exc}") from None
    if not math.isfinite(value):
        raise SSPError(f"{where}: {text!r} is out of range: allowed a finite number")
    return value


def _parse_connectors(el, path, owner):
    out = {}
    box = el.find(_q(SSD_NS, "Connectors"))
    if box is None:
        return out
    for c in box.findall(_q(SSD_NS, "Connector")):
        name, kind = c.get("name"), c.get("kind")
        where = _where(path, owner, f"Connector[{name!r}]")
        if not name or not kind:
            raise SSPError(f"{where}: a Connector needs name and kind")
        kinds = ("input", "output", "parameter", "calculatedParameter", "inout")
        if kind not in kinds:
            raise SSPError(f"{where}: unknown kind {kind!r} (one of {', '.join(kinds)})")
        typed = [t for t in c if t.tag.startswith(f"{{{SSC_NS}}}")]
        if not typed:
            raise SSPError(f"{where}: no type element (ssc:Real, ssc:Integer, ssc:Boolean or ssc:String)")
        tname = _local(typed[0].tag)
        if tname not in VALUE_TYPES:
            raise SSPError(f"{where}: connector type {tname!r} is not supported (Real, Integer, Boolean, String)")
        if name in out:
            raise SSPError(f"{where}: duplicate connector name")
        out[name] = Connector(name, kind, tname, typed[0].get("unit"))
    return out


def _binding_values(binding, path, base_dir, where, sources, root=None):
    """(values, origin) of one ssd:ParameterBinding (inline or external), names with its prefix.

    ``origin`` names the file the values come from (the SSV, or the SSD for inline values).
    """
    if binding.find(_q(SSD_NS, "ParameterMapping")) is not None:
        raise SSPError(f"{where}: ParameterMapping is not supported (bind parameters by their connector names)")
    btype = binding.get("type", "application/x-ssp-parameter-set")
    if btype != "application/x-ssp-parameter-set":
        raise SSPError(f"{where}: parameter binding type {btype!r} is not supported")
    prefix = binding.get("prefix", "")
    inline = binding.find(_q(SSD_NS, "ParameterValues"))
    source = binding.get("source")
    try:
        if inline is not None:
            pset = inline.find(_q(SSV_NS, "ParameterSet"))
            if pset is None:
                raise SSPError(f"{where}: ParameterValues holds no ssv:ParameterSet")
            origin = f"{path} (inline ParameterValues)"
            values = ssv_values(pset, origin)
        elif source:
            if source.startswith("#"):
                raise SSPError(f"{where}: fragment references ({source!r}) are not supported")
            ssv_path = _resolve(base_dir, source, where, root)
            values = read_ssv(ssv_path)
            origin = str(ssv_path)
            sources.append(source)
        else:
            raise SSPError(f"{where}: ParameterBinding has neither a source nor ParameterValues")
    except (SSVError, UnsafeXML, OSError) as exc:
        raise SSPError(f"{where}: {exc}" if isinstance(exc, OSError) else str(exc)) from None
    return {prefix + k: v for k, v in values.items()}, origin


def _within(root, resolved):
    root = Path(root).resolve()
    return resolved == root or root in resolved.parents


def _resolve(base_dir, source, where, root=None):
    """The file a binding's ``source`` names, relative to ``base_dir``; inside ``root`` if given (an archive)."""
    if "://" in source and not source.startswith("file:"):
        raise SSPError(f"{where}: source {source!r}: only relative file paths are supported")
    src = source[5:] if source.startswith("file:") else source
    if "\0" in src:
        raise SSPError(f"{where}: source {source!r} has a NUL byte")
    p = Path(src)
    if p.is_absolute():
        raise SSPError(f"{where}: source {source!r} is an absolute path (use a path relative to the SSD)")
    resolved = (Path(base_dir) / p).resolve()
    if root is not None and not _within(root, resolved):
        raise SSPError(f"{where}: source {source!r} lies outside the archive (an archive must be self-contained)")
    if not resolved.exists():
        raise SSPError(f"{where}: source {source!r} does not exist ({resolved})")
    return resolved


def _component_source(base_dir, source, where, root):
    """In an archive (``root``): a component's source must be a relative path to a file inside it."""
    if root is None:
        return
    if "://" in source or source.startswith("file:"):
        raise SSPError(f"{where}: source {source!r}: an archive's FMUs are relative paths inside it")
    if "\0" in source or Path(source).is_absolute():
        raise SSPError(f"{where}: source {source!r} is an absolute path (use a path inside the archive)")
    if not _within(root, (Path(base_dir) / source).resolve()):
        raise SSPError(f"{where}: source {source!r} lies outside the archive (an archive must be self-contained)")


def read_ssd(path, archive_root=None):
    """Read an SSD file into a System (parameters resolved and type-checked, sources checked to exist).

    ``archive_root``: the folder of the archive the SSD was extracted from; every source
    (FMUs, parameter sets) must then lie inside it.  SSPError for anything malformed or
    unsupported, naming the file and the place.
    """
    from .parameters import check_types

    path = Path(path)
    try:
        root = parse_xml_file(path)
    except (OSError, UnsafeXML) as exc:
        raise SSPError(str(exc)) from None
    if root.tag != _q(SSD_NS, "SystemStructureDescription"):
        raise SSPError(f"{path}: not an SSP 1.0 SystemStructureDescription (root element {root.tag!r})")
    base_dir = path.parent
    sys_el = root.find(_q(SSD_NS, "System"))
    if sys_el is None:
        raise SSPError(f"{path}: no System element")
    system = System(name=sys_el.get("name") or root.get("name") or path.stem, base_dir=base_dir, ssd_path=path,
                    description=sys_el.get("description"))
    if _parse_connectors(sys_el, path, "System"):
        raise SSPError(_where(path, "System/Connectors") + ": system-level connectors are not supported")
    if sys_el.find(_q(SSD_NS, "SignalDictionaries")) is not None:
        raise SSPError(_where(path, "System/SignalDictionaries") + ": signal dictionaries are not supported")
    elements = sys_el.find(_q(SSD_NS, "Elements"))
    for el in list(elements) if elements is not None else []:
        kind = _local(el.tag)
        if kind != "Component":
            raise SSPError(_where(path, f"System/Elements/{kind}[{el.get('name')!r}]") +
                           f": element kind {kind!r} is not supported (only FMU Components)")
        name, source = el.get("name"), el.get("source")
        where = _where(path, f"Component[{name!r}]")
        ctype = el.get("type", FMU_TYPE)
        if ctype != FMU_TYPE:
            raise SSPError(f"{where}: component type {ctype!r} is not supported ({FMU_TYPE})")
        if not name or not source:
            raise SSPError(f"{where}: a Component needs name and source")
        if name in system.components:
            raise SSPError(f"{where}: duplicate component name")
        if "." in name:
            raise SSPError(f"{where}: component names must not contain '.'")
        if el.get("implementation", "CoSimulation") != "CoSimulation":
            raise SSPError(f"{where}: implementation {el.get('implementation')!r} is not supported (CoSimulation)")
        _component_source(base_dir, source, where, archive_root)
        comp = Component(name, source, _parse_connectors(el, path, f"Component[{name!r}]"), ctype)
        system.components[name] = comp
        for i, b in enumerate(el.iter(_q(SSD_NS, "ParameterBinding"))):
            vals, origin = _binding_values(b, path, base_dir, f"{where}/ParameterBinding[{i}]",
                                           system.parameter_sources, archive_root)
            system.parameters.update(check_types(system, {f"{name}.{k}": v for k, v in vals.items()}, origin))
    bindings = sys_el.find(_q(SSD_NS, "ParameterBindings"))
    for i, b in enumerate(bindings.findall(_q(SSD_NS, "ParameterBinding")) if bindings is not None else []):
        where = _where(path, f"System/ParameterBindings/ParameterBinding[{i}]")
        vals, origin = _binding_values(b, path, base_dir, where, system.parameter_sources, archive_root)
        system.parameters.update(check_types(system, vals, origin))
    conns = sys_el.find(_q(SSD_NS, "Connections"))
    for i, c in enumerate(conns.findall(_q(SSD_NS, "Connection")) if conns is not None else []):
        where = _where(path, f"System/Connections/Connection[{i}]")
        se, sc, ee, ec = (c.get(a) for a in ("startElement", "startConnector", "endElement", "endConnector"))
        if not se or not ee:
            raise SSPError(f"{where}: connections to system connectors are not supported (startElement/endElement)")
        if not sc or not ec:
            raise SSPError(f"{where}: startConnector and endConnector are required")
        conn = Connection(se, sc, ee, ec)
        for t in c:
            tname = _local(t.tag)
            if tname == "LinearTransformation":
                conn.factor = _float(t.get("factor", "1"), f"{where}/LinearTransformation@factor")
                conn.offset = _float(t.get("offset", "0"), f"{where}/LinearTransformation@offset")
            elif tname in ("BooleanMappingTransformation", "IntegerMappingTransformation",
                           "EnumerationMappingTransformation"):
                raise SSPError(f"{where}: {tname} is not supported (only LinearTransformation)")
        system.connections.append(conn)
    _read_units(root, system)
    _read_experiment(root, system, path)
    _read_master_annotation(sys_el, system, path)
    _check_experiment(system, path)
    return system


def _check_experiment(system, path):
    """The experiment an SSD states must be one that runs: finite times, stop after start, 0 < step <= the run."""
    where = _where(path, "DefaultExperiment")
    start, stop, step = system.start_time, system.stop_time, system.step_size
    if not math.isfinite(start):
        raise SSPError(f"{where}@startTime: {start!r} is out of range: allowed a finite number [s]")
    if stop is not None and not (math.isfinite(stop) and stop > start):
        raise SSPError(f"{where}@stopTime: {stop!r} is out of range: allowed a finite number > startTime = "
                       f"{start!r} s")
    if step is not None:
        limit = f" and <= stopTime - startTime = {stop - start!r} s" if stop is not None else ""
        if not (math.isfinite(step) and step > 0.0) or (stop is not None and step > stop - start):
            raise SSPError(f"{_where(path, 'step size')} (osp:FixedStepAlgorithm@baseStepSize or comanip:Master@"
                           f"stepSize): {step!r} is out of range: allowed > 0{limit}")


def _read_units(root, system):
    units = root.find(_q(SSD_NS, "Units"))
    for u in units.findall(_q(SSC_NS, "Unit")) if units is not None else []:
        base = u.find(_q(SSC_NS, "BaseUnit"))
        system.units[u.get("name")] = {k: v for k, v in (base.attrib.items() if base is not None else [])}


def _read_experiment(root, system, path):
    exp = root.find(_q(SSD_NS, "DefaultExperiment"))
    if exp is None:
        return
    where = _where(path, "DefaultExperiment")
    if exp.get("startTime") is not None:
        system.start_time = _float(exp.get("startTime"), f"{where}@startTime")
    if exp.get("stopTime") is not None:
        system.stop_time = _float(exp.get("stopTime"), f"{where}@stopTime")
    for ann in exp.iter(_q(SSC_NS, "Annotation")):
        if ann.get("type") == OSP_ANNOTATION:
            for fixed in ann.iter(_q(OSP_NS, "FixedStepAlgorithm")):
                system.step_size = _float(fixed.get("baseStepSize"), f"{where}/osp:FixedStepAlgorithm@baseStepSize")


def _read_master_annotation(sys_el, system, path):
    for ann in sys_el.iter(_q(SSC_NS, "Annotation")):
        if ann.get("type") != COMANIP_ANNOTATION:
            continue
        master = ann.find(_q(COMANIP_NS, "Master"))
        if master is None:
            continue
        where = _where(path, "System/Annotations/comanip:Master")
        if master.get("order"):
            system.order = master.get("order").split()
            unknown = [n for n in system.order if n not in system.components]
            if unknown or sorted(system.order) != sorted(system.components):
                note = "".join(normalisation_note(n, system.components, "component") for n in unknown[:1])
                raise SSPError(f"{where}: order {system.order} must name every component once "
                               f"({', '.join(map(escaped, system.components))}){note}")
        if master.get("scheme"):
            if master.get("scheme") not in ("gauss-seidel", "jacobi"):
                raise SSPError(f"{where}: scheme {master.get('scheme')!r} (gauss-seidel or jacobi)")
            system.scheme = master.get("scheme")
        if master.get("stepSize") is not None:  # checked even where the OSP base step size takes precedence
            step = _float(master.get("stepSize"), f"{where}@stepSize")
            if not step > 0.0:
                raise SSPError(f"{where}@stepSize: {step!r} is out of range: allowed > 0 [s]")
            if system.step_size is None:
                system.step_size = step


# ---------------------------------------------------------------------------- writing


def _value_element(parent, kind, unit=None):
    attrs = {"unit": unit} if unit and kind == "Real" else {}
    ET.SubElement(parent, _q(SSC_NS, kind), attrs)


def _omsimulator_annotation(annotations, step_size):
    """OMSimulator's system annotation (``OMS_NS`` says why), as the first child of ``annotations``: its fixed-step
    master ("oms-ma", a Jacobi scheme) at ``step_size`` [s]."""
    ann = ET.SubElement(annotations, _q(SSC_NS, "Annotation"), {"type": OMS_ANNOTATION})
    info = ET.SubElement(ET.SubElement(ann, _q(OMS_NS, "Annotations")), _q(OMS_NS, "SimulationInformation"))
    ET.SubElement(info, _q(OMS_NS, "FixedStepMaster"), {"description": "oms-ma", "stepSize": repr(step_size)})


def ssd_text(system, parameter_sources=None, inline_parameters=None, description=None):
    """The SSD of ``system`` as text.

    parameter_sources: SSV files (relative paths) to bind at system level;
    inline_parameters: {'Component.connector': value} to bind inline after them.
    """
    for prefix, ns in (("ssd", SSD_NS), ("ssc", SSC_NS), ("ssv", SSV_NS), ("osp", OSP_NS), ("comanip", COMANIP_NS),
                       ("oms", OMS_NS)):
        ET.register_namespace(prefix, ns)
    root = ET.Element(_q(SSD_NS, "SystemStructureDescription"), {"version": "1.0", "name": system.name})
    sys_el = ET.SubElement(root, _q(SSD_NS, "System"), {"name": system.name})
    if description:
        sys_el.set("description", description)
    elements = ET.SubElement(sys_el, _q(SSD_NS, "Elements"))
    for comp in system.components.values():
        c = ET.SubElement(elements, _q(SSD_NS, "Component"),
                          {"name": comp.name, "type": comp.type, "source": comp.source})
        box = ET.SubElement(c, _q(SSD_NS, "Connectors"))
        for con in comp.connectors.values():
            e = ET.SubElement(box, _q(SSD_NS, "Connector"), {"name": con.name, "kind": con.kind})
            _value_element(e, con.type, con.unit)
    conns = ET.SubElement(sys_el, _q(SSD_NS, "Connections"))
    for conn in system.connections:
        e = ET.SubElement(conns, _q(SSD_NS, "Connection"), {
            "startElement": conn.start_element, "startConnector": conn.start_connector,
            "endElement": conn.end_element, "endConnector": conn.end_connector})
        if conn.factor is not None or conn.offset is not None:
            ET.SubElement(e, _q(SSC_NS, "LinearTransformation"),
                          {"factor": repr(conn.factor if conn.factor is not None else 1.0),
                           "offset": repr(conn.offset if conn.offset is not None else 0.0)})
    if parameter_sources or inline_parameters:
        # SSP requires ParameterBindings before Elements
        pb = ET.Element(_q(SSD_NS, "ParameterBindings"))
        sys_el.insert(0, pb)
        for src in parameter_sources or []:
            ET.SubElement(pb, _q(SSD_NS, "ParameterBinding"), {"source": src})
        if inline_parameters:
            from .ssv import parameter_set_element

            b = ET.SubElement(pb, _q(SSD_NS, "ParameterBinding"))
            pv = ET.SubElement(b, _q(SSD_NS, "ParameterValues"))
            pv.append(parameter_set_element(inline_parameters, "inline"))
    if system.order or system.scheme or system.step_size:
        anns = ET.SubElement(sys_el, _q(SSD_NS, "Annotations"))
        if system.step_size:
            _omsimulator_annotation(anns, system.step_size)
        ann = ET.SubElement(anns, _q(SSC_NS, "Annotation"), {"type": COMANIP_ANNOTATION})
        attrs = {}
        if system.order:
            attrs["order"] = " ".join(system.order)
        if system.scheme:
            attrs["scheme"] = system.scheme
        if system.step_size:
            attrs["stepSize"] = repr(system.step_size)
        ET.SubElement(ann, _q(COMANIP_NS, "Master"), attrs)
    if system.units:
        units = ET.SubElement(root, _q(SSD_NS, "Units"))
        for name, base in system.units.items():
            u = ET.SubElement(units, _q(SSC_NS, "Unit"), {"name": name})
            ET.SubElement(u, _q(SSC_NS, "BaseUnit"), {k: str(v) for k, v in base.items()})
    exp = ET.SubElement(root, _q(SSD_NS, "DefaultExperiment"), {"startTime": repr(system.start_time)})
    if system.stop_time is not None:
        exp.set("stopTime", repr(system.stop_time))
    if system.step_size:
        anns = ET.SubElement(exp, _q(SSD_NS, "Annotations"))
        ann = ET.SubElement(anns, _q(SSC_NS, "Annotation"), {"type": OSP_ANNOTATION})
        alg = ET.SubElement(ann, _q(OSP_NS, "Algorithm"))
        ET.SubElement(alg, _q(OSP_NS, "FixedStepAlgorithm"), {"baseStepSize": repr(system.step_size)})
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def write_ssd(path, system, parameter_sources=None, inline_parameters=None, description=None):
    write_atomic(path, ssd_text(system, parameter_sources, inline_parameters, description))
    return path
