"""Build the native twins of the comanip FMUs: the same three models in C99 (docs/native-twins.md).

A native FMU has the same variables as the pythonfmu FMU of the same model (``fmu_build``): its
modelDescription.xml is the pythonfmu FMU's, made by the same code from the same tables
(``native_model_description``: the slave script instantiated in a child process as pythonfmu's
builder does, then patched where a native FMU says something else), and the C code's variable
table ``comanip_variables.h`` is generated from it (``variables_header``).  Nothing is typed twice.

The FMU carries its C sources flat in ``sources/`` (a source-code FMU: ``cc -shared -fPIC
sources/*.c -lm -I<FMI headers>`` builds it) and binaries for x86_64 and aarch64 Linux (glibc
2.17), x86_64 Windows and x86_64 and aarch64 macOS, cross-compiled with Zig's C compiler (the
``native`` extra: ``pip install ziglang``).  Without Zig only this machine's own platform is built,
with its ``cc``; the build says which platforms it built and why the others are missing.

Built FMUs go to ``<FMU folder>/native`` (FMI 2.0) and ``<FMU folder>/native/fmi3`` (FMI 3.0), the
FMU folder being ``fmu_build``'s (``$COMANIP_FMU_DIR``, else the user cache).  As there, a content hash
of everything that goes in is stored in the FMU (``resources/comanip_build.json``) and an FMU whose
hash matches is not rebuilt; a new FMU replaces the old one atomically.
"""

import hashlib
import json
import re
import shutil
import subprocess
import sys
import tempfile
import uuid
import xml.etree.ElementTree as ET
from pathlib import Path
from xml.dom.minidom import parseString

from . import FMU_SOURCES
from .fmu_build import (
    FMI3_MODELS,
    FMU_SPECS,
    PRIVATE,
    PRIVATE_INIT,
    SUPPORT,
    BuildError,
    _builder_version,
    _options,
    _package_files,
)

__all__ = ["NATIVE_MODELS", "native_model_description", "variables_header", "VARIABLES_HEADER"]

NATIVE_MODELS = FMI3_MODELS  # the models that have a C twin: ComanipPlant, ComanipHuman, ComanipController
VARIABLES_HEADER = "comanip_variables.h"

# ---------------------------------------------------------------------------------------------------------------
# 1. The modelDescription.xml: the pythonfmu FMU's, patched

# In a child process (the builder imports the slave script; this process's sys.modules stays clean): the staged
# slave script instantiated as pythonfmu's (pythonfmu3's) builder does, its to_xml() with the builder's capability
# options applied, printed without pretty-printing (the parent patches it, then pretty-prints it as the builder).
_MD_CHILD = r"""
import json
import sys
from pathlib import Path
from xml.etree.ElementTree import tostring

fmi, script, options = sys.argv[1], Path(sys.argv[2]), json.loads(sys.argv[3])
sys.path.insert(0, str(script.parent))  # as FmuBuilder.build_FMU: the script imports from its folder
if fmi == "3":
    from pythonfmu3.builder import get_model_description

    _, xml = get_model_description(script.absolute(), script.stem)
else:
    from pythonfmu.builder import get_model_class, get_model_description

    _, xml = get_model_description(script.absolute(), script.stem, get_model_class(script).__name__)
node = xml.find("CoSimulation")
for option, value in options.items():  # what build_FMU does with its **options
    node.set(option, str(value).lower())
if xml.find("DefaultExperiment") is None:  # pythonfmu3's instances shadow the class's default_experiment with None
    from xml.etree.ElementTree import Element

    (support,) = [m for n, m in sys.modules.items() if n.startswith("_comanip_support_")]
    experiment = support.ComanipSlave.default_experiment
    attrib = {key: str(getattr(experiment, attr)) for key, attr in
              (("startTime", "start_time"), ("stopTime", "stop_time"), ("stepSize", "step_size"),
               ("tolerance", "tolerance")) if getattr(experiment, attr) is not None}
    xml.insert(list(xml).index(xml.find("ModelVariables")), Element("DefaultExperiment", attrib))
sys.stdout.buffer.write(tostring(xml, "UTF-8"))
"""


def _check_model(name, fmi):
    if fmi not in (2, 3):
        raise BuildError(f"FMI version {fmi!r}: the native twins are built for FMI 2 and 3")
    if name not in NATIVE_MODELS:
        raise BuildError(f"{name}: no native twin (native twins: {', '.join(NATIVE_MODELS)})")
    return FMU_SPECS[name]


