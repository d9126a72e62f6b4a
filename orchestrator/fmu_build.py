"""Build the comanip FMUs from ``fmus/`` with pythonfmu.

Each FMU carries in its resources the slave script, ``comanip_fmu_support.py``
and, under ``comanip_private/comanip/``, private copies of the sub-packages of
``comanip`` it runs (``plant``, ``controller`` without ``design``; the bridge:
``hil_link`` and the controller's interface table) beside a stub
``comanip/__init__.py``, so it needs nothing at run time but a Python 3 with the
standard library.  The sources are package data (``comanip.fmus``, found through
``importlib.resources``), so a wheel builds the same FMUs as a checkout.

Built FMUs go to a user cache folder, never into the installed package:
``$COMANIP_FMU_DIR`` if set, else ``$XDG_CACHE_HOME/comanip/fmus`` (``~/.cache/comanip/fmus``);
``comanip build --out DIR`` builds into DIR instead.  A content hash of everything that goes in is stored in the
FMU (``resources/comanip_build.json``); an FMU whose hash matches is not rebuilt.
The pythonfmu builder imports the scripts, so it runs in a child process: the
building process's ``sys.modules`` stays clean for loading the FMUs afterwards.

FMI 3.0 (``fmi=3``, ``comanip build --fmi 3``): ComanipPlant, ComanipHuman and ComanipController
are also built as FMI 3.0 co-simulation FMUs, with pythonfmu3, from the same scripts and the same
support module (its build stamp says ``"fmi": 3``: comanip_fmu_support.FMI_VERSION), into the
``fmi3`` folder beside the FMI 2.0 ones (``fmi_dir``).  The bridge is FMI 2.0 only.

On Linux the FMU's binary is comanip's FMI shim (``fmus/native``, compiled here
with the C compiler) in front of pythonfmu's wrapper, which moves to
``binaries/linux64/<id>.pythonfmu.so``: the shim returns fmi2Error for calls in
which the slave logged an error, and loads libpython in hosts without Python; it
checks the host's calls against the FMU's GUID and variables, from
``resources/comanip_fmi2_table.txt`` (written here from the modelDescription).
"""

import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from comanip.plant.errors import Error

from . import FMU_SOURCES, SSP_DIR
from .files import write_atomic

__all__ = ["FmuSpec", "FMU_SPECS", "FMI3_MODELS", "FMI_VERSIONS", "DEFAULT_FMU_DIR", "default_fmu_dir", "fmi_dir",
           "build_fmus", "build_fmu", "fmu_paths", "find_fmu", "shim_command", "fmi2_table", "fmi3_table", "BuildError",
           "check_kind"]


def check_kind(folder, names, native, option="out_dir"):
    """UserError (naming ``option`` as the caller spells it) if ``folder`` holds one of ``names`` (``<name>.fmu``)
    built as the other kind of FMU (pythonfmu vs native twin: the same file names): one kind never replaces the
    other's FMUs in one output folder (``comanip build [--native] --out``)."""
    from .errors import UserError

    for name in names:
        path = Path(folder) / f"{name}.fmu"
        try:
            with zipfile.ZipFile(path) as z:
                stamp = json.loads(z.read("resources/comanip_build.json"))
        except (OSError, KeyError, ValueError, zipfile.BadZipFile):
            continue  # absent, or not comanip's: the writer's rule decides
        if bool(stamp.get("native")) != native:
            kind = ("a native twin (comanip build --native)" if stamp.get("native")
                    else "a pythonfmu FMU (comanip build)")
            raise UserError(f"{option} {folder}: {path.name} there is {kind}; give the "
                            f"{'native twins' if native else 'pythonfmu FMUs'} a folder of their own")


def default_fmu_dir(environ=os.environ):
    """Where built FMUs go: $COMANIP_FMU_DIR, else the user cache ($XDG_CACHE_HOME or ~/.cache)/comanip/fmus."""
    if environ.get("COMANIP_FMU_DIR"):
        return Path(environ["COMANIP_FMU_DIR"]).expanduser()
    cache = environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(cache).expanduser() / "comanip" / "fmus"


DEFAULT_FMU_DIR = default_fmu_dir()
STAMP = "resources/comanip_build.json"


class BuildError(Error, RuntimeError):
    pass


@dataclass(frozen=True)
class FmuSpec:
    model_identifier: str
    script: str
    packages: tuple  # what it carries in comanip_private/: package folders, or single modules ("pkg/mod.py")
    variable_step: bool  # canHandleVariableCommunicationStepSize, truthfully
    get_set_state: bool = True  # canGetAndSetFMUstate, truthfully


