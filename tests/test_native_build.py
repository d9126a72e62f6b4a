"""The native twins' build (orchestrator/native_build.py): the modelDescription, the variable table, the sources,
the binaries of every platform, the FMU.

The native FMU's modelDescription is compared with the pythonfmu FMU's (built by fmu_build, as `comanip build`
does), variable by variable; the generated comanip_variables.h is compiled and read back through ctypes, so the
table the C code sees is checked against the modelDescription, not against itself.
"""

import ctypes
import subprocess
import xml.etree.ElementTree as ET
import zipfile

import pytest
from comanip.orchestrator import native_build
from comanip.orchestrator.fmu_build import DEFAULT_FMU_DIR, FMU_SPECS, build_fmus

from tests.optional import c_compiler

MODELS = native_build.NATIVE_MODELS
CASES = [(name, fmi) for fmi in (2, 3) for name in MODELS]


@pytest.fixture(scope="module")
def pythonfmu_fmus():
    """{fmi: {name: path}} of the pythonfmu FMUs (the FMU cache, built if missing or stale)."""
    return {fmi: {name: path for name, (path, _) in build_fmus(DEFAULT_FMU_DIR, fmi=fmi, names=MODELS).items()}
            for fmi in (2, 3)}


@pytest.fixture(scope="module")
def native_descriptions():
    """{(name, fmi): modelDescription.xml text} of the native twins."""
    return {case: native_build.native_model_description(*case) for case in CASES}


def _root(text):
    return ET.fromstring(text.encode() if isinstance(text, str) else text)


def _pythonfmu_root(path):
    with zipfile.ZipFile(path) as z:
        return _root(z.read("modelDescription.xml"))


def _variables(root, fmi):
    """{name: (attributes of the variable, attributes of its type element or None)} in ModelVariables' order."""
    out = {}
    for element in root.find("ModelVariables"):
        typed = list(element)[0] if fmi == 2 else None
        out[element.get("name")] = (dict(element.attrib), dict(typed.attrib) if typed is not None else None,
                                    typed.tag if typed is not None else element.tag)
    return out


def _structure(root):
    return [(e.tag, dict(e.attrib)) for e in root.find("ModelStructure").iter() if e.tag != "ModelStructure"]


@pytest.mark.parametrize("name,fmi", CASES)
def test_the_native_variables_are_the_pythonfmu_fmus(name, fmi, pythonfmu_fmus, native_descriptions):
    """Names, value references, causality, variability, descriptions (the variable's attributes); type, unit,
    start, min, max (the type's); the output dependencies (ModelStructure); the units: all equal."""
    theirs = _pythonfmu_root(pythonfmu_fmus[fmi][name])
    ours = _root(native_descriptions[name, fmi])
    assert list(_variables(ours, fmi)) == list(_variables(theirs, fmi))
    assert _variables(ours, fmi) == _variables(theirs, fmi)
    assert _structure(ours) == _structure(theirs)
    assert ET.tostring(ours.find("UnitDefinitions")) == ET.tostring(theirs.find("UnitDefinitions"))
    assert ET.tostring(ours.find("LogCategories")) == ET.tostring(theirs.find("LogCategories"))
    assert ours.get("modelName") == theirs.get("modelName") == name
    assert ours.find("CoSimulation").get("modelIdentifier") == name  # FMI 2.0's identifiers stay


@pytest.mark.parametrize("name,fmi", CASES)
def test_the_native_flags_say_what_the_c_code_does(name, fmi, native_descriptions):
    root = _root(native_descriptions[name, fmi])
    cs = root.find("CoSimulation").attrib
    state = "canGetAndSetFMUstate" if fmi == 2 else "canGetAndSetFMUState"
    serialize = "canSerializeFMUstate" if fmi == 2 else "canSerializeFMUState"
    assert cs["needsExecutionTool"] == "false"
    assert cs["canBeInstantiatedOnlyOncePerProcess"] == "false"
    assert cs["canHandleVariableCommunicationStepSize"] == str(FMU_SPECS[name].variable_step).lower()
    assert (cs[state], cs[serialize]) == ("true", "false")
    assert root.get("generationTool").startswith("comanip ") and "native" in root.get("generationTool")
    experiment = root.find("DefaultExperiment")
    assert float(experiment.get("stepSize")) == 1e-4
    token = root.get("guid" if fmi == 2 else "instantiationToken")
    assert token.startswith("{") and token.endswith("}") and len(token) == 38


def test_the_token_is_a_content_hash_of_the_sources(native_descriptions):
    """The same sources give the same token; one changed byte of a source, another; every model and version its
    own."""
    tokens = {case: _root(text).get("guid" if case[1] == 2 else "instantiationToken")
              for case, text in native_descriptions.items()}
    assert len(set(tokens.values())) == len(tokens)
    sources = native_build.native_sources("ComanipHuman", 2)
    again = _root(native_build.native_model_description("ComanipHuman", 2, sources=sources)).get("guid")
    assert again == tokens["ComanipHuman", 2]
    changed = dict(sources, **{"twin.h": sources.get("twin.h", b"") + b"\n"})
    assert _root(native_build.native_model_description("ComanipHuman", 2, sources=changed)).get("guid") != again


def test_fmi2_lists_the_c_sources_inside_cosimulation(native_descriptions):
    for name in MODELS:
        root = _root(native_descriptions[name, 2])
        listed = [f.get("name") for f in root.findall("CoSimulation/SourceFiles/File")]
        expected = sorted(n for n in native_build.native_sources(name, 2) if n.endswith(".c"))
        assert listed == expected
    assert _root(native_descriptions["ComanipPlant", 3]).find("CoSimulation/SourceFiles") is None