def _stage_script(spec, fmi, stage):
    """Stage what the pythonfmu FMU's resources hold for the script to run: the script, the support module, the
    private packages and the build stamp (``"fmi": 3`` makes the support module stand on pythonfmu3)."""
    for rel, path in (r for pkg in spec.packages for r in _package_files(pkg)):
        dest = stage / PRIVATE / rel
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(path, dest)
    (stage / PRIVATE / "comanip" / "__init__.py").write_text(PRIVATE_INIT)
    shutil.copy2(FMU_SOURCES / SUPPORT, stage / SUPPORT)
    stamp = {"model": spec.model_identifier, "native": True}
    if fmi != 2:
        stamp["fmi"] = fmi  # comanip_fmu_support.FMI_VERSION
    (stage / "comanip_build.json").write_text(json.dumps(stamp))
    script = stage / spec.script
    shutil.copy2(FMU_SOURCES / spec.script, script)
    return script


def pythonfmu_model_description(name, fmi=2):
    """The modelDescription of model ``name`` as the pythonfmu (FMI 2.0) or pythonfmu3 (FMI 3.0) builder makes it,
    unpatched, as an Element.  Needs pythonfmu/pythonfmu3 importable, not libpython."""
    spec = _check_model(name, fmi)
    _builder_version(fmi)  # BuildError if the builder is not installed
    with tempfile.TemporaryDirectory(prefix="comanip_native_md_") as tmp:
        stage = Path(tmp) / "stage"
        stage.mkdir()
        script = _stage_script(spec, fmi, stage)
        proc = subprocess.run([sys.executable, "-c", _MD_CHILD, str(fmi), str(script),
                               json.dumps(_options(spec, fmi))], cwd=tmp, capture_output=True)
    if proc.returncode != 0:
        tail = (proc.stderr or proc.stdout).decode(errors="replace").strip().splitlines()[-1:] or ["no output"]
        raise BuildError(f"the modelDescription of {name} from fmus/{spec.script} (FMI {fmi}.0) failed: {tail[0]}")
    return ET.fromstring(proc.stdout)


def generation_tool():
    from importlib.metadata import PackageNotFoundError, version

    try:
        own = version("comanip")
    except PackageNotFoundError:
        own = "source"
    return f"comanip {own} native twin (orchestrator/native_build.py)"


def instantiation_token(root, sources):
    """The GUID (FMI 2.0) / instantiationToken (FMI 3.0): a content hash of the sources (``{file name: bytes}``,
    the generated variable table left out: it is made from the modelDescription) and of the modelDescription
    itself without its token, formatted as a UUID in braces."""
    h = hashlib.sha256()
    for attr in ("guid", "instantiationToken", "generationDateAndTime"):
        root.attrib.pop(attr, None)
    h.update(ET.tostring(root, "UTF-8") + b"\0")
    for file_name in sorted(sources):
        if file_name != VARIABLES_HEADER:
            h.update(file_name.encode() + b"\0" + sources[file_name] + b"\0")
    return "{" + str(uuid.UUID(bytes=h.digest()[:16])) + "}"


def _patch(root, spec, fmi, sources):
    """What a native FMU says differently from the pythonfmu FMU (on the Element ``root``, in place)."""
    cs = root.find("CoSimulation")
    state = "canGetAndSetFMUstate" if fmi == 2 else "canGetAndSetFMUState"
    serialize = "canSerializeFMUstate" if fmi == 2 else "canSerializeFMUState"
    cs.set("needsExecutionTool", "false")  # no Python: the C code is all it needs
    cs.set("canBeInstantiatedOnlyOncePerProcess", "false")  # no globals: any number of instances
    cs.set("canHandleVariableCommunicationStepSize", str(spec.variable_step).lower())  # as fmu_build.FMU_SPECS
    cs.set(state, "true")  # an FMUstate is a copy of the model's struct (docs/native-twins.md)
    cs.set(serialize, "false")
    if fmi == 2:  # FMI 2.0, section 4.3.1: the files of sources/ that are compiled (the headers are beside them)
        for old in cs.findall("SourceFiles"):
            cs.remove(old)
        compiled = sorted(n for n in sources if n.endswith(".c"))
        files = ET.SubElement(cs, "SourceFiles") if compiled else None
        for file_name in compiled:
            ET.SubElement(files, "File", {"name": file_name})
    root.set("generationTool", generation_tool())
    root.attrib.pop("generationDateAndTime", None)  # the same sources give the same FMU
    token = instantiation_token(root, sources)
    items = list(root.attrib.items())  # keep the attributes' order: the token where the builder put it
    root.attrib.clear()
    for key, value in items[:2]:
        root.set(key, value)
    root.set("guid" if fmi == 2 else "instantiationToken", token)
    for key, value in items[2:]:
        root.set(key, value)
    return root


