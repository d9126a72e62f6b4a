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
import os
import re
import shutil
import subprocess
import sys
import tempfile
import uuid
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.dom.minidom import parseString

from . import FMU_SOURCES
from .fmu_build import (
    FMI3_MODELS,
    FMU_SPECS,
    PRIVATE,
    PRIVATE_INIT,
    STAMP,
    SUPPORT,
    BuildError,
    _builder_version,
    _options,
    _package_files,
    default_fmu_dir,
    fmi_dir,
)

__all__ = ["NATIVE_MODELS", "PLATFORMS", "VARIABLES_HEADER", "native_model_description", "variables_header",
           "native_sources", "build_description", "build_native_fmu", "build_native_fmus", "native_fmu_paths",
           "build_report", "native_dir", "universal_binary"]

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


def build_description(name, file_names):
    """FMI 3.0's sources/buildDescription.xml (FMI 3.0, section 2.5.4 "Build Configurations"): one
    BuildConfiguration of ``name``, its C99 SourceFileSet (the .c files of sources/, sources/ itself the include
    directory), no preprocessor definitions, the C math library."""
    root = ET.Element("fmiBuildDescription", {"fmiVersion": "3.0"})
    config = ET.SubElement(root, "BuildConfiguration", {
        "modelIdentifier": name,
        "description": f"the native twin of {name} (docs/native-twins.md): every .c file of sources/, C99"})
    files = ET.SubElement(config, "SourceFileSet", {"language": "C99", "compilerOptions": "-ffp-contract=off"})
    for file_name in sorted(n for n in file_names if n.endswith(".c")):
        ET.SubElement(files, "SourceFile", {"name": file_name})
    ET.SubElement(files, "IncludeDirectory", {"name": "."})  # relative to sources/: the headers are beside the .c
    ET.SubElement(config, "Library", {"name": "m", "external": "true",
                                      "description": "the C math library (sin, cos, exp, round): -lm"})
    return _pretty(root)


# ---------------------------------------------------------------------------------------------------------------
# 4. The binaries: Zig's C compiler for every platform, or this machine's cc for its own

@dataclass(frozen=True)
class Platform:
    """One platform a native FMU has a binary for."""

    name: str  # the FMI 3.0 platform tuple, also this module's name for it: "x86_64-linux"
    zig_target: str  # `zig cc -target`: glibc 2.17 for Linux (RHEL/CentOS 7 and everything newer)
    fmi2_folder: str  # binaries/<folder> in an FMI 2.0 FMU
    extension: str


# FMI 2.0 folders.  FMI 2.0 names win64, linux64 and darwin64 only.  FMI 2.0.4 lets an FMU use FMI 3.0's platform
# tuples for platforms 2.0 has no name for: aarch64 Linux goes into binaries/aarch64-linux.  fmpy (0.3.x) loads
# FMI 2.0 binaries from binaries/<fmpy.platform>, and its fmpy.platform is "linux64"/"darwin64" on aarch64 too
# (platform + "64"); so on an ARM Mac it loads binaries/darwin64, as every FMI 2.0 host there does: darwin64 holds
# one universal ("fat") Mach-O with the x86_64 and the arm64 slice (as Apple's lipo makes it, written here:
# universal_binary), which runs on both Macs.  fmpy on ARM Linux would look into linux64 and find the x86_64
# binary: it needs the library path given (fmpy's FMU2Slave(libraryPath=...)); hosts that know FMI 2.0.4 use
# aarch64-linux.
PLATFORMS = {
    p.name: p for p in (
        Platform("x86_64-linux", "x86_64-linux-gnu.2.17", "linux64", ".so"),
        Platform("aarch64-linux", "aarch64-linux-gnu.2.17", "aarch64-linux", ".so"),
        Platform("x86_64-windows", "x86_64-windows-gnu", "win64", ".dll"),
        Platform("x86_64-darwin", "x86_64-macos", "darwin64", ".dylib"),
        Platform("aarch64-darwin", "aarch64-macos", "darwin64", ".dylib"),
    )
}
# docs/native-twins.md, "Bit for bit": no fused multiply-add, no reassociation; only the fmi2*/fmi3* functions
# exported (the FMI headers mark them; -fvisibility=hidden keeps the models' cm_* functions inside, so two FMUs in
# one process never bind to each other's); stripped (-s)
CFLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-fvisibility=hidden")


def fmi_headers():
    """fmpy's copy of the FMI 2.0 and 3.0 headers (fmi2Functions.h, fmi3Functions.h, ...)."""
    import fmpy

    return Path(fmpy.__file__).parent / "c-code"


def host_platform():
    """This machine's platform (a key of PLATFORMS), or None."""
    import platform

    machine = platform.machine().lower()
    arch = {"amd64": "x86_64", "x86_64": "x86_64", "aarch64": "aarch64", "arm64": "aarch64"}.get(machine)
    system = ("linux" if sys.platform.startswith("linux") else "windows" if sys.platform == "win32"
              else "darwin" if sys.platform == "darwin" else None)
    name = f"{arch}-{system}"
    return name if name in PLATFORMS else None


