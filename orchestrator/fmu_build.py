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

from . import FMU_SOURCES, SSP_DIR

__all__ = ["FmuSpec", "FMU_SPECS", "DEFAULT_FMU_DIR", "default_fmu_dir", "build_fmus", "build_fmu", "fmu_paths",
           "find_fmu", "shim_command", "fmi2_table", "BuildError"]


def default_fmu_dir(environ=os.environ):
    """Where built FMUs go: $COMANIP_FMU_DIR, else the user cache ($XDG_CACHE_HOME or ~/.cache)/comanip/fmus."""
    if environ.get("COMANIP_FMU_DIR"):
        return Path(environ["COMANIP_FMU_DIR"]).expanduser()
    cache = environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(cache).expanduser() / "comanip" / "fmus"


DEFAULT_FMU_DIR = default_fmu_dir()
STAMP = "resources/comanip_build.json"


class BuildError(RuntimeError):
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
                             ("hil_link", "controller/interface.py", "plant/faults.py"), False, False),
}

SUPPORT = "comanip_fmu_support.py"
PRIVATE = "comanip_private"  # resources/comanip_private/comanip/{plant,...}: not importable by the host by accident
PRIVATE_INIT = ('"""comanip as this FMU carries it: private copies of the sub-packages it runs, nothing else '
                '(written by comanip.orchestrator.fmu_build)."""\n')
SHIM_DIR = FMU_SOURCES / "native"  # the shim's sources, one file per job (fmi2_shim.h says which)
SHIM_SOURCES = tuple(SHIM_DIR / name for name in ("fmi2_api.c", "truthful_status.c", "load_libpython.c",
                                                   "process_exit.c", "resource_location.c", "fmi2_table.c",
                                                   "state_machine.c", "direct_path.c"))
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


def shim_command(output, libpython=None, soname=None):
    """The compiler command that builds the shim into ``output`` (against this Python's libpython, or the given)."""
    import fmpy

    path, own_soname = _libpython() if libpython is None or soname is None else (None, None)
    path, soname = libpython or path, soname or own_soname
    fmi = Path(fmpy.__file__).parent / "c-code"
    cc = os.environ.get("CC", "cc")
    return [cc, "-shared", "-fPIC", "-O2", "-Wall", f"-I{fmi}", f"-I{_python_include()}",
            f'-DCOMANIP_LIBPYTHON_PATH="{path}"', f'-DCOMANIP_LIBPYTHON_SONAME="{soname}"', "-o", str(output),
            *map(str, SHIM_SOURCES), "-ldl"]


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


def _install_shim(fmu, model_identifier, workdir):
    """Rewrite ``fmu``: pythonfmu's linux64 binary -> <id>.pythonfmu.so, the compiled shim -> <id>.so."""
    shim = Path(workdir) / f"{model_identifier}.so"
    cmd = shim_command(shim)
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True)
    except FileNotFoundError:
        raise BuildError(f"no C compiler ({cmd[0]}) to build the FMU shim; install gcc or set CC") from None
    if proc.returncode != 0:
        errors = [line for line in proc.stderr.splitlines() if "error" in line] or proc.stderr.strip().splitlines()
        raise BuildError(f"compiling the FMU shim ({SHIM_DIR}) failed: {errors[:1]}")
    binary = f"binaries/linux64/{model_identifier}.so"
    rewritten = Path(workdir) / "with_shim.fmu"
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(rewritten, "w", zipfile.ZIP_DEFLATED) as dst:
        table = fmi2_table(src.read("modelDescription.xml"))
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == binary:
                item.filename = f"binaries/linux64/{model_identifier}.pythonfmu.so"
            dst.writestr(item, data, compress_type=zipfile.ZIP_DEFLATED)
        dst.write(shim, binary)
        dst.writestr(TABLE, table, compress_type=zipfile.ZIP_DEFLATED)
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


def _inputs(spec):
    files = [(Path("fmus") / spec.script, FMU_SOURCES / spec.script), (Path("fmus") / SUPPORT, FMU_SOURCES / SUPPORT)]
    for pkg in spec.packages:
        files.extend(_package_files(pkg))
    files += [(Path("fmus/native") / p.name, p) for p in (*SHIM_SOURCES, SHIM_HEADER)]
    return files


