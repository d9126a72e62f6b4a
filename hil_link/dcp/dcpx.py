"""The DCP slave description (dcpx): read, write, check (``docs/dcp-profile.md`` §6).

``read(source)`` turns a dcpx file (or its bytes) into a ``SlaveDescription`` of plain data classes
and runs ``check`` on it; ``write(desc, path)`` / ``to_xml(desc)`` give the XML back in the schema's
element order, start values written so that they read back bit for bit.  ``check`` is our own
semantic check (unique names and value references, start values present and in range, dimensions
that resolve, steps, time resolutions, ports).  Standard library only: the check against the DCP
1.0 XSD (lxml) is ``orchestrator.hil.dcpx_schema``, outside the FMU.

Elements the model does not interpret (UnitDefinitions, TypeDefinitions, VendorAnnotations,
transports other than UDP_IPv4, a variable's Annotations and Dependencies) are kept as XML and
written back unchanged.
"""

import copy
import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

from ...plant.errors import Error
from ...plant.xmlsafe import MAX_XML_BYTES, NotRegularFile, UnsafeXML, parse_xml_bytes, read_regular
from .constants import DataType
from .values import check_value

__all__ = [
    "DcpxError", "Variable", "PortSet", "Resolution", "ResolutionRange", "NonRealTime", "SlaveDescription",
    "read", "write", "to_xml", "check", "CAUSALITIES",
]

CAUSALITIES = ("Input", "Output", "Parameter", "StructuralParameter")
CAPABILITIES = ("canAcceptConfigPdus", "canHandleReset", "canHandleVariableSteps", "canMonitorHeartbeat",
                "canProvideLogOnRequest", "canProvideLogOnNotification")
_TYPES_BY_XML = {t.xml: t for t in DataType}
_UUID = re.compile(r"^[0-9a-fA-F]{8}-[0-9a-fA-F]{4}-[0-9a-fA-F]{4}-[0-9a-fA-F]{4}-[0-9a-fA-F]{12}$")
_UINTS = (DataType.uint8, DataType.uint16, DataType.uint32, DataType.uint64)


class DcpxError(Error, ValueError):
    """A slave description that cannot be read or does not pass the checks; the message names the file."""


@dataclass
class Variable:
    """One ``Variable`` of the description.

    Attributes
    ----------
    causality : str
        "Input", "Output", "Parameter" or "StructuralParameter".
    start : tuple or None
        Start values (one per element, or one for all); a string or binary variable has one str/bytes.
    dimensions : tuple
        Each ``("constant", n)`` or ``("linkedVR", vr)``; ``()`` for a scalar.
    type_attributes : dict
        The type element's other attributes as text (``unit``, ``min``, ``max``, ``maxSize``, ...).
    attributes : dict
        The Variable element's other attributes as text (``variability``, ``maxConsecMissedPdus``, ...).
    default_steps, fixed_steps, min_steps, max_steps, initialization :
        Output only: the steps the output may be configured with (CFG_steps), and whether it is
        available in initialization.
    """

    name: str
    value_reference: int
    causality: str
    data_type: DataType
    start: tuple = None
    dimensions: tuple = ()
    description: str = None
    type_attributes: dict = field(default_factory=dict)
    attributes: dict = field(default_factory=dict)
    default_steps: int = 1
    fixed_steps: bool = True
    min_steps: int = None
    max_steps: int = None
    initialization: bool = False
    extra_elements: list = field(default_factory=list)  # Dependencies (in the causality), Annotations


@dataclass
class PortSet:
    """The ports a slave offers for DAT_input_output or DAT_parameter (AvailablePortRange/AvailablePort)."""

    host: str = None
    ranges: list = field(default_factory=list)  # (from, to), inclusive
    ports: list = field(default_factory=list)

    def __contains__(self, port):
        return port in self.ports or any(lo <= port <= hi for lo, hi in self.ranges)


@dataclass
class Resolution:
    """A time resolution numerator/denominator [s] the slave supports."""

    numerator: int = 1
    denominator: int = 1000
    fixed: bool = True
    recommended: bool = None


@dataclass
class ResolutionRange:
    numerator_from: int
    numerator_to: int
    denominator: int


@dataclass
class NonRealTime:
    """The NonRealTime op mode: the steps STC_do_step may ask for."""

    default_steps: int = 1
    fixed_steps: bool = True
    min_steps: int = None
    max_steps: int = None