def zig_version():
    """The version of the ziglang package's Zig, or None if it is not installed (``pip install ziglang``)."""
    try:
        from importlib.metadata import PackageNotFoundError, version

        return version("ziglang")
    except PackageNotFoundError:
        return None


def compile_command(platform, sources_dir, output, zig=True):
    """The compiler command that builds ``platform``'s binary from the FMU's ``sources_dir`` into ``output``: Zig's
    C compiler for its target, or (``zig`` false) this machine's cc ($CC)."""
    p = PLATFORMS[platform]
    if zig:
        cc = [sys.executable, "-m", "ziglang", "cc", "-target", p.zig_target]
    else:
        cc = [os.environ.get("CC", "cc")]
    pic = [] if p.extension == ".dll" else ["-fPIC"]  # PE code is relocated, not position independent
    files = sorted(str(f) for f in Path(sources_dir).glob("*.c"))
    return [*cc, *CFLAGS, *pic, "-shared", "-s", f"-I{sources_dir}", f"-I{fmi_headers()}", "-o", str(output),
            *files, "-lm"]


def _compile(platform, sources_dir, workdir, zig):
    out_dir = Path(workdir) / platform  # the Windows linker leaves an import library and a .pdb beside the DLL
    out_dir.mkdir()
    output = out_dir / f"binary{PLATFORMS[platform].extension}"
    cmd = compile_command(platform, sources_dir, output, zig)
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=out_dir)
    except FileNotFoundError:
        raise BuildError(f"no C compiler ({cmd[0]}) for the native FMU; install gcc or set CC, or pip install "
                         "ziglang") from None
    if proc.returncode != 0 or not output.is_file():
        errors = [line for line in proc.stderr.splitlines() if "error" in line] or proc.stderr.strip().splitlines()
        raise BuildError(f"compiling the native twin for {platform} ({' '.join(cmd[:6])} ...) failed: "
                         f"{(errors or ['no output'])[0]}")
    return output


# Mach-O: the thin headers' magic and cpu type, and the universal header (<mach-o/fat.h>), all big-endian there
_MH_MAGIC_64 = 0xFEEDFACF
_FAT_MAGIC = 0xCAFEBABE
_FAT_ALIGN = 14  # 2**14 = 16 KiB, arm64's page size (lipo's alignment for arm64; more than x86_64 needs)


def universal_binary(thin_paths, output):
    """Write the universal ("fat") Mach-O of the thin 64-bit Mach-O files ``thin_paths`` into ``output``."""
    import struct

    slices = [Path(p).read_bytes() for p in thin_paths]
    header = struct.pack(">II", _FAT_MAGIC, len(slices))
    offset = 1 << _FAT_ALIGN
    entries, body = [], b""
    for data in slices:
        magic, cputype, cpusubtype = struct.unpack_from("<IiI", data)
        if magic != _MH_MAGIC_64:
            raise BuildError(f"not a thin 64-bit Mach-O file: {thin_paths}")
        entries.append(struct.pack(">iIIII", cputype, cpusubtype & 0x00FFFFFF, offset, len(data), _FAT_ALIGN))
        padded = -len(data) % (1 << _FAT_ALIGN)
        body += data + b"\0" * padded
        offset += len(data) + padded
    head = header + b"".join(entries)
    Path(output).write_bytes(head + b"\0" * ((1 << _FAT_ALIGN) - len(head)) + body)
    return output


def _binaries(name, fmi, sources_dir, workdir, platforms):
    """({path in the FMU: file}, {platform: its path in the FMU}, {platform: why it was not built}) for the wanted
    ``platforms`` (None: all)."""
    wanted = list(PLATFORMS) if platforms is None else list(platforms)
    unknown = [p for p in wanted if p not in PLATFORMS]
    if unknown:
        raise BuildError(f"unknown platform {unknown[0]!r}: the native twins are built for {', '.join(PLATFORMS)}")
    zig = zig_version() is not None
    skipped = {}
    if not zig:
        host = host_platform()
        reason = "ziglang is not installed (pip install ziglang, or comanip's native extra): this machine's cc " \
                 f"builds {host or 'no platform'} only"
        skipped = {p: reason for p in wanted if p != host}
        wanted = [p for p in wanted if p == host]
    built = {p: _compile(p, sources_dir, workdir, zig) for p in wanted}
    files, placed = {}, {}
    for platform, path in built.items():
        p = PLATFORMS[platform]
        arc = f"binaries/{platform if fmi == 3 else p.fmi2_folder}/{name}{p.extension}"
        files[arc], placed[platform] = path, arc
    if fmi == 2:
        darwin = [built[p] for p in ("x86_64-darwin", "aarch64-darwin") if p in built]
        if len(darwin) == 2:  # one darwin64 binary for both Macs
            files[f"binaries/darwin64/{name}.dylib"] = universal_binary(darwin, Path(workdir) / "universal.dylib")
    return files, placed, skipped