def _pretty(root):
    """The text the builders write: minidom's pretty print of ElementTree's serialisation."""
    return parseString(ET.tostring(root, "UTF-8")).toprettyxml(encoding="UTF-8").decode("utf-8")


def native_model_description(name, fmi=2, sources=None):
    """The modelDescription.xml text of the native twin of ``name`` (FMI ``fmi`` 2 or 3).

    The pythonfmu FMU's (``pythonfmu_model_description``), with ``needsExecutionTool`` and
    ``canBeInstantiatedOnlyOncePerProcess`` false, the capability flags of the C code (variable step as
    ``fmu_build.FMU_SPECS``, FMU state yes, serialisation no), comanip's ``generationTool``, a GUID /
    instantiationToken that is a content hash of the sources, and for FMI 2.0 the ``<SourceFiles>`` of
    ``sources/``.  ``sources``: {file name: bytes} of the FMU's sources/ (default: ``native_sources(name, fmi)``).
    DefaultExperiment (stepSize 1e-4), the variables, units and model structure stay as the builder wrote them.
    """
    spec = _check_model(name, fmi)
    if sources is None:
        sources = native_sources(name, fmi)
    return _pretty(_patch(pythonfmu_model_description(name, fmi), spec, fmi, sources))


# ---------------------------------------------------------------------------------------------------------------
# 2. The variable table: comanip_variables.h (fmus/twin/twin.h documents it)

_CAUSALITY = {"parameter": "CM_PARAMETER", "input": "CM_INPUT", "output": "CM_OUTPUT",
              "independent": "CM_INDEPENDENT"}
_VARIABILITY = {"fixed": "CM_FIXED", "tunable": "CM_TUNABLE", "discrete": "CM_DISCRETE",
                "continuous": "CM_CONTINUOUS"}
_REAL, _INTEGER = ("Real", "Float64"), ("Integer", "Int32")


def c_double(x):
    """A C99 literal of the double ``x``, exactly: a hex float (0x1.999999999999ap-4), HUGE_VAL for infinities."""
    x = float(x)
    if x != x:
        raise BuildError("a NaN has no place in the variable table")
    if x in (float("inf"), float("-inf")):
        return "HUGE_VAL" if x > 0 else "-HUGE_VAL"
    return x.hex()


def _c_identifier(name):
    ident = re.sub(r"\W", "_", name)
    return ident if not ident[:1].isdigit() else "_" + ident


def _c_string(text):
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _variables(root):
    """(name, vr, type, causality, variability, start, min, max) of every variable, in ModelVariables' order."""
    fmi = 3 if root.get("fmiVersion", "").startswith("3") else 2
    out = []
    elements = root.find("ModelVariables")
    for element in elements:
        typed = element
        if fmi == 2:
            typed = next((c for c in element if c.tag in _REAL + _INTEGER + ("Boolean", "String", "Enumeration")),
                         None)
        kind = typed.tag if typed is not None else "?"
        if kind not in _REAL + _INTEGER:
            raise BuildError(f"variable {element.get('name')}: type {kind} is not in the C table (Real and "
                             "Integer only)")
        causality = element.get("causality", "local")
        variability = element.get("variability", "continuous")
        if causality not in _CAUSALITY or variability not in _VARIABILITY:
            raise BuildError(f"variable {element.get('name')}: causality {causality} / variability {variability} "
                             "is not in the C table")
        out.append((element.get("name"), int(element.get("valueReference")), "real" if kind in _REAL else "int",
                    causality, variability, typed.get("start"), typed.get("min"), typed.get("max")))
    return out