@dataclass
class SlaveDescription:
    """A dcpx file as data.  ``control_host``/``control_port`` are UDP_IPv4's Control element."""

    name: str
    uuid: str
    major: int = 1
    minor: int = 0
    attributes: dict = field(default_factory=dict)  # description, author, version, generationTool, ...
    hard_real_time: bool = False
    soft_real_time: bool = False
    non_real_time: NonRealTime = None
    resolutions: list = field(default_factory=list)
    resolution_ranges: list = field(default_factory=list)
    heartbeat: tuple = None  # MaximumPeriodicInterval (numerator, denominator) [s]
    udp: bool = True  # UDP_IPv4 present
    control_host: str = None
    control_port: int = None
    max_pdu_size: int = None  # UDP_IPv4 maxPduSize attribute if given
    io_ports: PortSet = None
    param_ports: PortSet = None
    capabilities: dict = field(default_factory=dict)
    variables: list = field(default_factory=list)
    log_categories: dict = field(default_factory=dict)  # id -> name
    log_templates: list = field(default_factory=list)  # (id, category, level, msg)
    has_log: bool = False
    other_elements: dict = field(default_factory=dict)  # UnitDefinitions, TypeDefinitions, VendorAnnotations
    other_transports: list = field(default_factory=list)  # CAN, USB2, Bluetooth, TCP_IPv4 elements

    def capability(self, name):
        return bool(self.capabilities.get(name, False))

    def variable(self, name):
        """The variable named ``name``; KeyError naming it otherwise."""
        for v in self.variables:
            if v.name == name:
                return v
        raise KeyError(f"no variable {name!r} in slave description {self.name!r}")

    def by_vr(self, vr):
        """The variable with value reference ``vr``, or None."""
        for v in self.variables:
            if v.value_reference == vr:
                return v
        return None

    def of(self, causality):
        return [v for v in self.variables if v.causality == causality]

    def dimensions(self, var, values=None):
        """``var``'s resolved dimensions (tuple of ints); linkedVR read from ``values`` (vr -> value) or start."""
        dims = []
        for kind, n in var.dimensions:
            if kind == "constant":
                dims.append(n)
                continue
            linked = self.by_vr(n)
            if values is not None and n in values:
                value = values[n]
            elif linked is not None and linked.start:
                value = linked.start[0]
            else:
                raise DcpxError(f"variable {var.name!r}: dimension linked to value reference {n}, which has no value")
            dims.append(int(value))
        return tuple(dims)

    def step_seconds(self, numerator=None, denominator=None):
        """The time resolution [s]: the one given, else the fixed or recommended, else the first."""
        if numerator is None:
            numerator, denominator = self.default_resolution()
        return numerator / denominator

    def default_resolution(self):
        """(numerator, denominator) of the fixed resolution, else the recommended, else the first."""
        for r in self.resolutions:
            if r.fixed:
                return r.numerator, r.denominator
        for r in self.resolutions:
            if r.recommended:
                return r.numerator, r.denominator
        if self.resolutions:
            return self.resolutions[0].numerator, self.resolutions[0].denominator
        if self.resolution_ranges:
            r = self.resolution_ranges[0]
            return r.numerator_from, r.denominator
        raise DcpxError(f"slave description {self.name!r} declares no time resolution")

    def supports_resolution(self, numerator, denominator):
        """True if numerator/denominator is one of the declared resolutions or in a declared range."""
        if numerator == 0 and denominator == 0:
            return False
        for r in self.resolutions:
            if r.numerator * denominator == r.denominator * numerator:
                return True
        for r in self.resolution_ranges:
            if r.numerator_from * denominator <= numerator * r.denominator <= r.numerator_to * denominator:
                return True
        return False


# ---------------------------------------------------------------------------- reading


def _bool(text, default=False):
    if text is None:
        return default
    if text in ("true", "1"):
        return True
    if text in ("false", "0"):
        return False
    raise ValueError(f"{text!r} is not a boolean")


def _int(text, default=None):
    return default if text is None else int(text)


def _parse_start(dtype, text):
    if text is None:
        return None
    if dtype is DataType.string:
        return (text,)
    if dtype is DataType.binary:
        return (bytes.fromhex(text),)
    items = text.split()
    if dtype in (DataType.float32, DataType.float64):
        return tuple(float(x) for x in items)
    return tuple(int(x) for x in items)


