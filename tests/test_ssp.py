"""SSP exchange: pack/validate/run, unpack/repack, foreign SSDs, unsupported features, a malformed gallery."""

import os
import re
import shutil
import subprocess
import sys
import tempfile
import textwrap
import zipfile
from pathlib import Path

import numpy as np
import pytest
from comanip.orchestrator import SSP_DIR
from comanip.orchestrator.cosim.master import CoSimulation, MasterOptions, SimulationError
from comanip.orchestrator.system.archive import TEMP_PREFIX, open_ssp, pack, repack, unpack, validate
from comanip.orchestrator.system.comanip import write_ssp_folder
from comanip.orchestrator.system.ssd import SSPError, read_ssd, ssd_text

COMANIP = [sys.executable, "-m", "comanip"]


def leftovers():
    return sorted(p.name for p in Path(tempfile.gettempdir()).glob(TEMP_PREFIX + "*"))


@pytest.fixture(autouse=True)
def private_tempdir(tmp_path_factory, monkeypatch):
    """This module's temporary folders, and those of the comanip processes it starts, in a folder of its own.

    ``leftovers()`` must see only this test's: another suite running at the same time on the
    machine creates and removes comanip_ssp_* folders in the shared /tmp.
    """
    folder = tmp_path_factory.mktemp("tempdir")
    monkeypatch.setenv("TMPDIR", str(folder))
    monkeypatch.setattr(tempfile, "tempdir", str(folder))


@pytest.fixture(scope="module")
def archive(fmus, tmp_path_factory):
    return pack(tmp_path_factory.mktemp("ssp") / "comanip.ssp")


def run(system, stop=0.05, **kw):
    with CoSimulation(system, MasterOptions(stop_time=stop, **kw)) as sim:
        return sim.run()


def test_committed_ssp_folder_is_what_the_generator_writes(fmus, tmp_path):
    write_ssp_folder(tmp_path, fmus)
    for path in sorted(tmp_path.iterdir()):
        assert path.read_text() == (SSP_DIR / path.name).read_text(), f"ssp/{path.name} is stale: " \
            "run python -m comanip.orchestrator.system"


def test_repository_ssd_is_valid(fmus):
    assert validate(SSP_DIR / "comanip.ssd") == []


def test_pack_validate_run_round_trip(archive, fmus):
    before = leftovers()
    assert validate(archive) == []
    with zipfile.ZipFile(archive) as z:
        names = set(z.namelist())
    assert {"SystemStructure.ssd", "resources/ComanipPlant.fmu", "resources/paper.ssv"} <= names
    with open_ssp(archive) as system:
        packed = run(system)
    plain = run(read_ssd(SSP_DIR / "comanip.ssd"))
    assert packed.names == plain.names and np.array_equal(packed.data, plain.data)
    assert leftovers() == before


def test_unpack_repack_gives_an_equivalent_system(archive, tmp_path):
    folder = unpack(archive, tmp_path / "unpacked")
    again = repack(folder, tmp_path / "again.ssp")
    assert validate(again) == []
    with open_ssp(archive) as a, open_ssp(again) as b:
        assert list(a.components) == list(b.components)
        for name in a.components:
            assert a.components[name].connectors == b.components[name].connectors
            assert a.components[name].source == b.components[name].source
        assert a.connections == b.connections
        assert a.parameters == b.parameters
        assert (a.step_size, a.stop_time, a.order) == (b.step_size, b.stop_time, b.order)


def test_cli_pack_and_validate(fmus, tmp_path):
    out = subprocess.run([*COMANIP, "ssp", "pack", "--out", str(tmp_path / "c.ssp")], capture_output=True, text=True)
    assert out.returncode == 0 and "validation: ok" in out.stdout, out.stderr
    out = subprocess.run([*COMANIP, "ssp", "validate", str(tmp_path / "c.ssp")], capture_output=True, text=True)
    assert out.returncode == 0 and "valid" in out.stdout


# ------------------------------------------------------------ foreign-style SSDs


