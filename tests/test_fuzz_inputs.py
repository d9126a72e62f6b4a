"""Property-based fuzzing of what comanip reads from a user: SSV and SSD files, .ssp archives, ``--set``.

Each reader gets at least 1,000 generated inputs per run (``max_examples`` below; the seed is
fixed, ``derandomize``, so the suite is reproducible; ``COMANIP_FUZZ_EXAMPLES=20000`` for a
longer search with a random seed): documents built from SSP's own
vocabulary with hostile values (``../`` and absolute sources, a FIFO and a folder where a
file is expected, NaN, 32-bit overflow, wrong value types, DOCTYPEs in UTF-16) and then
mutated (truncated, bytes flipped, re-encoded, garbage).  The property: the reader returns
a well-formed result or raises its documented error type with a one-line message, never
anything else, and leaves no temporary folder.  A watchdog (SIGALRM) turns a hang into a
failure.
"""

import copy
import io
import os
import signal
import stat
import tempfile
import warnings
import xml.etree.ElementTree as ET
import zipfile
from datetime import timedelta
from pathlib import Path

import pytest
from comanip.orchestrator import SSP_DIR
from comanip.orchestrator.errors import UserError
from comanip.orchestrator.scenario.values import parse_assignment
from comanip.orchestrator.system.archive import open_ssp
from comanip.orchestrator.system.parameters import ParameterTypeError, check_types
from comanip.orchestrator.system.ssd import SSD_NS, SSPError, System, read_ssd
from comanip.orchestrator.system.ssv import SSC_NS, SSV_NS, SSVError, read_ssv
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"
COMANIP_NS = "https://comanip.invalid/ssp/master"
# per reader and run (the issue asks for >= 1,000); COMANIP_FUZZ_EXAMPLES=N runs N with a random seed instead
EXAMPLES = int(os.environ.get("COMANIP_FUZZ_EXAMPLES", "1000"))
FUZZ = settings(max_examples=EXAMPLES, deadline=timedelta(seconds=5), database=None,
                derandomize="COMANIP_FUZZ_EXAMPLES" not in os.environ,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.function_scoped_fixture, HealthCheck.filter_too_much])