def _read_ports(el):
    if el is None:
        return None
    ports = PortSet(host=el.get("host"))
    for child in el:
        if child.tag == "AvailablePortRange":
            ports.ranges.append((int(child.get("from")), int(child.get("to"))))
        elif child.tag == "AvailablePort":
            ports.ports.append(int(child.get("port")))
    return ports


def _read_variable(el):
    attrs = dict(el.attrib)
    name = attrs.pop("name")
    vr = int(attrs.pop("valueReference"))
    description = attrs.pop("description", None)
    caus = None
    extra = []
    for child in el:
        if child.tag in CAUSALITIES:
            caus = child
        else:
            extra.append(copy.deepcopy(child))
    if caus is None:
        raise ValueError(f"variable {name!r} has none of {', '.join(CAUSALITIES)}")
    type_el = None
    dims = []
    for child in caus:
        if child.tag in _TYPES_BY_XML:
            type_el = child
        elif child.tag == "Dimensions":
            for d in child:
                if d.get("constant") is not None:
                    dims.append(("constant", int(d.get("constant"))))
                elif d.get("linkedVR") is not None:
                    dims.append(("linkedVR", int(d.get("linkedVR"))))
                else:
                    raise ValueError(f"variable {name!r}: a Dimension needs constant or linkedVR")
        else:
            extra.append(copy.deepcopy(child))
    if type_el is None:
        raise ValueError(f"variable {name!r} has no data type element")
    dtype = _TYPES_BY_XML[type_el.tag]
    type_attrs = dict(type_el.attrib)
    start = _parse_start(dtype, type_attrs.pop("start", None))
    var = Variable(name=name, value_reference=vr, causality=caus.tag, data_type=dtype, start=start,
                   dimensions=tuple(dims), description=description, type_attributes=type_attrs, attributes=attrs,
                   extra_elements=extra)
    if caus.tag == "Output":
        var.default_steps = _int(caus.get("defaultSteps"), 1)
        var.fixed_steps = _bool(caus.get("fixedSteps"), True)
        var.min_steps = _int(caus.get("minSteps"))
        var.max_steps = _int(caus.get("maxSteps"))
        var.initialization = _bool(caus.get("initialization"), False)
    return var


def _parse(root):
    if root.tag != "dcpSlaveDescription":
        raise ValueError(f"the root element is {root.tag!r}, not dcpSlaveDescription")
    attrs = dict(root.attrib)
    desc = SlaveDescription(name=attrs.pop("dcpSlaveName", None), uuid=attrs.pop("uuid", None),
                            major=_int(attrs.pop("dcpMajorVersion", None)),
                            minor=_int(attrs.pop("dcpMinorVersion", None)), attributes=attrs)
    desc.udp = False
    for el in root:
        tag = el.tag
        if tag == "OpMode":
            for m in el:
                if m.tag == "HardRealTime":
                    desc.hard_real_time = True
                elif m.tag == "SoftRealTime":
                    desc.soft_real_time = True
                elif m.tag == "NonRealTime":
                    desc.non_real_time = NonRealTime(_int(m.get("defaultSteps"), 1), _bool(m.get("fixedSteps"), True),
                                                     _int(m.get("minSteps")), _int(m.get("maxSteps")))
        elif tag == "TimeRes":
            for r in el:
                if r.tag == "Resolution":
                    rec = r.get("recommended")
                    desc.resolutions.append(Resolution(_int(r.get("numerator"), 1), _int(r.get("denominator"), 1000),
                                                       _bool(r.get("fixed"), True),
                                                       None if rec is None else _bool(rec)))
                elif r.tag == "ResolutionRange":
                    desc.resolution_ranges.append(ResolutionRange(int(r.get("numeratorFrom")),
                                                                  int(r.get("numeratorTo")), int(r.get("denominator"))))
        elif tag == "Heartbeat":
            mpi = el.find("MaximumPeriodicInterval")
            desc.heartbeat = (_int(mpi.get("numerator"), 1), _int(mpi.get("denominator"), 1))
        elif tag == "TransportProtocols":
            for tp in el:
                if tp.tag != "UDP_IPv4":
                    desc.other_transports.append(copy.deepcopy(tp))
                    continue
                desc.udp = True
                desc.max_pdu_size = _int(tp.get("maxPduSize"))
                control = tp.find("Control")
                if control is not None:
                    desc.control_host = control.get("host")
                    desc.control_port = _int(control.get("port"))
                desc.io_ports = _read_ports(tp.find("DAT_input_output"))
                desc.param_ports = _read_ports(tp.find("DAT_parameter"))
        elif tag == "CapabilityFlags":
            desc.capabilities = {k: _bool(v) for k, v in el.attrib.items()}
        elif tag == "Variables":
            desc.variables = [_read_variable(v) for v in el if v.tag == "Variable"]
        elif tag == "Log":
            desc.has_log = True
            for c in el.iterfind("Categories/Category"):
                desc.log_categories[int(c.get("id"))] = c.get("name")
            for t in el.iterfind("Templates/Template"):
                desc.log_templates.append((int(t.get("id")), int(t.get("category")), int(t.get("level")), t.get("msg")))
        else:
            desc.other_elements[tag] = copy.deepcopy(el)
    return desc