def _system_variant(tmp_path, edit, name="variant.ssd"):
    """The repository SSD with ``edit(text) -> text`` applied, FMUs and SSVs beside it."""
    res = tmp_path / "resources"
    res.mkdir(exist_ok=True)
    from comanip.orchestrator.fmu_build import fmu_paths

    for ident, path in fmu_paths().items():
        shutil.copy2(path, res / f"{ident}.fmu")
    for ssv in SSP_DIR.glob("*.ssv"):
        shutil.copy2(ssv, tmp_path / ssv.name)
    text = edit((SSP_DIR / "comanip.ssd").read_text())
    (tmp_path / name).write_text(text)
    return tmp_path / name


def test_components_in_any_order_and_inline_component_binding(fmus, tmp_path):
    system = read_ssd(SSP_DIR / "comanip.ssd")
    system.components = dict(reversed(list(system.components.items())))
    # bind one parameter inline on the system after the SSV: Phi = 1
    text = ssd_text(system, parameter_sources=["paper.ssv"], inline_parameters={"Controller.Phi": 1.0})
    for ssv in SSP_DIR.glob("*.ssv"):
        shutil.copy2(ssv, tmp_path / ssv.name)
    (tmp_path / "resources").mkdir()
    for ident, path in fmus.items():
        shutil.copy2(path, tmp_path / "resources" / f"{ident}.fmu")
    (tmp_path / "reordered.ssd").write_text(text)
    assert validate(tmp_path / "reordered.ssd") == []
    reordered = read_ssd(tmp_path / "reordered.ssd")
    assert list(reordered.components) == ["Controller", "Human", "Plant"]
    assert reordered.parameters["Controller.Phi"] == 1.0
    r = run(reordered, stop=0.03)
    amp = r["Controller.phase"] == 1
    assert np.allclose(r["Controller.F_R_x"][amp], 3.0 * r["Controller.F_hat_x"][amp])  # Psi(Phi = 1) = 3


def test_linear_transformation_on_a_connection(fmus, tmp_path):
    identity = _system_variant(tmp_path, lambda t: t.replace(
        'endElement="Controller" endConnector="q1" />',
        'endElement="Controller" endConnector="q1">\n      <ssc:LinearTransformation factor="1.0" offset="0.0" />\n'
        '    </ssd:Connection>'), "identity.ssd")
    shifted = _system_variant(tmp_path, lambda t: t.replace(
        'endElement="Controller" endConnector="q1" />',
        'endElement="Controller" endConnector="q1">\n      <ssc:LinearTransformation factor="1.0" offset="0.01" />\n'
        '    </ssd:Connection>'), "shifted.ssd")
    base = run(read_ssd(SSP_DIR / "comanip.ssd"), stop=0.02)
    same = run(read_ssd(identity), stop=0.02)
    moved = run(read_ssd(shifted), stop=0.02)
    assert read_ssd(shifted).connections[2].offset == 0.01
    assert np.array_equal(base.data, same.data)
    assert not np.array_equal(base["Controller.tau1"], moved["Controller.tau1"])


COUNTER = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Integer, Boolean, Real, Fmi2Initial, Fmi2Variability