def variables_header(model_description_text):
    """The C header ``comanip_variables.h`` of a modelDescription.xml's text, in the format ``fmus/twin/twin.h``
    documents: the model identifier, the token, the FMI version, one ``cm_variable`` per variable in
    ModelVariables' order (starts and ranges as exact doubles: C99 hex floats), the Real inputs and outputs."""
    root = ET.fromstring(model_description_text.encode() if isinstance(model_description_text, str)
                         else model_description_text)
    fmi = 3 if root.get("fmiVersion", "").startswith("3") else 2
    identifier = root.find("CoSimulation").get("modelIdentifier")
    token = root.get("guid") if fmi == 2 else root.get("instantiationToken")
    variables = _variables(root)
    idents = [_c_identifier(v[0]) for v in variables]
    if len(set(idents)) != len(idents):
        raise BuildError(f"{identifier}: two variables have the same C name ({sorted(idents)})")
    inputs = [i for i, v in enumerate(variables) if v[3] == "input" and v[2] == "real"]
    outputs = [i for i, v in enumerate(variables) if v[3] == "output" and v[2] == "real"]
    lines = [
        f"/* {VARIABLES_HEADER}: the variable table of {identifier} (FMI {fmi}.0), generated by",
        " * comanip's orchestrator/native_build.py from the modelDescription.xml (its pythonfmu FMU's);",
        " * do not edit.  Format: fmus/twin/twin.h. */",
        "#ifndef COMANIP_VARIABLES_H",
        "#define COMANIP_VARIABLES_H",
        "",
        "#include <math.h>",
        "",
        '#include "twin.h"',
        "",
        f"#define CM_MODEL_IDENTIFIER {_c_string(identifier)}",
        f"#define CM_INSTANTIATION_TOKEN {_c_string(token)}",
        f"#define CM_FMI_VERSION {fmi}",
        f"#define CM_N_VARIABLES {len(variables)}",
        f"#define CM_N_INPUTS {len(inputs)}",
        f"#define CM_N_OUTPUTS {len(outputs)}",
        "",
    ]
    lines += [f"#define CM_VAR_{ident} {i}" for i, ident in enumerate(idents)]
    lines += ["", "#if defined(__GNUC__)", "#define CM_TABLE_UNUSED __attribute__((unused))", "#else",
              "#define CM_TABLE_UNUSED", "#endif", "",
              "/* vr, name, type, causality, variability, start, start_int, has_min, has_max, min, max */",
              "static const cm_variable CM_VARIABLES[CM_N_VARIABLES] CM_TABLE_UNUSED = {"]
    for name, vr, kind, causality, variability, start, low, high in variables:
        if kind == "real":
            start_c, start_int, note = c_double(start or 0.0), "0", f" start {float(start or 0.0)!r}"
        else:
            start_c, start_int, note = "0.0", str(int(start or 0)), ""
        fields = [f"{vr}u", _c_string(name), "CM_REAL" if kind == "real" else "CM_INTEGER", _CAUSALITY[causality],
                  _VARIABILITY[variability], start_c, start_int, "1" if low is not None else "0",
                  "1" if high is not None else "0", c_double(low) if low is not None else "0.0",
                  c_double(high) if high is not None else "0.0"]
        lines.append(f"    {{{', '.join(fields)}}}, /* {name}{note} */")
    lines.append("};")
    for label, indices, what in (("CM_INPUT_INDEX", inputs, "Real inputs"), ("CM_OUTPUT_INDEX", outputs,
                                                                           "Real outputs")):
        names = ", ".join(variables[i][0] for i in indices)
        body = ", ".join(f"CM_VAR_{idents[i]}" for i in indices) or "-1"
        size = f"CM_N_{label.split('_')[1]}S" if indices else "1"
        lines += ["", f"/* the {what}, in the modelDescription's order: {names or 'none'} */",
                  f"static const int {label}[{size}] CM_TABLE_UNUSED = {{{body}}};"]
    lines += ["", "#endif", ""]
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------------------------
# 3. The sources

_FACE = {"ComanipPlant": "plant_face.c", "ComanipHuman": "human_face.c", "ComanipController": "controller_face.c"}
_MODEL_C = {"ComanipPlant": ("plant",), "ComanipHuman": ("plant",), "ComanipController": ("plant", "controller")}


def _c_folder(package):
    from importlib import resources

    return Path(str(resources.files(f"comanip.{package}")))


def source_paths(name, fmi=2):
    """[(file name in sources/, path)] of the C files of ``name``'s native FMU (the generated variable table not
    among them): the model's C files (plant/c, and controller/c for the controller), then the FMI layer
    (fmus/twin: twin.h, twin_state.h/.c, the glue of FMI ``fmi``, the model's face).  Missing files are listed
    too (``path.is_file()`` false): ``native_sources`` refuses them."""
    out = []
    for package in _MODEL_C[name]:
        folder = _c_folder(package) / "c"
        out += [(p.name, p) for p in sorted(folder.glob("*.[ch]"))] if folder.is_dir() else []
    twin = FMU_SOURCES / "twin"
    out += [(n, twin / n) for n in ("twin.h", "twin_state.h", "twin_state.c", f"fmi{fmi}_glue.c", _FACE[name])]
    return out


def native_sources(name, fmi=2, complete=False):
    """{file name: bytes} of the C sources ``source_paths`` names that exist; ``complete``: BuildError if one is
    missing (a build needs them all)."""
    _check_model(name, fmi)
    paths = source_paths(name, fmi)
    missing = [str(p) for _, p in paths if not p.is_file()]
    if complete and missing:
        raise BuildError(f"the native twin of {name} lacks its C sources: {', '.join(missing)}")
    names = [n for n, _ in paths]
    if len(set(names)) != len(names):
        raise BuildError(f"two C files of {name} have the same name (sources/ is flat): {sorted(names)}")
    return {n: p.read_bytes() for n, p in paths if p.is_file()}