def test_fmpy_reads_and_validates_the_native_model_descriptions(native_descriptions, tmp_path):
    from fmpy.model_description import read_model_description

    for (name, fmi), text in native_descriptions.items():
        path = tmp_path / f"{name}{fmi}.xml"
        path.write_text(text)
        md = read_model_description(str(path), validate=True)
        assert md.fmiVersion == f"{fmi}.0" and md.coSimulation.modelIdentifier == name


# ------------------------------------------------------------------ comanip_variables.h, compiled and read back

_PROBE = r"""
#include <stddef.h>
#include "comanip_variables.h"
const char *probe_identifier(void) { return CM_MODEL_IDENTIFIER; }
const char *probe_token(void) { return CM_INSTANTIATION_TOKEN; }
int probe_fmi(void) { return CM_FMI_VERSION; }
int probe_n(void) { return CM_N_VARIABLES; }
int probe_n_inputs(void) { return CM_N_INPUTS; }
int probe_n_outputs(void) { return CM_N_OUTPUTS; }
const cm_variable *probe_variable(int i) { return &CM_VARIABLES[i]; }
int probe_input(int i) { return CM_INPUT_INDEX[i]; }
int probe_output(int i) { return CM_OUTPUT_INDEX[i]; }
size_t probe_size(void) { return sizeof(cm_variable); }
"""


class _Variable(ctypes.Structure):  # cm_variable of fmus/twin/twin.h
    _fields_ = [("vr", ctypes.c_uint), ("name", ctypes.c_char_p), ("type", ctypes.c_int), ("causality", ctypes.c_int),
                ("variability", ctypes.c_int), ("start", ctypes.c_double), ("start_int", ctypes.c_int),
                ("has_min", ctypes.c_int), ("has_max", ctypes.c_int), ("min", ctypes.c_double),
                ("max", ctypes.c_double)]


def _compile_probe(header, folder):
    cc = c_compiler()
    (folder / native_build.VARIABLES_HEADER).write_text(header)
    (folder / "probe.c").write_text(_PROBE)
    includes = [f"-I{folder}", f"-I{native_build.FMU_SOURCES / 'twin'}", f"-I{native_build._c_folder('plant') / 'c'}"]
    library = folder / "probe.so"
    proc = subprocess.run([cc, "-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror", "-shared", "-fPIC",
                           *includes, "-o", str(library), str(folder / "probe.c")], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    lib = ctypes.CDLL(str(library))
    for fn, restype in (("probe_identifier", ctypes.c_char_p), ("probe_token", ctypes.c_char_p),
                        ("probe_variable", ctypes.POINTER(_Variable)), ("probe_size", ctypes.c_size_t)):
        getattr(lib, fn).restype = restype
    lib.probe_variable.argtypes = lib.probe_input.argtypes = lib.probe_output.argtypes = [ctypes.c_int]
    return lib


_CAUSALITY = {"parameter": 0, "input": 1, "output": 2, "independent": 3}
_VARIABILITY = {"fixed": 0, "tunable": 1, "discrete": 2, "continuous": 3}


@pytest.mark.parametrize("name,fmi", CASES)
def test_the_variable_table_is_the_model_description(name, fmi, native_descriptions, tmp_path):
    """comanip_variables.h compiled with -Wall -Wextra -pedantic -Werror; every entry, read through ctypes, is the
    modelDescription's variable: vr, name, type, causality, variability, the start as the same double, the range;
    the inputs and outputs the Real ones in the modelDescription's order."""
    text = native_descriptions[name, fmi]
    lib = _compile_probe(native_build.variables_header(text), tmp_path)
    root = _root(text)
    assert lib.probe_size() == ctypes.sizeof(_Variable)
    assert lib.probe_identifier().decode() == name and lib.probe_fmi() == fmi
    assert lib.probe_token().decode() == root.get("guid" if fmi == 2 else "instantiationToken")
    elements = list(root.find("ModelVariables"))
    assert lib.probe_n() == len(elements)
    inputs, outputs = [], []
    for i, element in enumerate(elements):
        typed = list(element)[0] if fmi == 2 else element
        real = typed.tag in ("Real", "Float64")
        v = lib.probe_variable(i).contents
        assert (v.vr, v.name.decode()) == (int(element.get("valueReference")), element.get("name"))
        assert v.type == (0 if real else 1)
        assert v.causality == _CAUSALITY[element.get("causality")]
        assert v.variability == _VARIABILITY[element.get("variability", "continuous")]
        start = typed.get("start")
        if real:
            assert v.start == float(start or 0.0)  # the same double, bit for bit (a hex float)
        else:
            assert v.start_int == int(start or 0)
        for flag, bound, attr in ((v.has_min, v.min, "min"), (v.has_max, v.max, "max")):
            assert flag == (typed.get(attr) is not None)
            if flag:
                assert bound == float(typed.get(attr))
        if real and element.get("causality") == "input":
            inputs.append(i)
        if real and element.get("causality") == "output":
            outputs.append(i)
    assert (lib.probe_n_inputs(), lib.probe_n_outputs()) == (len(inputs), len(outputs)) and inputs and outputs
    assert [lib.probe_input(k) for k in range(len(inputs))] == inputs
    assert [lib.probe_output(k) for k in range(len(outputs))] == outputs


def test_starts_are_written_as_the_exact_doubles():
    for x in (0.1, 1e-4, -5.0, 0.5235987755982988, 2.0 ** -1074, 1.7976931348623157e308, -0.0):
        literal = native_build.c_double(x)
        assert float.fromhex(literal) == x and str(float.fromhex(literal)) == repr(x)
    assert native_build.c_double(float("inf")) == "HUGE_VAL"