def read(source, checked=True):
    """The SlaveDescription of a dcpx file (path) or of its XML (bytes); DcpxError naming the file otherwise.

    ``checked``: also run ``check`` and raise on its first problems.
    """
    if isinstance(source, (bytes, bytearray)):
        where, data = "dcpx", bytes(source)
    else:
        where = str(source)
        try:  # a regular file only (a FIFO or a device is refused before a byte is read), bounded in size
            data = read_regular(Path(source), MAX_XML_BYTES)
        except NotRegularFile as exc:
            raise DcpxError(str(exc)) from None
        except OSError as exc:
            raise DcpxError(f"{where}: cannot read: {exc.strerror or exc}") from None
    try:  # the one XML rule (plant/xmlsafe.py): no DTD, no entities, bounded size and depth
        root = parse_xml_bytes(data, where)
    except UnsafeXML as exc:
        raise DcpxError(str(exc).replace("malformed XML", "not well-formed XML")) from None
    try:
        desc = _parse(root)
    except (ValueError, TypeError, AttributeError) as exc:
        raise DcpxError(f"{where}: {exc}") from None
    if checked:
        problems = check(desc)
        if problems:
            raise DcpxError(f"{where}: " + "; ".join(problems[:5]) + (" ..." if len(problems) > 5 else ""))
    return desc


# ---------------------------------------------------------------------------- writing


def _fmt_number(dtype, x):
    if dtype in (DataType.float32, DataType.float64):
        if math.isnan(x):
            return "NaN"
        if math.isinf(x):
            return "INF" if x > 0 else "-INF"
        return repr(float(x))
    return str(int(x))


def _fmt_start(dtype, start):
    if dtype is DataType.string:
        return start[0]
    if dtype is DataType.binary:
        return bytes(start[0]).hex().upper()
    return " ".join(_fmt_number(dtype, x) for x in start)


def _b(value):
    return "true" if value else "false"


def _write_ports(parent, tag, ports):
    if ports is None:
        return
    el = ET.SubElement(parent, tag, {} if ports.host is None else {"host": ports.host})
    for lo, hi in ports.ranges:
        ET.SubElement(el, "AvailablePortRange", {"from": str(lo), "to": str(hi)})
    for p in ports.ports:
        ET.SubElement(el, "AvailablePort", {"port": str(p)})


def _steps_attrs(x):
    """The step attributes of an Output or of NonRealTime that differ from the schema's defaults."""
    a = {}
    if x.default_steps != 1:
        a["defaultSteps"] = str(x.default_steps)
    if not x.fixed_steps:
        a["fixedSteps"] = "false"
    if x.min_steps is not None:
        a["minSteps"] = str(x.min_steps)
    if x.max_steps is not None:
        a["maxSteps"] = str(x.max_steps)
    return a


def _write_variable(parent, var):
    attrs = {"name": var.name, "valueReference": str(var.value_reference)}
    if var.description is not None:
        attrs["description"] = var.description
    attrs.update(var.attributes)
    el = ET.SubElement(parent, "Variable", attrs)
    caus_attrs = {}
    if var.causality == "Output":
        caus_attrs = _steps_attrs(var)
        if var.initialization:
            caus_attrs["initialization"] = "true"
    caus = ET.SubElement(el, var.causality, caus_attrs)
    type_attrs = dict(var.type_attributes)
    if var.start is not None:
        type_attrs = {"start": _fmt_start(var.data_type, var.start), **type_attrs}
    ET.SubElement(caus, var.data_type.xml, type_attrs)
    if var.dimensions:
        dims = ET.SubElement(caus, "Dimensions")
        for kind, n in var.dimensions:
            ET.SubElement(dims, "Dimension", {kind: str(n)})
    for extra in var.extra_elements:
        (caus if extra.tag == "Dependencies" else el).append(copy.deepcopy(extra))