# ---------------------------------------------------------------------------------------------------------------
# 5. The FMU

def native_dir(out_dir=None, fmi=2):
    """Where the native FMUs of FMI version ``fmi`` go: ``<out_dir>`` (default ``<FMU folder>/native``), its ``fmi3``
    folder for FMI 3.0."""
    out = Path(out_dir) if out_dir is not None else default_fmu_dir() / "native"
    return fmi_dir(out, fmi)


def _script_inputs(spec):
    files = [(Path("fmus") / spec.script, FMU_SOURCES / spec.script), (Path("fmus") / SUPPORT, FMU_SOURCES / SUPPORT)]
    for pkg in spec.packages:
        files.extend(_package_files(pkg))
    return files


def content_hash(name, fmi=2, platforms=None):
    """A hash of everything the native FMU of ``name`` is made from: the slave script, the support module and the
    packages its modelDescription comes from, the builder's version, the C sources, this module and fmu_build (how
    it is built), the platforms wanted and the compiler (Zig's version, or the machine's cc)."""
    spec = _check_model(name, fmi)
    h = hashlib.sha256()
    compiler = ["zig", zig_version()] if zig_version() else ["cc", os.environ.get("CC", "cc"), host_platform()]
    meta = [name, fmi, _builder_version(fmi), sorted(platforms) if platforms is not None else None, compiler,
            list(CFLAGS)]
    h.update(json.dumps(meta).encode())
    inputs = [*_script_inputs(spec), *((Path("sources") / n, p) for n, p in source_paths(name, fmi) if p.is_file()),
              (Path("orchestrator/native_build.py"), Path(__file__)),
              (Path("orchestrator/fmu_build.py"), Path(__file__).with_name("fmu_build.py"))]
    for rel, path in inputs:
        h.update(str(rel).encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


def build_report(fmu):
    """What the build stamp of a native FMU says: {"platforms": {platform: path in the FMU}, "skipped": {platform:
    why}, "compiler": ...}; {} if ``fmu`` has none."""
    try:
        with zipfile.ZipFile(fmu) as z:
            return json.loads(z.read(STAMP))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return {}


def build_native_fmu(name, out_dir, fmi=2, force=False, platforms=None):
    """Build the native FMU of model ``name`` (FMI ``fmi``) into ``out_dir`` itself; returns (path, rebuilt).

    ``platforms``: the PLATFORMS to build for (None: all; without Zig only this machine's).  Which were built and
    why the others were not: ``build_report(path)``.
    """
    _check_model(name, fmi)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / f"{name}.fmu"
    digest = content_hash(name, fmi, platforms)
    if not force and target.exists() and build_report(target).get("hash") == digest:
        return target, False
    sources = native_sources(name, fmi, complete=True)
    md = native_model_description(name, fmi, sources=sources)
    sources[VARIABLES_HEADER] = variables_header(md).encode()
    if fmi == 3:
        sources["buildDescription.xml"] = build_description(name, sources).encode()
    with tempfile.TemporaryDirectory(prefix="comanip_native_") as tmp:
        sources_dir = Path(tmp) / "sources"
        sources_dir.mkdir()
        for file_name, data in sources.items():
            (sources_dir / file_name).write_bytes(data)
        binaries, placed, skipped = _binaries(name, fmi, sources_dir, tmp, platforms)
        stamp = {"hash": digest, "model": name, "fmi": fmi, "native": True,
                 "compiler": f"zig {zig_version()}" if zig_version() else os.environ.get("CC", "cc"),
                 "platforms": placed, "skipped": skipped}
        built = Path(tmp) / target.name
        with zipfile.ZipFile(built, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("modelDescription.xml", md)
            for file_name in sorted(sources):
                z.writestr(f"sources/{file_name}", sources[file_name])
            for arc in sorted(binaries):
                z.write(binaries[arc], arc)
            z.writestr(STAMP, json.dumps(stamp, indent=1, sort_keys=True))
        tmp_target = target.with_suffix(f".fmu.tmp-{os.getpid()}")
        shutil.copy2(built, tmp_target)
        os.replace(tmp_target, target)
    return target, True


def build_native_fmus(out_dir=None, fmi=2, force=False, platforms=None):
    """Build (or keep, if up to date) the native FMUs of FMI version ``fmi``; returns {name: (path, rebuilt)}.

    Into ``out_dir`` (default ``<FMU folder>/native``); FMI 3.0 into its ``fmi3`` folder.
    """
    folder = native_dir(out_dir, fmi)
    return {name: build_native_fmu(name, folder, fmi, force, platforms) for name in NATIVE_MODELS}


def native_fmu_paths(fmi=2, out_dir=None):
    """Paths of the native FMUs of FMI version ``fmi`` in the FMU cache, building what is missing or stale."""
    return {name: path for name, (path, _) in build_native_fmus(out_dir, fmi=fmi).items()}