WATCHDOG_S = 120 * max(1, EXAMPLES // 1000)  # a hang fails the test after this long (each test takes ~5-20 s)


@pytest.fixture(autouse=True)
def watchdog():
    def hung(signum, frame):
        raise TimeoutError(f"a reader did not return within {WATCHDOG_S} s (a hang)")

    previous = signal.signal(signal.SIGALRM, hung)
    signal.setitimer(signal.ITIMER_REAL, WATCHDOG_S)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


@pytest.fixture
def private_tmp(tmp_path, monkeypatch):
    """A temporary folder of this test's own for tempfile (leftovers are then this test's)."""
    folder = tmp_path / "tempdir"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    return folder


def _gist(exc, where):
    """The kind of an error message (its words without names and values), for hypothesis' statistics."""
    import re

    text = str(exc).replace(str(where), "")
    text = re.sub(r"'[^']*'|\"[^\"]*\"|\[[^\]]*\]|[-+0-9.e]+", "_", text)
    return text[:70]


def one_line(message):
    assert message and "\n" not in message and "\r" not in message, repr(message)


# ------------------------------------------------------------------ vocabulary

PRINTABLE = st.text(st.characters(blacklist_categories=("Cs", "Cc")), max_size=12)
NAMES = st.sampled_from(["Plant", "Human", "Controller", "Plant.l1", "Plant.substeps", "Controller.K_0",
                         "Controller.mode", "Human.F_max", "Controller.host", "Ghost.x", "", ".", "a.b.c", "l1",
                         "mode", "x", "q1", "tau1", "F_H_x", "substeps", "K_0", "Phi", "host", "\u00e9t\u00e9",
                         "a\nb", " Plant "]) | PRINTABLE | st.text(max_size=4)
NUMBERS = st.sampled_from(["0", "1", "-1", "0.0001", "1e-4", "10", "10.0", "nan", "NaN", "inf", "-inf", "INF",
                           "1e999", "", " 3 ", "0x10", "1_0", "3.0", "2.5", "2147483647", "2147483648",
                           "-2147483649", "99999999999999999999", "true", "false", "True", "\u0663", "1e-320"]) \
    | st.floats(allow_nan=True, allow_infinity=True).map(repr) | st.integers().map(str)
SOURCES = st.sampled_from(["paper.ssv", "resources/paper.ssv", "../paper.ssv", "../../x.ssv", "/etc/passwd",
                           "fifo.ssv", "dir.ssv", "bad.ssv", "missing.ssv", "http://example.invalid/x.ssv",
                           "#frag", "file:paper.ssv", "file:///etc/passwd", "", "a\0b", "C:\\x.ssv",
                           "resources/ComanipPlant.fmu", "resources/../../ComanipPlant.fmu",
                           "resources/Nobody.fmu", "fake.fmu", "dir.fmu", "resources", "."]) | PRINTABLE
VALUES = NUMBERS | NAMES | SOURCES
KINDS = st.sampled_from(["input", "output", "parameter", "calculatedParameter", "inout", "local", "", "INPUT"])
VALUE_TAGS = st.sampled_from(["Real", "Integer", "Boolean", "String", "Enumeration", "Binary", "real"])
ATTRIBUTES = ["name", "source", "kind", "value", "type", "prefix", "unit", "startElement", "startConnector",
              "endElement", "endConnector", "factor", "offset", "startTime", "stopTime", "baseStepSize", "stepSize",
              "order", "scheme", "implementation", "version"]
TAGS = [(SSD_NS, t) for t in ("Component", "Connector", "Connection", "ParameterBinding", "ParameterBindings",
                              "ParameterValues", "Elements", "System", "SignalDictionaries", "DefaultExperiment",
                              "ParameterMapping", "Connectors")] + \
    [(SSC_NS, t) for t in ("Real", "Integer", "Boolean", "String", "Enumeration", "LinearTransformation",
                           "BooleanMappingTransformation", "Annotation")] + \
    [(SSV_NS, t) for t in ("ParameterSet", "Parameters", "Parameter", "Real", "Integer", "Boolean", "String")]


def element(ns, tag, attrs=None, children=()):
    e = ET.Element(f"{{{ns}}}{tag}", {k: v for k, v in (attrs or {}).items() if v is not None})
    e.extend(children)
    return e


def maybe(strategy):
    """``strategy``, or (one time in four) None: the attribute or element is missing."""
    return st.one_of(strategy, strategy, strategy, st.none())


@st.composite
def ssv_parameter(draw):
    kids = [element(SSV_NS, draw(VALUE_TAGS), {"value": draw(maybe(VALUES))})
            for _ in range(draw(st.sampled_from([1, 1, 1, 0, 2])))]
    return element(SSV_NS, "Parameter", {"name": draw(maybe(NAMES))}, kids)


@st.composite
def parameter_set(draw):
    params = draw(st.lists(ssv_parameter(), max_size=6))
    if draw(st.booleans()):
        params = [element(SSV_NS, "Parameters", {}, params)]
    tag = draw(st.sampled_from(["ParameterSet"] * 5 + ["Parameters", "SystemStructureDescription"]))
    return element(SSV_NS, tag, {"version": "1.0", "name": draw(maybe(NAMES))}, params)


def _serialise(root):
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root)


@st.composite
def edited(draw, base, fragments):
    """The XML document ``base`` (bytes) with up to five random edits of its tree: an attribute set to a
    hostile value, an element deleted, duplicated, retagged, or a generated ``fragments`` element inserted."""
    root = ET.fromstring(base)
    for _ in range(draw(st.integers(0, 5))):
        parents = {child: parent for parent in root.iter() for child in parent}
        e = draw(st.sampled_from(list(root.iter())))
        op = draw(st.sampled_from(["attr"] * 5 + ["delete", "dup", "tag", "insert"]))
        if op == "attr":
            name = draw(st.sampled_from(sorted(e.attrib) + ATTRIBUTES))
            e.set(name, draw(VALUES))
        elif op in ("delete", "dup") and e in parents:
            parent = parents[e]
            if op == "delete":
                parent.remove(e)
            else:
                parent.insert(list(parent).index(e), copy.deepcopy(e))
        elif op == "tag":
            ns, tag = draw(st.sampled_from(TAGS))
            e.tag = f"{{{ns}}}{tag}"
        elif op == "insert":
            e.append(draw(fragments))
    return _serialise(root)


BYTE_DAMAGE = ("truncate", "flip", "garbage", "binary")