def to_xml(desc):
    """The dcpx XML (UTF-8 bytes, with declaration) of ``desc``, elements in the schema's order."""
    attrs = {"dcpMajorVersion": str(desc.major), "dcpMinorVersion": str(desc.minor), "dcpSlaveName": desc.name,
             "uuid": desc.uuid}
    attrs.update(desc.attributes)
    root = ET.Element("dcpSlaveDescription", attrs)
    op = ET.SubElement(root, "OpMode")
    if desc.hard_real_time:
        ET.SubElement(op, "HardRealTime")
    if desc.soft_real_time:
        ET.SubElement(op, "SoftRealTime")
    if desc.non_real_time is not None:
        ET.SubElement(op, "NonRealTime", _steps_attrs(desc.non_real_time))
    for tag in ("UnitDefinitions", "TypeDefinitions", "VendorAnnotations"):
        if tag in desc.other_elements:
            root.append(copy.deepcopy(desc.other_elements[tag]))
    tr = ET.SubElement(root, "TimeRes")
    for r in desc.resolutions:
        a = {"numerator": str(r.numerator), "denominator": str(r.denominator), "fixed": _b(r.fixed)}
        if r.recommended is not None:
            a["recommended"] = _b(r.recommended)
        ET.SubElement(tr, "Resolution", a)
    for r in desc.resolution_ranges:
        ET.SubElement(tr, "ResolutionRange", {"numeratorFrom": str(r.numerator_from),
                                              "numeratorTo": str(r.numerator_to), "denominator": str(r.denominator)})
    if desc.heartbeat is not None:
        hb = ET.SubElement(root, "Heartbeat")
        ET.SubElement(hb, "MaximumPeriodicInterval", {"numerator": str(desc.heartbeat[0]),
                                                      "denominator": str(desc.heartbeat[1])})
    tps = ET.SubElement(root, "TransportProtocols")
    if desc.udp:
        udp_attrs = {} if desc.max_pdu_size is None else {"maxPduSize": str(desc.max_pdu_size)}
        udp = ET.SubElement(tps, "UDP_IPv4", udp_attrs)
        if desc.control_host is not None or desc.control_port is not None:
            c = {}
            if desc.control_host is not None:
                c["host"] = desc.control_host
            if desc.control_port is not None:
                c["port"] = str(desc.control_port)
            ET.SubElement(udp, "Control", c)
        _write_ports(udp, "DAT_input_output", desc.io_ports)
        _write_ports(udp, "DAT_parameter", desc.param_ports)
    for tp in desc.other_transports:
        tps.append(copy.deepcopy(tp))
    ET.SubElement(root, "CapabilityFlags", {k: _b(v) for k, v in desc.capabilities.items()})
    vs = ET.SubElement(root, "Variables")
    for v in desc.variables:
        _write_variable(vs, v)
    if desc.has_log or desc.log_categories or desc.log_templates:
        log = ET.SubElement(root, "Log")
        cats = ET.SubElement(log, "Categories")
        for cid, name in desc.log_categories.items():
            ET.SubElement(cats, "Category", {"id": str(cid), "name": name})
        temps = ET.SubElement(log, "Templates")
        for tid, cat, level, msg in desc.log_templates:
            ET.SubElement(temps, "Template", {"id": str(tid), "category": str(cat), "level": str(level), "msg": msg})
    ET.indent(root, "  ")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8") + b"\n"


def write(desc, path):
    """Write ``desc`` as a dcpx file; returns the path."""
    path = Path(path)
    path.write_bytes(to_xml(desc))
    return path


# ---------------------------------------------------------------------------- checks