FMU_SPECS = {
    "ComanipPlant": FmuSpec("ComanipPlant", "comanip_plant.py", ("plant",), True),
    "ComanipHuman": FmuSpec("ComanipHuman", "comanip_human.py", ("plant",), True),
    # the controller samples at its parameter h: another communication step is refused
    "ComanipController": FmuSpec("ComanipController", "comanip_controller.py", ("plant", "controller"), False),
    # the HIL bridge: the controller's face (its interface table), the controller on an external target
    # (hil_link: comanip v1 or DCP); the remote controller's state cannot be saved and restored
    "ComanipBridge": FmuSpec("ComanipBridge", "comanip_bridge.py",
                             ("hil_link", "controller/interface.py", "plant/faults.py", "plant/time_grid.py",
                              "plant/errors.py", "plant/xmlsafe.py"),
                             False, False),
}

FMI_VERSIONS = (2, 3)
FMI3_MODELS = ("ComanipPlant", "ComanipHuman", "ComanipController")  # the FMUs that are also built for FMI 3.0


def fmi_dir(out_dir, fmi=2):
    """Where the FMUs of FMI version ``fmi`` go in the FMU folder ``out_dir``: itself (2), its ``fmi3`` folder (3)."""
    return Path(out_dir) if fmi == 2 else Path(out_dir) / "fmi3"


SUPPORT = "comanip_fmu_support.py"
PRIVATE = "comanip_private"  # resources/comanip_private/comanip/{plant,...}: not importable by the host by accident
PRIVATE_INIT = ('"""comanip as this FMU carries it: private copies of the sub-packages it runs, nothing else '
                '(written by comanip.orchestrator.fmu_build)."""\n')
SHIM_DIR = FMU_SOURCES / "native"  # the shim's sources, one file per job (fmi2_shim.h says which)
SHIM_SOURCES = tuple(SHIM_DIR / name for name in ("fmi2_api.c", "truthful_status.c", "load_libpython.c",
                                                   "process_exit.c", "resource_location.c", "fmi2_table.c",
                                                   "state_machine.c", "direct_path.c", "wrapper_library.c",
                                                   "folder_alias.c", "fmi_states.c"))
# what the FMI 2.0 and 3.0 shims share: load_libpython.c, process_exit.c, wrapper_library.c, folder_alias.c
# (python_host.h), and the state machine fmi_states.c (fmi_states.h)
SHARED_HEADER = SHIM_DIR / "python_host.h"
STATES_HEADER = SHIM_DIR / "fmi_states.h"
SHIM3_SOURCES = tuple(SHIM_DIR / name for name in ("fmi3_shim.c", "fmi3_table.c", "fmi_states.c",
                                                    "load_libpython.c", "process_exit.c", "wrapper_library.c",
                                                    "folder_alias.c"))
SHIM3_HEADER = SHIM_DIR / "fmi3_shim.h"
TABLE3 = "resources/comanip_fmi3_table.txt"  # the FMI 3.0 shim's table of the token and the variables (fmi3_table.c)
TABLE = "resources/comanip_fmi2_table.txt"  # the shim's table of the GUID and the variables (fmi2_table.c)
SHIM_HEADER = SHIM_DIR / "fmi2_shim.h"


def _libpython():
    """(path, soname) of the libpython this interpreter runs on; BuildError if it has none."""
    import sysconfig

    libdir, soname = sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("INSTSONAME")
    if not sysconfig.get_config_var("Py_ENABLE_SHARED") or not libdir or not soname:
        raise BuildError("this Python has no shared libpython (built without --enable-shared); "
                         "the FMU shim needs one to run in native hosts")
    return str(Path(libdir) / soname), soname


def _python_include():
    """The folder of this Python's Python.h (the shim configures the interpreter with PyConfig); BuildError if none."""
    import sysconfig

    include = Path(sysconfig.get_paths()["include"])
    if not (include / "Python.h").is_file():
        raise BuildError(f"this Python has no C headers ({include}/Python.h); the FMU shim needs them "
                         "(Debian: python3-dev, or a Python built from source)")
    return include