def damaged(draw, data, how, garbage, binary):
    """``data`` damaged as ``how`` (one of BYTE_DAMAGE) says: cut short, one byte flipped, ``garbage``
    (min, max) random bytes appended, or replaced by at most ``binary`` random bytes."""
    if how == "truncate" and data:
        return data[:draw(st.integers(0, len(data) - 1))]
    if how == "flip" and data:
        i = draw(st.integers(0, len(data) - 1))
        return data[:i] + bytes([data[i] ^ draw(st.integers(1, 255))]) + data[i + 1:]
    if how == "garbage":
        return data + draw(st.binary(min_size=garbage[0], max_size=garbage[1]))
    if how == "binary":
        return draw(st.binary(max_size=binary))
    return data


@st.composite
def mutated(draw, documents):
    """A document's bytes, unchanged or broken in one of the ways files from elsewhere are broken."""
    data = draw(documents)
    how = draw(st.sampled_from(["as is"] * 12 + ["truncate", "flip", "utf-16", "doctype", "doctype-utf16",
                                                 "garbage", "binary", "empty", "bom", "insert"]))
    if how in BYTE_DAMAGE:
        return damaged(draw, data, how, garbage=(0, 40), binary=200)
    if how == "utf-16":
        return data.decode().replace('encoding="UTF-8"', 'encoding="UTF-16"').encode("utf-16")
    if how in ("doctype", "doctype-utf16"):
        text = data.decode().replace("?>\n", '?>\n<!DOCTYPE r [<!ENTITY e "&#60;boom/&#62;">]>\n', 1)
        return text.encode() if how == "doctype" else text.replace('encoding="UTF-8"', 'encoding="UTF-16"') \
            .encode("utf-16")
    if how == "empty":
        return b""
    if how == "bom":
        return b"\xef\xbb\xbf" + data
    if how == "insert" and data:
        i = draw(st.integers(0, len(data)))
        return data[:i] + draw(st.sampled_from([b"<", b"&", b"&e;", b"\0", b"]]>", b"<!--", b"\xff\xfe"])) + data[i:]
    return data


PAPER_SSV = (SSP_DIR / "paper.ssv").read_bytes()
SSV_DOCUMENTS = mutated(edited(PAPER_SSV, ssv_parameter()) | edited(PAPER_SSV, ssv_parameter())
                        | parameter_set().map(_serialise))


@st.composite
def binding(draw):
    attrs = {"source": draw(maybe(SOURCES)), "prefix": draw(maybe(st.sampled_from(["", "Plant.", "X", "."]))),
             "type": draw(maybe(st.sampled_from(["application/x-ssp-parameter-set", "text/plain"])))}
    kids = []
    if draw(st.booleans()):
        kids.append(element(SSD_NS, "ParameterValues", {}, [draw(parameter_set())] if draw(st.booleans()) else []))
    if draw(st.integers(0, 9)) == 0:
        kids.append(element(SSD_NS, "ParameterMapping"))
    return element(SSD_NS, "ParameterBinding", attrs, kids)


def bindings(draw):
    return element(SSD_NS, "ParameterBindings", {}, draw(st.lists(binding(), max_size=2)))


@st.composite
def connector(draw):
    typed = [element(SSC_NS, draw(VALUE_TAGS), {"unit": draw(maybe(st.sampled_from(["m", "N", "rad", ""])))})
             for _ in range(draw(st.sampled_from([1, 1, 0, 2])))]
    return element(SSD_NS, "Connector", {"name": draw(maybe(NAMES)), "kind": draw(maybe(KINDS))}, typed)


@st.composite
def component(draw):
    kids = [element(SSD_NS, "Connectors", {}, draw(st.lists(connector(), max_size=4)))]
    if draw(st.booleans()):
        kids.insert(0, bindings(draw))
    tag = draw(st.sampled_from(["Component"] * 6 + ["System", "SignalDictionaryReference"]))
    attrs = {"name": draw(maybe(NAMES)), "source": draw(maybe(SOURCES)),
             "type": draw(maybe(st.sampled_from(["application/x-fmu-sharedlibrary", "application/x-ssp-package"]))),
             "implementation": draw(maybe(st.sampled_from(["CoSimulation", "ModelExchange", "any"])))}
    return element(SSD_NS, tag, attrs, kids)