def content_hash(spec):
    import pythonfmu

    h = hashlib.sha256()
    meta = [spec.model_identifier, spec.variable_step, spec.get_set_state, pythonfmu.__version__,
            sys.version_info[:2], _libpython()]
    h.update(json.dumps(meta).encode())
    for rel, path in [*_inputs(spec), (Path("orchestrator/fmu_build.py"), Path(__file__))]:  # and how we build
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
from pythonfmu.builder import FmuBuilder
script, dest, options = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
FmuBuilder.build_FMU(script, dest=dest, project_files=sys.argv[4:], **options)
"""


def build_fmu(spec, out_dir, force=False):
    """Build one FMU into ``out_dir``; returns (path, rebuilt)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / f"{spec.model_identifier}.fmu"
    digest = content_hash(spec)
    if not force and target.exists() and _stamp_of(target) == digest:
        return target, False
    with tempfile.TemporaryDirectory(prefix="comanip_build_") as tmp:
        stage = Path(tmp) / "stage"
        stage.mkdir()
        project = []
        for rel, path in _inputs(spec):
            if rel.parts[0] == "fmus":  # the script, the support module and the shim go elsewhere
                continue
            dest = stage / PRIVATE / rel
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(path, dest)
        (stage / PRIVATE / "comanip" / "__init__.py").write_text(PRIVATE_INIT)
        project.append(str(stage / PRIVATE))
        shutil.copy2(FMU_SOURCES / SUPPORT, stage / SUPPORT)
        project.append(str(stage / SUPPORT))
        (stage / "comanip_build.json").write_text(json.dumps({"hash": digest, "model": spec.model_identifier}))
        project.append(str(stage / "comanip_build.json"))
        script = stage / spec.script
        shutil.copy2(FMU_SOURCES / spec.script, script)
        built = Path(tmp) / target.name
        options = {"canHandleVariableCommunicationStepSize": spec.variable_step,
                   "canGetAndSetFMUstate": spec.get_set_state}
        proc = subprocess.run(  # the script loads the staged private copies: the child needs only pythonfmu
            [sys.executable, "-c", _CHILD, str(script), str(built), json.dumps(options), *project],
            cwd=tmp, capture_output=True, text=True,
        )
        if proc.returncode != 0 or not built.exists():
            tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["no output"]
            raise BuildError(f"building {spec.model_identifier} from fmus/{spec.script} failed: {tail[0]}")
        if sys.platform.startswith("linux"):
            built = _install_shim(built, spec.model_identifier, tmp)
        tmp_target = target.with_suffix(f".fmu.tmp-{os.getpid()}")
        shutil.copy2(built, tmp_target)
        os.replace(tmp_target, target)
    return target, True


def build_fmus(out_dir=DEFAULT_FMU_DIR, force=False, names=None):
    """Build (or keep, if up to date) the FMUs; returns {model_identifier: (path, rebuilt)}."""
    return {name: build_fmu(FMU_SPECS[name], out_dir, force) for name in (names or FMU_SPECS)}


def fmu_paths(out_dir=DEFAULT_FMU_DIR):
    """Paths of the built FMUs, building what is missing or stale."""
    return {name: path for name, (path, _) in build_fmus(out_dir).items()}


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
    (``resources/ComanipPlant.fmu``), the one ``comanip build`` makes: built if missing
    or stale when ``build``, otherwise only if it is there already.  Any other SSD or
    archive must bring its FMUs: nothing is looked up, or built, in the FMU cache for it.
    """
    path = Path(base_dir or ".") / source
    if path.exists():
        return path
    stem = Path(source).stem
    if Path(source).suffix != ".fmu" or stem not in FMU_SPECS or not _repository_system(base_dir):
        return None
    if build:
        return fmu_paths()[stem]
    built = DEFAULT_FMU_DIR / f"{stem}.fmu"
    return built if built.exists() else None