class CountingSource(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.n = 0
        self.odd = False
        d = Fmi2Variability.discrete
        self.register_variable(Integer("n", causality=Fmi2Causality.output, variability=d, initial=Fmi2Initial.exact))
        self.register_variable(Boolean("odd", causality=Fmi2Causality.output, variability=d,
                                       initial=Fmi2Initial.exact))

    def do_step(self, t, h):
        self.n += 1
        self.odd = bool(self.n % 2)
        return True
'''

SINK = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Integer, Boolean, Real, Fmi2Initial, Fmi2Variability


class CountingSink(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.k = 0
        self.flag = False
        self.y = 0.0
        d = Fmi2Variability.discrete
        self.register_variable(Integer("k", causality=Fmi2Causality.input, variability=d))
        self.register_variable(Boolean("flag", causality=Fmi2Causality.input, variability=d))
        self.register_variable(Real("y", causality=Fmi2Causality.output, initial=Fmi2Initial.exact))

    def do_step(self, t, h):
        self.y = self.k + (0.5 if self.flag else 0.0)
        return True
'''


def test_integer_and_boolean_connections(tmp_path):
    from pythonfmu.builder import FmuBuilder

    res = tmp_path / "resources"
    res.mkdir()
    for script, text in (("ssp_test_counting_source.py", COUNTER), ("ssp_test_counting_sink.py", SINK)):
        (tmp_path / script).write_text(text)
        subprocess.run([sys.executable, "-c", "import sys; from pythonfmu.builder import FmuBuilder; "
                        "FmuBuilder.build_FMU(sys.argv[1], dest=sys.argv[2])", str(tmp_path / script), str(res)],
                       check=True, capture_output=True)
    assert FmuBuilder  # the builder is importable here too
    ssd = textwrap.dedent('''\
        <?xml version="1.0" encoding="UTF-8"?>
        <ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
            xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0" name="counting">
          <ssd:System name="counting">
            <ssd:Elements>
              <ssd:Component name="Sink" source="resources/CountingSink.fmu" />
              <ssd:Component name="Source" source="resources/CountingSource.fmu" />
            </ssd:Elements>
            <ssd:Connections>
              <ssd:Connection startElement="Source" startConnector="n" endElement="Sink" endConnector="k" />
              <ssd:Connection startElement="Source" startConnector="odd" endElement="Sink" endConnector="flag" />
            </ssd:Connections>
          </ssd:System>
          <ssd:DefaultExperiment startTime="0" stopTime="0.5" />
        </ssd:SystemStructureDescription>
        ''')
    (tmp_path / "counting.ssd").write_text(ssd)
    system = read_ssd(tmp_path / "counting.ssd")
    r = run(system, stop=0.5, step_size=0.1, scheme="jacobi")
    # Jacobi: the sink sees the source's outputs of the previous communication point
    assert list(r["Source.n"]) == [0, 1, 2, 3, 4, 5]
    assert list(r["Sink.y"]) == [0.0, 0.0, 1.5, 2.0, 3.5, 4.0]


@pytest.mark.parametrize("fragment, words", [
    ('<ssd:SignalDictionaries><ssd:SignalDictionary name="d" /></ssd:SignalDictionaries>', "signal dictionaries"),
    ('<ssd:Connectors><ssd:Connector name="u" kind="input"><ssc:Real /></ssd:Connector></ssd:Connectors>',
     "system-level connectors"),
])
def test_unsupported_features_are_named(tmp_path, fragment, words):
    anchor = "<ssd:ParameterBindings>"
    path = _system_variant(tmp_path, lambda t: t.replace(anchor, fragment + anchor))
    with pytest.raises(SSPError, match=words):
        read_ssd(path)


@pytest.mark.parametrize("old, new, words", [
    ('<ssd:Component name="Human"', '<ssd:System name="Nested" /><ssd:Component name="Human"',
     "element kind 'System' is not supported"),
    ('<ssd:ParameterBinding source="paper.ssv" />',
     '<ssd:ParameterBinding source="paper.ssv"><ssd:ParameterMapping /></ssd:ParameterBinding>',
     "ParameterMapping is not supported"),
    ('endElement="Human" endConnector="x" />',
     'endElement="Human" endConnector="x"><ssc:BooleanMappingTransformation /></ssd:Connection>',
     "BooleanMappingTransformation is not supported"),
])
def test_more_unsupported_features(tmp_path, old, new, words):
    path = _system_variant(tmp_path, lambda t: t.replace(old, new, 1))
    with pytest.raises(SSPError, match=words):
        read_ssd(path)


# ------------------------------------------------------------ malformed gallery


def _archive_with(tmp_path, entries, base=None):
    """An .ssp whose entries are the packed archive's (or none) plus ``entries`` ({name: bytes or ZipInfo})."""
    out = tmp_path / "bad.ssp"
    with zipfile.ZipFile(out, "w") as z:
        if base is not None:
            with zipfile.ZipFile(base) as src:
                for info in src.infolist():
                    if info.filename not in entries:
                        z.writestr(info, src.read(info.filename))
        for name, data in entries.items():
            z.writestr(name, data)
    return out


def _ssd_of(archive):
    with zipfile.ZipFile(archive) as z:
        return z.read("SystemStructure.ssd").decode()


BILLION_LAUGHS = ('<?xml version="1.0"?>\n<!DOCTYPE lolz [<!ENTITY lol "lol"><!ENTITY lol2 "&lol;&lol;&lol;&lol;">]>\n'
                  '<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"'
                  ' version="1.0" name="&lol2;"><ssd:System name="s" /></ssd:SystemStructureDescription>')


def _gallery(archive):
    ssd = _ssd_of(archive)
    return {
        "broken XML": ({"SystemStructure.ssd": ssd[: len(ssd) // 2]}, "malformed XML"),
        "unknown element": ({"SystemStructure.ssd": ssd.replace('startElement="Human"', 'startElement="Ghost"', 1)},
                            "no component 'Ghost'"),
        "missing FMU": ({"SystemStructure.ssd": ssd.replace("resources/ComanipHuman.fmu", "resources/Nobody.fmu")},
                        "FMU 'resources/Nobody.fmu' not found"),
        "missing connector": ({"SystemStructure.ssd": ssd.replace('endConnector="F_H_x"', 'endConnector="F_Q"', 1)},
                              "has no connector 'F_Q'"),
        "type mismatch": ({"SystemStructure.ssd": ssd.replace(
            '<ssd:Connector name="tau1" kind="input">\n            <ssc:Real unit="N.m" />',
            '<ssd:Connector name="tau1" kind="input">\n            <ssc:Integer />', 1)},
            "connector 'tau1' is Integer but the FMU says Real"),
        "unit mismatch": ({"SystemStructure.ssd": ssd.replace(
            'startElement="Plant" startConnector="q1"', 'startElement="Plant" startConnector="x"', 1)},
            "unit mismatch 'm' -> 'rad'"),
        "zip slip": ({"../evil.txt": b"x"}, "would land outside the extraction folder"),
        "absolute path": ({"/tmp/comanip-evil.txt": b"x"}, "is an absolute path"),
        "entity expansion": ({"SystemStructure.ssd": BILLION_LAUGHS}, "DOCTYPE/ENTITY declarations are not allowed"),
    }


CASES = ["broken XML", "unknown element", "missing FMU", "missing connector", "type mismatch", "unit mismatch",
         "zip slip", "absolute path", "entity expansion"]


@pytest.mark.parametrize("case", CASES)
def test_malformed_gallery_validate(archive, tmp_path, case):
    entries, words = _gallery(archive)[case]
    bad = _archive_with(tmp_path, entries, base=archive)
    before = leftovers()
    problems = validate(bad)
    assert any(words in p for p in problems), problems
    assert leftovers() == before
    assert not Path("/tmp/comanip-evil.txt").exists() and not (tmp_path.parent / "evil.txt").exists()


@pytest.mark.parametrize("case", ["broken XML", "zip slip", "absolute path", "entity expansion", "missing FMU",
                                  "unknown element"])
def test_malformed_gallery_run_is_a_clear_error(archive, tmp_path, case):
    entries, words = _gallery(archive)[case]
    bad = _archive_with(tmp_path, entries, base=archive)
    before = leftovers()
    out = subprocess.run([*COMANIP, "run", "--ssp", str(bad), "--stop-time", "0.001", "--mode", "es", "--no-plots",
                          "--out", str(tmp_path / "out")], capture_output=True, text=True)
    assert out.returncode != 0
    assert "Traceback" not in out.stderr and len(out.stderr.strip().splitlines()) == 1, out.stderr
    key = {"missing FMU": "not found"}.get(case, words)
    assert key in out.stderr
    assert leftovers() == before
    assert not (tmp_path / "out" / "es.csv").exists()


def test_symlink_and_oversized_entries(archive, tmp_path, monkeypatch):
    import comanip.orchestrator.system.archive as sa

    link = zipfile.ZipInfo("resources/link")
    link.create_system = 3
    link.external_attr = (0o120777 << 16)
    bad = _archive_with(tmp_path, {link: "/etc/passwd"}, base=archive)
    assert any("symbolic link" in p for p in validate(bad))
    monkeypatch.setattr(sa, "MAX_ENTRY_BYTES", 1000)
    assert any("larger than 1000 bytes" in p for p in validate(archive))


@pytest.mark.parametrize("case", ["unknown element", "missing connector", "unit mismatch"])
def test_master_rejects_what_validate_reports(archive, tmp_path, case):
    entries, words = _gallery(archive)[case]  # the same connection rules (orchestrator.system.rules), same words
    bad = _archive_with(tmp_path, entries, base=archive)
    with open_ssp(bad) as system, pytest.raises(SimulationError, match=re.escape(words)):
        run(system)


# ------------------------------------------------------------ hostile input (issue 12): the API behind the gallery


def test_find_fmu_falls_back_to_build_fmus_for_the_repository_system_only(fmus, tmp_path):
    from comanip.orchestrator.fmu_build import DEFAULT_FMU_DIR, find_fmu

    source = "resources/ComanipHuman.fmu"
    assert find_fmu(SSP_DIR, source, build=False) == DEFAULT_FMU_DIR / "ComanipHuman.fmu"
    assert find_fmu(None, source, build=False) == DEFAULT_FMU_DIR / "ComanipHuman.fmu"  # a System made in code
    assert find_fmu(tmp_path, source, build=False) is None  # any other SSD or archive brings its own
    assert find_fmu(tmp_path, source, build=True) is None  # and nothing is built for it
    (tmp_path / "resources").mkdir()
    shutil.copy2(fmus["ComanipHuman"], tmp_path / source)
    assert find_fmu(tmp_path, source) == tmp_path / source


def test_an_archive_without_an_fmu_is_invalid_and_does_not_open(archive, tmp_path):
    out = tmp_path / "no_human.ssp"
    with zipfile.ZipFile(archive) as src, zipfile.ZipFile(out, "w") as z:
        for name in src.namelist():
            if name != "resources/ComanipHuman.fmu":
                z.writestr(name, src.read(name))
    before = leftovers()
    assert any("FMU 'resources/ComanipHuman.fmu' not found" in p for p in validate(out))
    with pytest.raises(SSPError, match=r"no_human\.ssp: Component 'Human': FMU .* not found in the archive"):
        with open_ssp(out):
            pass
    assert leftovers() == before


@pytest.mark.parametrize("old, new", [
    ('source="resources/ComanipHuman.fmu"', 'source="../../elsewhere/ComanipHuman.fmu"'),
    ('source="resources/ComanipHuman.fmu"', 'source="resources/../../ComanipHuman.fmu"'),
    ('source="resources/ComanipHuman.fmu"', 'source="/abs/ComanipHuman.fmu"'),
    ('source="resources/ComanipHuman.fmu"', 'source="file:../ComanipHuman.fmu"'),
    ('source="resources/paper.ssv"', 'source="../../x.ssv"'),
    ('source="resources/paper.ssv"', 'source="file:../x.ssv"'),
])
def test_archive_sources_must_stay_inside_the_archive(archive, tmp_path, old, new):
    (tmp_path / "x.ssv").write_bytes((SSP_DIR / "paper.ssv").read_bytes())  # the escape would find a file
    bad = _archive_with(tmp_path, {"SystemStructure.ssd": _ssd_of(archive).replace(old, new, 1)}, base=archive)
    problems = validate(bad)
    assert len(problems) == 1 and str(bad) in problems[0], problems
    assert re.search("lies outside the archive|is an absolute path|relative paths inside it", problems[0])
    with pytest.raises(SSPError), open_ssp(bad):
        pass


def test_a_plain_ssd_may_name_files_beside_its_folder(fmus, tmp_path):
    """Outside an archive, ../ is the user's own layout: allowed."""
    (tmp_path / "sets").mkdir()
    (tmp_path / "sys").mkdir()
    shutil.copy2(SSP_DIR / "paper.ssv", tmp_path / "sets" / "paper.ssv")
    path = _system_variant(tmp_path / "sys", lambda t: t.replace('source="paper.ssv"', 'source="../sets/paper.ssv"'))
    assert read_ssd(path).parameter_sources == ["../sets/paper.ssv"]


@pytest.mark.parametrize("old, new, words", [
    ('startTime="0.0" stopTime="10.0"', 'startTime="5.0" stopTime="1.0"', "stopTime: 1.0 is out of range"),
    ('startTime="0.0"', 'startTime="nan"', "startTime: 'nan' is out of range: allowed a finite number"),
    ('stopTime="10.0"', 'stopTime="inf"', "stopTime: 'inf' is out of range"),
    ('baseStepSize="0.0001"', 'baseStepSize="-1"', "-1.0 is out of range: allowed > 0"),
    ('baseStepSize="0.0001"', 'baseStepSize="20"', "allowed > 0 and <= stopTime - startTime = 10.0 s"),
    # comanip's master annotation (OMSimulator's, before it, has a stepSize too)
    ('gauss-seidel" stepSize="0.0001" />', 'gauss-seidel" stepSize="-1" />',
     "comanip:Master@stepSize: -1.0 is out of range: allowed > 0"),
    ('gauss-seidel" stepSize="0.0001" />', 'gauss-seidel" stepSize="0" />',
     "comanip:Master@stepSize: 0.0 is out of range"),
])
def test_an_experiment_that_cannot_run_is_refused_when_read(fmus, tmp_path, old, new, words):
    path = _system_variant(tmp_path, lambda t: t.replace(old, new, 1))
    with pytest.raises(SSPError, match=re.escape(words)):
        read_ssd(path)


@pytest.mark.parametrize("element, words", [
    ('<ssv:Boolean value="true" />', "parameter Plant.l1: a Boolean value (true) for a Real connector"),
    ('<ssv:String value="3" />', "parameter Plant.l1: a String value ('3') for a Real connector"),
])
def test_a_value_of_another_type_names_parameter_and_file(fmus, tmp_path, element, words):
    path = _system_variant(tmp_path, lambda t: t)
    ssv = tmp_path / "paper.ssv"
    ssv.write_text(re.sub(r'(<ssv:Parameter name="Plant.l1">\s*)<ssv:Real value="[^"]*" />', r"\g<1>" + element,
                          ssv.read_text()))
    with pytest.raises(SSPError, match=re.escape(f"{ssv}: {words}")):
        read_ssd(path)


def test_check_types_allows_what_is_exact_and_refuses_the_rest():
    from comanip.orchestrator.system.parameters import ParameterTypeError, check_types

    system = read_ssd(SSP_DIR / "comanip-hil.ssd")  # Real, Integer and String (Controller.host) connectors
    ok = {"Plant.l1": 0.7, "Plant.m1": 3, "Plant.substeps": 4.0, "Controller.port": 47101, "Controller.host": "h",
          "Ghost.x": True, "Plant.nothing": "x"}  # unknown names: left to the other rules
    assert check_types(system, ok, "here") == {**ok, "Plant.substeps": 4}
    for key, value, words in [("Plant.l1", True, "a Boolean value (true) for a Real connector"),
                              ("Plant.l1", "0.7", "a String value ('0.7') for a Real connector"),
                              ("Plant.substeps", 2.5, "the Real 2.5 is not a whole number"),
                              ("Plant.substeps", float("nan"), "the Real nan is not a whole number"),
                              ("Plant.substeps", 3_000_000_000, "3000000000 is out of range"),
                              ("Plant.substeps", False, "a Boolean value (false) for an Integer connector"),
                              ("Controller.host", 1, "an Integer value (1) for a String connector")]:
        with pytest.raises(ParameterTypeError, match=re.escape(f"where: parameter {key}: {words}")):
            check_types(system, {key: value}, "where")
    fmu_types = {"Plant.undeclared": "Boolean"}  # a connector the SSD leaves to the FMU: its variable's type
    assert check_types(system, {"Plant.undeclared": True}, "w", types=fmu_types) == {"Plant.undeclared": True}
    with pytest.raises(ParameterTypeError, match="a Real value"):
        check_types(system, {"Plant.undeclared": 1.0}, "w", types=fmu_types)


def test_validate_refuses_what_is_not_a_regular_file_before_reading(tmp_path):
    os.mkfifo(tmp_path / "pipe.ssd")  # nobody writes: reading would block forever
    for path, words in [("/dev/zero", "a device, not a regular file"), (tmp_path / "pipe.ssd", "a FIFO"),
                        (tmp_path, "a folder"), (tmp_path / "none.ssp", "no such file")]:
        with pytest.raises(SSPError, match=re.escape(words)):
            validate(path)
        with pytest.raises(SSPError, match=re.escape(words)):
            with open_ssp(path):
                pass


def test_xml_declarations_are_refused_in_any_encoding():
    from comanip.orchestrator.system.xmlsafe import UnsafeXML, parse_xml_bytes

    doctype = '<?xml version="1.0" encoding="UTF-16"?><!DOCTYPE a [<!ENTITY x "boom">]><a b="&x;"/>'
    for data, words in [(doctype.encode("utf-16"), "DOCTYPE/ENTITY"),
                        (b'<?xml version="1.0" encoding="shift_jis"?><a/>', "malformed XML"),
                        (b'<?xml version="1.0" encoding="no-such"?><a/>', "malformed XML")]:
        with pytest.raises(UnsafeXML, match=words):
            parse_xml_bytes(data, "w")
    assert parse_xml_bytes('<a b="1"/>'.encode("utf-16"), "w").get("b") == "1"


def test_repack_takes_regular_files_only_and_never_its_own_output(archive, tmp_path):
    folder = unpack(archive, tmp_path / "u")
    with pytest.raises(SSPError, match="lies inside the folder being packed"):
        repack(folder, folder / "self.ssp")
    with pytest.raises(SSPError, match="lies inside the folder being packed"):
        repack(folder, folder / "resources" / "self.ssp")
    assert not list(folder.rglob("self.ssp*"))
    os.symlink("/etc/passwd", folder / "resources" / "passwd.ssv")
    with pytest.raises(SSPError, match="passwd.ssv: a symbolic link"):
        repack(folder, tmp_path / "out.ssp")
    (folder / "resources" / "passwd.ssv").unlink()
    os.mkfifo(folder / "pipe")
    with pytest.raises(SSPError, match="pipe: a FIFO"):
        repack(folder, tmp_path / "out.ssp")
    (folder / "pipe").unlink()
    assert not (tmp_path / "out.ssp").exists() and not list(tmp_path.glob("out.ssp.tmp-*"))
    assert validate(repack(folder, tmp_path / "out.ssp")) == []


def test_unpack_refuses_bad_destinations_and_cleans_up(archive, tmp_path):
    (tmp_path / "file").write_text("mine")
    with pytest.raises(SSPError, match="exists and is not a folder"):
        unpack(archive, tmp_path / "file")
    with pytest.raises(SSPError, match="cannot create the folder"):
        unpack(archive, tmp_path / "file" / "below")
    assert (tmp_path / "file").read_text() == "mine"
    empty = tmp_path / "empty"
    empty.mkdir()
    bad = _archive_with(tmp_path, {"../evil.txt": b"x"}, base=archive)
    with pytest.raises(SSPError, match="would land outside"):
        unpack(bad, empty)
    assert empty.is_dir() and list(empty.iterdir()) == []  # the user's folder stays, empty
    with pytest.raises(SSPError, match="would land outside"):
        unpack(bad, tmp_path / "new")
    assert not (tmp_path / "new").exists() and not (tmp_path / "evil.txt").exists()


def test_an_archive_message_names_the_archive_not_the_temporary_folder(archive, tmp_path):
    bad = _archive_with(tmp_path, {"SystemStructure.ssd": _ssd_of(archive).replace(
        'startTime="0.0"', 'startTime="nan"')}, base=archive)
    with pytest.raises(SSPError) as info, open_ssp(bad):
        pass
    assert str(info.value).startswith(f"{bad}!/SystemStructure.ssd: DefaultExperiment@startTime")
    assert TEMP_PREFIX not in str(info.value)


def _validate_cli(path):
    return subprocess.run([sys.executable, "-m", "comanip", "ssp", "validate", str(path)], capture_output=True,
                          text=True, timeout=300)


def test_validate_shows_a_bidirectional_override_escaped(archive, tmp_path):
    """issue 24, item 13: U+202E (right-to-left override) printed raw turns the rest of the line around."""
    ssd = _ssd_of(archive).replace('name="Human"', 'name="Hu\u202eman"', 1).replace(
        '<ssd:Connector name="x" kind="input">', '<ssd:Connector name="x\u202e" kind="input">', 1)
    out = _validate_cli(_archive_with(tmp_path, {"SystemStructure.ssd": ssd}, base=archive))
    assert out.returncode == 1 and out.stderr == "", out.stderr
    assert "\u202e" not in out.stdout and "Hu\\u202eman" in out.stdout, out.stdout


def test_names_that_differ_only_by_normalisation_are_said_to(archive, tmp_path):
    nfc, nfd = "Caf\u00e9", "Cafe\u0301"  # they look the same
    ssd = (_ssd_of(archive).replace('name="Human"', f'name="{nfc}"', 1).replace('Element="Human"', f'Element="{nfd}"')
           .replace('order="Human', f'order="{nfc}'))
    problems = validate(_archive_with(tmp_path, {"SystemStructure.ssd": ssd}, base=archive))
    assert problems and all("only by Unicode normalisation: NFC and NFD" in p for p in problems
                            if "no component 'Caf" in p), problems
    assert any("the component 'Caf\\xe9' differs from 'Cafe\\u0301'" in p for p in problems), problems