@st.composite
def connection(draw):
    attrs = {a: draw(maybe(NAMES)) for a in ("startElement", "startConnector", "endElement", "endConnector")}
    kids = []
    which = draw(st.sampled_from([None, None, "LinearTransformation", "BooleanMappingTransformation"]))
    if which:
        kids.append(element(SSC_NS, which, {"factor": draw(maybe(NUMBERS)), "offset": draw(maybe(NUMBERS))}))
    return element(SSD_NS, "Connection", attrs, kids)


@st.composite
def ssd_document(draw):
    sys_kids = []
    if draw(st.booleans()):
        sys_kids.append(bindings(draw))
    sys_kids.append(element(SSD_NS, "Elements", {}, draw(st.lists(component(), max_size=4))))
    sys_kids.append(element(SSD_NS, "Connections", {}, draw(st.lists(connection(), max_size=4))))
    if draw(st.integers(0, 5)) == 0:
        sys_kids.append(element(SSD_NS, draw(st.sampled_from(["Connectors", "SignalDictionaries"])), {},
                                [element(SSD_NS, "Connector", {"name": "u", "kind": "input"})]))
    if draw(st.booleans()):
        master = element(COMANIP_NS, "Master", {"order": draw(maybe(st.sampled_from(
            ["Human Controller Plant", "Plant", "Plant Plant", "", "Ghost"]))), "scheme": draw(maybe(st.sampled_from(
                ["gauss-seidel", "jacobi", "newton"]))), "stepSize": draw(maybe(NUMBERS))})
        ann = element(SSC_NS, "Annotation", {"type": "org.comanip.master"}, [master])
        sys_kids.append(element(SSD_NS, "Annotations", {}, [ann]))
    root_kids = [element(SSD_NS, "System", {"name": draw(maybe(NAMES))}, sys_kids)]
    if draw(st.booleans()):
        units = [element(SSC_NS, "Unit", {"name": draw(maybe(NAMES))},
                         [element(SSC_NS, "BaseUnit", {"m": draw(maybe(NUMBERS))})]) for _ in range(2)]
        root_kids.append(element(SSD_NS, "Units", {}, units))
    if draw(st.booleans()):
        fixed = element(OSP_NS, "FixedStepAlgorithm", {"baseStepSize": draw(maybe(NUMBERS))})
        ann = element(SSC_NS, "Annotation", {"type": "com.opensimulationplatform"},
                      [element(OSP_NS, "Algorithm", {}, [fixed])])
        root_kids.append(element(SSD_NS, "DefaultExperiment", {"startTime": draw(maybe(NUMBERS)),
                                                               "stopTime": draw(maybe(NUMBERS))},
                                 [element(SSD_NS, "Annotations", {}, [ann])]))
    tag = draw(st.sampled_from(["SystemStructureDescription"] * 8 + ["System"]))
    return element(SSD_NS, tag, {"version": "1.0", "name": draw(maybe(NAMES))}, root_kids)


REPO_SSD = (SSP_DIR / "comanip.ssd").read_bytes()
FRAGMENTS = st.one_of(component(), binding(), connection(), connector(), ssv_parameter())
# mostly the repository's SSD edited (deep paths: types, sources, experiment), sometimes one from scratch
SSD_DOCUMENTS = mutated(st.one_of(edited(REPO_SSD, FRAGMENTS), edited(REPO_SSD, FRAGMENTS),
                                  edited(REPO_SSD, FRAGMENTS), ssd_document().map(_serialise)))


def _side_files(folder):
    """What sources in the fuzzed documents may name: good and bad parameter sets, a FIFO, folders."""
    (folder / "bad.ssv").write_bytes(b"<ssv:ParameterSet")
    (folder / "dir.ssv").mkdir(exist_ok=True)
    (folder / "dir.fmu").mkdir(exist_ok=True)
    (folder / "resources").mkdir(exist_ok=True)
    (folder / "resources" / "paper.ssv").write_bytes(PAPER_SSV)
    fifo = folder / "fifo.ssv"
    if not fifo.exists():
        os.mkfifo(fifo)  # nobody writes to it: reading it would block forever


# ------------------------------------------------------------------ the properties