def shim_command(output, libpython=None, soname=None, fmi=2):
    """The compiler command that builds the shim of FMI version ``fmi`` into ``output`` (against this Python's
    libpython, or the given)."""
    import fmpy

    path, own_soname = _libpython() if libpython is None or soname is None else (None, None)
    path, soname = libpython or path, soname or own_soname
    headers = Path(fmpy.__file__).parent / "c-code"  # fmpy's copy of the FMI 2.0 and 3.0 headers
    cc = os.environ.get("CC", "cc")
    return [cc, "-shared", "-fPIC", "-O2", "-Wall", f"-I{headers}", f"-I{_python_include()}",
            f'-DCOMANIP_LIBPYTHON_PATH="{path}"', f'-DCOMANIP_LIBPYTHON_SONAME="{soname}"', "-o", str(output),
            *map(str, SHIM_SOURCES if fmi == 2 else SHIM3_SOURCES), "-ldl"]


def fmi2_table(model_description):
    """The shim's table (``fmus/native/fmi2_table.c``) of a modelDescription.xml's text: the GUID, then one line
    ``<type> <valueReference> <name>`` per variable (an Enumeration is an Integer)."""
    import xml.etree.ElementTree as ET

    root = ET.fromstring(model_description)
    lines = ["# comanip's FMI shim: this FMU's GUID and variables (orchestrator/fmu_build.py)",
             f"guid {root.get('guid')}"]
    for variable in root.iter("ScalarVariable"):
        for kind, name in (("Real", "Real"), ("Integer", "Integer"), ("Enumeration", "Integer"),
                           ("Boolean", "Boolean"), ("String", "String")):
            if variable.find(kind) is not None:
                lines.append(f"{name} {int(variable.get('valueReference'))} {variable.get('name')}")
    return "\n".join(lines) + "\n"


def fmi3_table(model_description):
    """The FMI 3.0 shim's table (``fmus/native/fmi3_table.c``) of a modelDescription.xml's text: the
    instantiationToken, then one line ``<type> <valueReference> <name>`` per variable (Float64, Int32, ...)."""
    import xml.etree.ElementTree as ET

    root = ET.fromstring(model_description)
    lines = ["# comanip's FMI 3.0 shim: this FMU's instantiationToken and variables (orchestrator/fmu_build.py)",
             f"token {root.get('instantiationToken')}"]
    variables = root.find("ModelVariables")
    for variable in variables if variables is not None else ():
        lines.append(f"{variable.tag} {int(variable.get('valueReference'))} {variable.get('name')}")
    return "\n".join(lines) + "\n"


def _compile_shim(shim, fmi):
    cmd = shim_command(shim, fmi=fmi)
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True)
    except FileNotFoundError:
        raise BuildError(f"no C compiler ({cmd[0]}) to build the FMU shim; install gcc or set CC") from None
    if proc.returncode != 0:
        errors = [line for line in proc.stderr.splitlines() if "error" in line] or proc.stderr.strip().splitlines()
        raise BuildError(f"compiling the FMU shim ({SHIM_DIR}) failed: {errors[:1]}")


# per FMI version: the wrapper's platform folder, and the name its binary gets beside the shim
_WRAPPER_BINARY = {2: ("binaries/linux64", "pythonfmu"), 3: ("binaries/x86_64-linux", "pythonfmu3")}


def _install_shim(fmu, model_identifier, workdir, fmi=2):
    """Rewrite ``fmu``: the wrapper's Linux binary (pythonfmu's, or pythonfmu3's for ``fmi`` 3) -> <id>.<wrapper>.so,
    the compiled shim (fmus/native; fmi3_shim.c for FMI 3.0) -> <id>.so, and the shim's table (TABLE, TABLE3)."""
    shim = Path(workdir) / f"{model_identifier}.so"
    _compile_shim(shim, fmi)
    folder, wrapper = _WRAPPER_BINARY[fmi]
    binary = f"{folder}/{model_identifier}.so"
    rewritten = Path(workdir) / "with_shim.fmu"
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(rewritten, "w", zipfile.ZIP_DEFLATED) as dst:
        table = (fmi2_table if fmi == 2 else fmi3_table)(src.read("modelDescription.xml"))
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == binary:
                item.filename = f"{folder}/{model_identifier}.{wrapper}.so"
            dst.writestr(item, data, compress_type=zipfile.ZIP_DEFLATED)
        dst.write(shim, binary)
        dst.writestr(TABLE if fmi == 2 else TABLE3, table, compress_type=zipfile.ZIP_DEFLATED)
    return rewritten