def check(desc):
    """Problems of ``desc`` as a DCP 1.0 slave description for this profile (UDP_IPv4); [] if none."""
    p = []
    if not desc.name:
        p.append("dcpSlaveName is empty")
    if not desc.uuid or not _UUID.match(desc.uuid):
        p.append(f"uuid {desc.uuid!r} is not a UUID (8-4-4-4-12 hex digits)")
    for what, v in (("dcpMajorVersion", desc.major), ("dcpMinorVersion", desc.minor)):
        if not isinstance(v, int) or not 0 <= v <= 255:
            p.append(f"{what} {v!r} is not in [0, 255]")
    if not (desc.hard_real_time or desc.soft_real_time or desc.non_real_time):
        p.append("OpMode names no operating mode")
    n = desc.non_real_time
    if n is not None:
        if n.default_steps < 1:
            p.append("NonRealTime defaultSteps must be >= 1")
        if not n.fixed_steps and (n.min_steps is None or n.max_steps is None or n.min_steps > n.max_steps):
            p.append("NonRealTime with fixedSteps=false needs minSteps <= maxSteps")
    if not desc.resolutions and not desc.resolution_ranges:
        p.append("TimeRes declares no Resolution")
    for r in desc.resolutions:
        if r.numerator < 1 or r.denominator < 1:
            p.append(f"Resolution {r.numerator}/{r.denominator} s: numerator and denominator must be >= 1")
    for r in desc.resolution_ranges:
        if r.denominator < 1 or not 1 <= r.numerator_from <= r.numerator_to:
            p.append(f"ResolutionRange {r.numerator_from}..{r.numerator_to}/{r.denominator} is empty or invalid")
    if not desc.udp:
        p.append("no UDP_IPv4 transport (the only transport this profile implements)")
    elif desc.control_port is None:
        p.append("UDP_IPv4 has no Control port")
    for what, ports in (("DAT_input_output", desc.io_ports), ("DAT_parameter", desc.param_ports)):
        if ports is not None:
            for lo, hi in ports.ranges:
                if not 0 <= lo <= hi <= 65535:
                    p.append(f"{what} AvailablePortRange {lo}..{hi} is empty or out of [0, 65535]")
    p.extend(_check_variables(desc))
    for tid, cat, level, _ in desc.log_templates:
        if cat not in desc.log_categories:
            p.append(f"log template {tid} names category {cat}, which is not declared")
        if not 0 <= level <= 4:
            p.append(f"log template {tid} has level {level} (0..4)")
    return p


def _check_variables(desc):
    p = []
    names, vrs = set(), set()
    by_vr = {v.value_reference: v for v in desc.variables}
    for v in desc.variables:
        where = f"variable {v.name!r}"
        if v.name in names:
            p.append(f"{where}: the name is used twice")
        if v.value_reference in vrs:
            p.append(f"{where}: value reference {v.value_reference} is used twice")
        names.add(v.name)
        vrs.add(v.value_reference)
        if v.causality not in CAUSALITIES:
            p.append(f"{where}: causality {v.causality!r} is not one of {', '.join(CAUSALITIES)}")
        if v.causality == "StructuralParameter" and v.data_type not in _UINTS:
            p.append(f"{where}: a structural parameter must be Uint8..Uint64, not {v.data_type.xml}")
        if v.causality != "Output" and v.start is None:
            p.append(f"{where}: an {v.causality} needs a start value")
        count = 1
        for kind, n in v.dimensions:
            if kind == "constant":
                if n < 1:
                    p.append(f"{where}: a constant dimension must be >= 1")
                count = None if count is None else count * max(n, 1)
            else:
                linked = by_vr.get(n)
                if linked is None or linked.causality != "StructuralParameter":
                    p.append(f"{where}: dimension linked to value reference {n}, which is not a structural parameter")
                count = None  # known only once the structural parameter is configured
        if v.start is not None:
            if v.data_type in (DataType.string, DataType.binary):
                if len(v.start) != 1:
                    p.append(f"{where}: a {v.data_type.xml} has one start value")
            elif count is not None and len(v.start) not in (1, count):
                p.append(f"{where}: {len(v.start)} start values for {count} elements")
            for x in v.start:
                try:
                    check_value(v.data_type, x)
                except ValueError as exc:
                    p.append(f"{where}: start value {exc}")
                    break
        if v.causality == "Output":
            if v.default_steps < 1:
                p.append(f"{where}: defaultSteps must be >= 1")
            if not v.fixed_steps and (v.min_steps is None or v.max_steps is None or v.min_steps > v.max_steps):
                p.append(f"{where}: fixedSteps=false needs minSteps <= maxSteps")
    return p


# ---------------------------------------------------------------------------- XSD

# DCPLib's XSD.hpp: C++ string constant -> the schema file name the others include it by