@pytest.mark.slow  # 1,000 generated inputs
@FUZZ
@given(data=SSV_DOCUMENTS)
def test_ssv_reader_returns_values_or_one_ssv_error(tmp_path, data):
    path = tmp_path / "fuzz.ssv"
    path.write_bytes(data)
    try:
        values = read_ssv(path)
    except SSVError as exc:
        one_line(str(exc))
        assert str(path) in str(exc)
        event(f"SSVError: {_gist(exc, path)}")
        return
    event("read")
    for name, value in values.items():
        assert isinstance(name, str) and name
        assert type(value) in (float, int, bool, str)


@pytest.mark.slow  # 1,000 generated inputs
@FUZZ
@given(data=SSD_DOCUMENTS, ssv=st.one_of(st.just(PAPER_SSV), SSV_DOCUMENTS))
def test_ssd_reader_returns_a_system_or_one_ssp_error(tmp_path, private_tmp, data, ssv):
    folder = tmp_path / "sys"
    folder.mkdir(exist_ok=True)
    _side_files(folder)
    (folder / "paper.ssv").write_bytes(ssv)  # what the repository's SSD binds, as drawn
    path = folder / "fuzz.ssd"
    path.write_bytes(data)
    try:
        system = read_ssd(path)
    except SSPError as exc:
        one_line(str(exc))
        assert str(folder) in str(exc) or "fuzz.ssd" in str(exc), str(exc)
        event(f"SSPError: {_gist(exc, folder)}")
        return
    event(f"read: {len(system.components)} components, {len(system.parameters)} parameters")
    assert isinstance(system, System)
    for key, value in system.parameters.items():
        assert type(value) in (float, int, bool, str), (key, value)
    if system.stop_time is not None:
        assert system.stop_time > system.start_time
    if system.step_size is not None:
        assert system.step_size > 0


FAKE_FMU = io.BytesIO()
with zipfile.ZipFile(FAKE_FMU, "w") as _z:
    _z.writestr("modelDescription.xml", "<fmiModelDescription/>")
FAKE_FMU = FAKE_FMU.getvalue()
ARCHIVE_SSD = REPO_SSD.replace(b'source="paper.ssv"', b'source="resources/paper.ssv"')
ARCHIVE_ENTRIES = {"SystemStructure.ssd": ARCHIVE_SSD, "resources/paper.ssv": PAPER_SSV,
                   **{f"resources/Comanip{n}.fmu": FAKE_FMU for n in ("Plant", "Human", "Controller")}}
ENTRY_NAMES = st.sampled_from(["SystemStructure.ssd", "other.ssd", "resources/paper.ssv", "resources/ComanipPlant.fmu",
                               "resources/ComanipHuman.fmu", "resources/ComanipController.fmu", "resources/",
                               "resources/x/", "../evil.txt", "a/../../evil.txt", "/tmp/comanip-fuzz-evil",
                               "\\abs", "C:/x", "C:\\x", "SystemStructure.ssd/x", "x" * 300, "a/" * 40 + "b",
                               "./SystemStructure.ssd", "resources//paper.ssv", "r\u00e9sum\u00e9.ssv", ""]) \
    | st.text(max_size=15)
MODES = st.sampled_from([0o100644, 0o040755, 0o120777, 0o010644, 0o020644, 0o060644, 0o140644])
CONTENTS = st.sampled_from([ARCHIVE_SSD, FAKE_FMU, PAPER_SSV, b"", b"not a zip", b"/etc/passwd"]) \
    | SSV_DOCUMENTS | st.binary(max_size=100)