def _package_files(name):
    """(path in the FMU under comanip/, source path) of the sub-package ``name`` of comanip, or of one module."""
    package, _, module = name.partition("/")
    root = Path(str(resources.files(f"comanip.{package}")))
    for path in [root / module] if module else sorted(root.rglob("*.py")):
        rel = Path("comanip", package, path.relative_to(root))
        if "__pycache__" in rel.parts or rel.parts[1:3] == ("controller", "design"):
            continue
        yield rel, path


def _inputs(spec, fmi=2):
    files = [(Path("fmus") / spec.script, FMU_SOURCES / spec.script), (Path("fmus") / SUPPORT, FMU_SOURCES / SUPPORT)]
    for pkg in spec.packages:
        files.extend(_package_files(pkg))
    shim = ((*SHIM_SOURCES, SHIM_HEADER, SHARED_HEADER, STATES_HEADER) if fmi == 2
            else (*SHIM3_SOURCES, SHIM3_HEADER, SHARED_HEADER, STATES_HEADER))
    files += [(Path("fmus/native") / p.name, p) for p in shim]
    return files


def _builder_version(fmi):
    """The version of the pythonfmu (FMI 2.0) or pythonfmu3 (FMI 3.0) that builds; BuildError if not installed."""
    try:
        if fmi == 3:
            import pythonfmu3 as builder
        else:
            import pythonfmu as builder
    except ImportError:
        name = "pythonfmu3" if fmi == 3 else "pythonfmu"
        raise BuildError(f"building FMI {fmi}.0 FMUs needs {name} (pip install {name})") from None
    return builder.__version__


def content_hash(spec, fmi=2):
    h = hashlib.sha256()
    meta = [spec.model_identifier, spec.variable_step, spec.get_set_state, _builder_version(fmi),
            sys.version_info[:2], _libpython()]
    if fmi != 2:  # the FMI 2.0 FMUs' hashes stay what they were
        meta.append(fmi)
    h.update(json.dumps(meta).encode())
    for rel, path in [*_inputs(spec, fmi), (Path("orchestrator/fmu_build.py"), Path(__file__))]:  # and how we build
        h.update(str(rel).encode() + b"\0" + path.read_bytes() + b"\0")
    h.update(PRIVATE_INIT.encode())
    return h.hexdigest()


def _stamp_of(fmu):
    try:
        with zipfile.ZipFile(fmu) as z:
            return json.loads(z.read(STAMP)).get("hash")
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None


_CHILD = r"""
import json
import sys
if sys.argv[1] == "3":
    from pythonfmu3.builder import FmuBuilder
else:
    from pythonfmu.builder import FmuBuilder
script, dest, options = sys.argv[2], sys.argv[3], json.loads(sys.argv[4])
FmuBuilder.build_FMU(script, dest=dest, project_files=sys.argv[5:], **options)
"""


def _options(spec, fmi):
    """The builder's capability flags of ``spec`` (FMI 3.0 spells canGetAndSetFMUState with a capital S)."""
    state = "canGetAndSetFMUstate" if fmi == 2 else "canGetAndSetFMUState"
    return {"canHandleVariableCommunicationStepSize": spec.variable_step, state: spec.get_set_state}


