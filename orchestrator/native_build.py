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
import shutil
import subprocess
import sys
import tempfile
import uuid
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path
from xml.dom.minidom import parseString

from . import FMU_SOURCES, fmu_build
from .files import write_atomic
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
    fmi_dir,
)
from .native_platforms import (
    CFLAGS,
    PLATFORMS,
    compile_binary,
    fmi_headers,
    host_platform,
    universal_binary,
    zig_version,
)
from .native_variables import VARIABLES_HEADER, c_double, variables_header

__all__ = ["NATIVE_MODELS", "PLATFORMS", "VARIABLES_HEADER", "native_model_description", "variables_header",
           "native_sources", "source_paths", "build_description", "build_native_fmu", "build_native_fmus",
           "native_fmu_paths", "build_report", "native_dir", "content_hash", "BuildError",
           # from native_platforms and native_variables, for the callers of this module
           "CFLAGS", "c_double", "fmi_headers", "host_platform", "universal_binary", "zig_version"]

NATIVE_MODELS = FMI3_MODELS  # the models that have a C twin: ComanipPlant, ComanipHuman, ComanipController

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
# 2. The sources (the variable table: native_variables; the binaries: native_platforms)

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


def _wanted(platforms):
    """The platforms to build for (None: all of PLATFORMS), in PLATFORMS' order; BuildError for an unknown one."""
    wanted = list(PLATFORMS) if platforms is None else list(platforms)
    unknown = [p for p in wanted if p not in PLATFORMS]
    if unknown:
        raise BuildError(f"unknown platform {unknown[0]!r}: the native twins are built for {', '.join(PLATFORMS)}")
    return [p for p in PLATFORMS if p in wanted]


def _binaries(name, fmi, sources_dir, workdir, platforms, zig):
    """({path in the FMU: file}, {platform: its path in the FMU}, {platform: why it was not built}) for the wanted
    ``platforms`` (None: all)."""
    wanted = _wanted(platforms)
    skipped = {}
    if not zig:
        host = host_platform()
        why = "ziglang is not installed (pip install ziglang, or comanip's native extra)" if zig_version() is None \
            else "built without Zig (zig=False)"
        reason = f"{why}: this machine's cc builds {host or 'no platform'} only"
        skipped = {p: reason for p in wanted if p != host}
        wanted = [p for p in wanted if p == host]
    built = {p: compile_binary(p, sources_dir, workdir, zig, name) for p in wanted}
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
# 3. The FMU

def native_dir(out_dir=None, fmi=2):
    """Where the native FMUs of FMI version ``fmi`` go: ``<out_dir>`` (default ``<FMU folder>/native``), its ``fmi3``
    folder for FMI 3.0."""
    out = Path(out_dir) if out_dir is not None else fmu_build.DEFAULT_FMU_DIR / "native"
    return fmi_dir(out, fmi)


def _script_inputs(spec):
    files = [(Path("fmus") / spec.script, FMU_SOURCES / spec.script), (Path("fmus") / SUPPORT, FMU_SOURCES / SUPPORT)]
    for pkg in spec.packages:
        files.extend(_package_files(pkg))
    return files


def _use_zig(zig):
    """Whether to build with Zig: ``zig`` None means if it is installed."""
    return zig_version() is not None if zig is None else bool(zig)


def content_hash(name, fmi=2, platforms=None, zig=None):
    """A hash of everything the native FMU of ``name`` is made from: the slave script, the support module and the
    packages its modelDescription comes from, the builder's version, the C sources, this module, native_platforms,
    native_variables and fmu_build (how it is built), the platforms wanted and the compiler (Zig's version, or the
    machine's cc)."""
    spec = _check_model(name, fmi)
    h = hashlib.sha256()
    compiler = ["zig", zig_version()] if _use_zig(zig) else ["cc", os.environ.get("CC", "cc"), host_platform()]
    meta = [name, fmi, _builder_version(fmi), _wanted(platforms), compiler, list(CFLAGS)]
    h.update(json.dumps(meta).encode())
    inputs = [*_script_inputs(spec), *((Path("sources") / n, p) for n, p in source_paths(name, fmi) if p.is_file()),
              *((Path("orchestrator") / m, Path(__file__).with_name(m))
                for m in ("native_build.py", "native_platforms.py", "native_variables.py", "fmu_build.py"))]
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


def build_native_fmu(name, out_dir, fmi=2, force=False, platforms=None, zig=None):
    """Build the native FMU of model ``name`` (FMI ``fmi``) into ``out_dir`` itself; returns (path, rebuilt).

    ``platforms``: the PLATFORMS to build for (None: all; without Zig only this machine's).  ``zig``: build with
    Zig's C compiler (None: if ziglang is installed; False: this machine's cc).  Which platforms were built and why
    the others were not: ``build_report(path)``.
    """
    _check_model(name, fmi)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / f"{name}.fmu"
    zig = _use_zig(zig)
    platforms = _wanted(platforms)
    digest = content_hash(name, fmi, platforms, zig)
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
        binaries, placed, skipped = _binaries(name, fmi, sources_dir, tmp, platforms, zig)
        stamp = {"hash": digest, "model": name, "fmi": fmi, "native": True,
                 "compiler": f"zig {zig_version()}" if zig else os.environ.get("CC", "cc"),
                 "platforms": placed, "skipped": skipped}
        built = Path(tmp) / target.name
        with zipfile.ZipFile(built, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("modelDescription.xml", md)
            for file_name in sorted(sources):
                z.writestr(f"sources/{file_name}", sources[file_name])
            for arc in sorted(binaries):
                z.write(binaries[arc], arc)
            z.writestr(STAMP, json.dumps(stamp, indent=1, sort_keys=True))
        with open(built, "rb") as f:  # through comanip's one writer (orchestrator/files.py): never over a link,
            write_atomic(target, lambda out: shutil.copyfileobj(f, out, 1 << 20), replace=True)  # a folder, a device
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


def native_fmus_for(ssd):
    """{model identifier: FMU} for packing ``ssd`` with the native twins (``comanip ssp pack --native``): those of
    comanip's models, the pythonfmu build for an FMU that has none (the HIL bridge; it needs Python's shared
    library)."""
    from .system.ssd import read_ssd

    fmus = dict(native_fmu_paths())
    stems = {Path(c.source).stem for c in read_ssd(ssd).components.values()}
    if stems - set(fmus):
        fmus = {**fmu_build.fmu_paths(), **fmus}
    return fmus