@st.composite
def archive_bytes(draw):
    """A small archive (the repository's SSD, its parameter set, stand-ins for the FMUs), its SSD and SSV
    perhaps edited, with up to four hostile changes to its entries, and perhaps broken as a file."""
    entries = [[name, data, None] for name, data in ARCHIVE_ENTRIES.items()]
    if draw(st.booleans()):
        entries[0][1] = draw(mutated(edited(ARCHIVE_SSD, FRAGMENTS)))
    if draw(st.integers(0, 3)) == 0:
        entries[1][1] = draw(SSV_DOCUMENTS)
    for _ in range(draw(st.integers(0, 4))):
        op = draw(st.sampled_from(["add", "add", "drop", "mode", "rename", "twice"]))
        if op == "add" or not entries:
            entries.append([draw(ENTRY_NAMES), draw(CONTENTS), draw(st.none() | MODES)])
            continue
        i = draw(st.integers(0, len(entries) - 1))
        if op == "drop":
            del entries[i]
        elif op == "mode":
            entries[i][2] = draw(MODES)
        elif op == "rename":
            entries[i][0] = draw(ENTRY_NAMES)
        else:
            entries.append(list(entries[i]))
    buf = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # zipfile warns of duplicate names: they are part of the test
        with zipfile.ZipFile(buf, "w") as z:
            for name, data, mode in entries:
                info = zipfile.ZipInfo("placeholder")
                info.filename = name  # as is: ZipInfo would clean a name, a hostile archive does not
                if mode is not None:
                    info.create_system = 3
                    info.external_attr = mode << 16
                info.compress_type = draw(st.sampled_from([zipfile.ZIP_DEFLATED, zipfile.ZIP_STORED]))
                if draw(st.integers(0, 19)) == 0:
                    info.flag_bits |= 0x1  # says "encrypted"
                try:
                    z.writestr(info, data)
                except (ValueError, OSError, zipfile.BadZipFile, UnicodeError):  # what zipfile refuses to write
                    continue
    data = buf.getvalue()
    how = draw(st.sampled_from(["as is"] * 12 + list(BYTE_DAMAGE)))
    return damaged(draw, data, how, garbage=(1, 60), binary=300) if how in BYTE_DAMAGE else data


@pytest.mark.slow  # 1,000 generated inputs
@FUZZ
@given(data=archive_bytes())
def test_archive_reader_yields_a_system_or_one_ssp_error(tmp_path, private_tmp, data):
    path = tmp_path / "fuzz.ssp"
    path.write_bytes(data)
    try:
        with open_ssp(path) as system:
            event(f"opened: {len(system.components)} components")
            assert isinstance(system, System)
            for comp in system.components.values():  # self-contained: every FMU inside the extraction folder
                fmu = (Path(system.base_dir) / comp.source).resolve()
                assert Path(private_tmp).resolve() in fmu.parents and fmu.is_file()
    except SSPError as exc:
        one_line(str(exc))
        assert str(path) in str(exc), str(exc)
        event(f"SSPError: {_gist(exc, path)}")
    assert list(private_tmp.iterdir()) == []  # no temporary folder left
    assert not Path("/tmp/comanip-fuzz-evil").exists() and not (tmp_path.parent / "evil.txt").exists()


SYSTEMS = {"comanip": read_ssd(SSP_DIR / "comanip.ssd"), "hil": read_ssd(SSP_DIR / "comanip-hil.ssd")}
PARAMETERS = sorted({f"{c.name}.{n}" for s in SYSTEMS.values() for c in s.components.values() for n in c.connectors})
ASSIGNMENTS = st.one_of(
    st.text(max_size=40),
    st.tuples(st.sampled_from(PARAMETERS) | NAMES, st.sampled_from(["=", "", "==", " = "]),
              VALUES | st.text(max_size=8)).map("".join),
)


@FUZZ  # 1,000 inputs in about a second: in the default run too
@given(text=ASSIGNMENTS, which=st.sampled_from(sorted(SYSTEMS)))
def test_set_parser_returns_an_assignment_or_one_user_error(text, which):
    system = SYSTEMS[which]
    try:
        key, value = parse_assignment(text, system)
    except UserError as exc:
        one_line(str(exc).replace(repr(text), "TEXT").replace(text, "TEXT"))  # the message quotes the argument
        assert "--set" in str(exc)
        return
    comp, _, name = key.partition(".")
    assert comp in system.components and name
    assert type(value) in (float, int, bool, str)
    try:  # what parse_assignment lets through, the connector type check decides (system.parameters)
        check_types(system, {key: value}, "--set")
    except ParameterTypeError as exc:
        one_line(str(exc).replace(repr(value), "VALUE"))
        assert key in str(exc)


def test_the_fuzzers_see_the_hostile_files_they_mean_to(tmp_path):
    """The side files are what the documents' sources name: a FIFO that would block, folders, a bad SSV."""
    _side_files(tmp_path)
    assert stat.S_ISFIFO(os.stat(tmp_path / "fifo.ssv").st_mode)
    with pytest.raises(SSVError, match="a FIFO, not a regular file"):
        read_ssv(tmp_path / "fifo.ssv")
    with pytest.raises(SSVError, match="a folder, not a regular file"):
        read_ssv(tmp_path / "dir.ssv")
    assert read_ssv(tmp_path / "resources" / "paper.ssv")["Controller.K_0"] == 1e5