def build_fmu(spec, out_dir, force=False, fmi=2):
    """Build one FMU of FMI version ``fmi`` (2 or 3) into ``out_dir``; returns (path, rebuilt)."""
    if fmi not in FMI_VERSIONS:
        raise BuildError(f"FMI version {fmi!r}: comanip builds FMI {' and '.join(map(str, FMI_VERSIONS))}")
    if fmi == 3 and spec.model_identifier not in FMI3_MODELS:
        raise BuildError(f"{spec.model_identifier} is built for FMI 2.0 only (FMI 3.0: {', '.join(FMI3_MODELS)})")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / f"{spec.model_identifier}.fmu"
    digest = content_hash(spec, fmi)
    if not force and target.exists() and _stamp_of(target) == digest:
        return target, False
    with tempfile.TemporaryDirectory(prefix="comanip_build_") as tmp:
        stage = Path(tmp) / "stage"
        stage.mkdir()
        project = []
        for rel, path in _inputs(spec, fmi):
            if rel.parts[0] == "fmus":  # the script, the support module and the shim go elsewhere
                continue
            dest = stage / PRIVATE / rel
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(path, dest)
        (stage / PRIVATE / "comanip" / "__init__.py").write_text(PRIVATE_INIT)
        project.append(str(stage / PRIVATE))
        shutil.copy2(FMU_SOURCES / SUPPORT, stage / SUPPORT)
        project.append(str(stage / SUPPORT))
        stamp = {"hash": digest, "model": spec.model_identifier}
        if fmi != 2:
            stamp["fmi"] = fmi  # comanip_fmu_support.FMI_VERSION
        (stage / "comanip_build.json").write_text(json.dumps(stamp))
        project.append(str(stage / "comanip_build.json"))
        script = stage / spec.script
        shutil.copy2(FMU_SOURCES / spec.script, script)
        built = Path(tmp) / target.name
        dest = built if fmi == 2 else Path(tmp) / "fmi3"  # pythonfmu3 takes the folder
        if fmi == 3:
            built = dest / target.name
        proc = subprocess.run(  # the script loads the staged private copies: the child needs only pythonfmu
            [sys.executable, "-c", _CHILD, str(fmi), str(script), str(dest), json.dumps(_options(spec, fmi)),
             *project],
            cwd=tmp, capture_output=True, text=True,
        )
        if proc.returncode != 0 or not built.exists():
            tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["no output"]
            raise BuildError(f"building {spec.model_identifier} from fmus/{spec.script} failed: {tail[0]}")
        if sys.platform.startswith("linux"):
            built = _install_shim(built, spec.model_identifier, tmp, fmi)
        with open(built, "rb") as f:  # through comanip's one writer: never over a link, folder or device
            write_atomic(target, lambda out: shutil.copyfileobj(f, out, 1 << 20), replace=True)
    return target, True


def build_fmus(out_dir=DEFAULT_FMU_DIR, force=False, names=None, fmi=2):
    """Build (or keep, if up to date) the FMUs of FMI version ``fmi``; returns {model_identifier: (path, rebuilt)}.

    FMI 3.0: into ``fmi_dir(out_dir, 3)``, the three models only (FMI3_MODELS).
    """
    default = FMU_SPECS if fmi == 2 else FMI3_MODELS
    return {name: build_fmu(FMU_SPECS[name], fmi_dir(out_dir, fmi), force, fmi) for name in (names or default)}


def fmu_paths(out_dir=DEFAULT_FMU_DIR, fmi=2):
    """Paths of the built FMUs of FMI version ``fmi``, building what is missing or stale."""
    return {name: path for name, (path, _) in build_fmus(out_dir, fmi=fmi).items()}


def _repository_system(base_dir):
    """True for the repository's own system: an SSD in ``ssp/``, or a System made in code (no folder)."""
    if base_dir is None:
        return True
    try:
        return Path(base_dir).resolve() == SSP_DIR.resolve()
    except (OSError, RuntimeError):
        return False


def find_fmu(base_dir, source, build=True):
    """The FMU file that a component's ``source`` names, or None.

    The path relative to ``base_dir`` (an SSD's folder) if it exists.  Else, for the
    repository's own system only (an SSD in ``ssp/``, or ``base_dir`` None: a System
    made in code), if ``source`` names one of comanip's own FMUs
    (``resources/ComanipPlant.fmu``; ``resources/fmi3/ComanipPlant.fmu``: its FMI 3.0 build;
    ``resources/native/ComanipPlant.fmu``, ``resources/native/fmi3/ComanipPlant.fmu``: its native twin,
    ``native_build``), the one ``comanip build`` (``--native``) makes: built if missing
    or stale when ``build``, otherwise only if it is there already.  Any other SSD or
    archive must bring its FMUs: nothing is looked up, or built, in the FMU cache for it.
    """
    path = Path(base_dir or ".") / source
    if path.exists():
        return path
    stem, folder = Path(source).stem, Path(source).parent
    fmi = 3 if folder.name == "fmi3" else 2  # resources/fmi3/ComanipPlant.fmu: the FMI 3.0 build
    native = (folder.parent if fmi == 3 else folder).name == "native"  # resources/native[/fmi3]/: the C twin
    known = FMI3_MODELS if fmi == 3 or native else FMU_SPECS
    if Path(source).suffix != ".fmu" or stem not in known or not _repository_system(base_dir):
        return None
    if native:
        from .native_build import native_dir, native_fmu_paths

        if build:
            return native_fmu_paths(fmi)[stem]
        built = native_dir(None, fmi) / f"{stem}.fmu"
        return built if built.exists() else None
    if build:
        return fmu_paths(DEFAULT_FMU_DIR, fmi)[stem]
    built = fmi_dir(DEFAULT_FMU_DIR, fmi) / f"{stem}.fmu"
    return built if built.exists() else None
