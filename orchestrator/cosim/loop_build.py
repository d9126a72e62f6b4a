"""The compiled stepping loop's shared library (c/stepping_loop.c): built once into the FMU cache, loaded with ctypes.

Built like the native twins' binaries for this machine (``native_platforms``): ``$CC`` if set, else ``cc`` on
PATH, else Zig's C compiler (``pip install ziglang``), with ``-std=c99 -O2 -ffp-contract=off`` (no fused
multiply-add: docs/native-twins.md, "Bit for bit").  The library goes to ``<FMU folder>/loop/`` under a name
made of a hash of its sources and the compiler command, so a changed source or compiler is another file and a
built one is never rebuilt.  Where no compiler works, ``library()`` returns None and the reason
(``unavailable()``): the master then runs the Python loop and says so once (``CoSimulation``).
POSIX only (Linux, macOS): on Windows the Python loop runs.
"""

import ctypes
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

__all__ = ["LOOPS", "SOURCE_DIR", "library", "unavailable", "compiler_command", "library_path"]

LOOPS = ("python", "compiled")  # the master's step loops (docs/design.md, "The stepping loop")
SOURCE_DIR = Path(__file__).parent / "c"
SOURCES = ("stepping_loop.c", "stepping_loop.h")
FLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-fPIC", "-shared")

_loaded = {}  # library path -> (CDLL or None, reason)


def compiler_command():
    """The C compiler as a command list: $CC, else cc on PATH, else Zig's (``python -m ziglang cc``), else None."""
    if os.environ.get("CC"):
        return os.environ["CC"].split()
    if shutil.which("cc"):
        return ["cc"]
    try:
        from importlib.metadata import PackageNotFoundError, version

        version("ziglang")
    except PackageNotFoundError:
        return None
    return [sys.executable, "-m", "ziglang", "cc"]


def library_path(compiler):
    """Where the library built by ``compiler`` goes: the FMU folder's loop/, named by a hash of what goes in."""
    from ..fmu_build import default_fmu_dir

    digest = hashlib.sha256()
    for name in SOURCES:
        digest.update((SOURCE_DIR / name).read_bytes())
    digest.update(repr((compiler, FLAGS)).encode())
    suffix = ".dylib" if sys.platform == "darwin" else ".so"
    return default_fmu_dir() / "loop" / f"stepping_loop-{digest.hexdigest()[:16]}{suffix}"


def _build(compiler, target):
    """Compile the library into ``target`` (written atomically); the reason as a string if it cannot be."""
    from ..files import write_atomic

    with tempfile.TemporaryDirectory(prefix="comanip_loop_") as tmp:
        out = Path(tmp) / target.name
        cmd = [*compiler, *FLAGS, f"-I{SOURCE_DIR}", "-o", str(out), str(SOURCE_DIR / "stepping_loop.c")]
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True)
        except OSError as exc:
            return f"no C compiler ({compiler[0]}: {exc.strerror or exc})"
        if proc.returncode != 0 or not out.is_file():
            lines = [line for line in proc.stderr.splitlines() if "error" in line] or proc.stderr.splitlines()
            return f"{' '.join(compiler)} failed: {(lines or ['no output'])[0]}"
        target.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(target, out.read_bytes())
    return None


def library():
    """(the loaded library, None) or (None, why it is not there): built on first use in this cache."""
    if sys.platform == "win32":
        return None, "the compiled loop is built for POSIX systems (Linux, macOS) only"
    compiler = compiler_command()
    if compiler is None:
        return None, "no C compiler (no $CC, no cc on PATH, no ziglang: pip install ziglang)"
    path = library_path(compiler)
    if path in _loaded:
        return _loaded[path]
    why = None
    if not path.is_file():
        try:
            why = _build(compiler, path)
        except OSError as exc:
            why = f"cannot write {path}: {exc}"
    lib = None
    if why is None:
        try:
            lib = _declare(ctypes.CDLL(str(path)))
        except OSError as exc:
            why = f"cannot load {path}: {exc}"
    _loaded[path] = (lib, why)
    return _loaded[path]


def unavailable():
    """Why the compiled loop cannot run here, or None."""
    return library()[1]


def _declare(lib):
    from .compiled import CL_ABI, ClOp, ClRun

    if lib.comanip_loop_abi() != CL_ABI:
        raise OSError("its layout is not this comanip's (a stale build)")
    lib.comanip_loop_run.argtypes = [ctypes.POINTER(ClOp), ctypes.c_size_t, ctypes.POINTER(ClRun),
                                     ctypes.c_int64, ctypes.c_int64, ctypes.c_int]
    lib.comanip_loop_run.restype = ctypes.c_int
    lib.comanip_loop_catch_signals.argtypes = [ctypes.c_int]
    lib.comanip_loop_signal.restype = ctypes.c_int
    return lib


_said = set()


def say_once(text):
    """``text`` on stderr, once per process (the fallback to the Python loop is said once, not per run)."""
    if text not in _said:
        _said.add(text)
        print(f"comanip: {text}", file=sys.stderr)


def choose_loop(requested, instances):
    """(loop, reason): which step loop runs a system of ``instances`` (``_Instance``), asked for ``requested``.

    docs/design.md, "The stepping loop": the compiled loop where every FMU is native (none needs an execution
    tool, as pythonfmu's FMUs do) unless ``requested`` is "python"; else the Python loop, the reason said.
    Whether the compiled loop can be built here is the caller's next question (``library``).
    """
    from ..errors import SETUP, SimulationError

    if requested not in (None, *LOOPS):
        raise SimulationError(f"loop {requested!r}: python or compiled", kind=SETUP)
    if requested == "python":
        return "python", "asked for"
    tooled = [inst.name for inst in instances if inst.md.coSimulation.needsExecutionTool]
    if tooled:
        return "python", f"pythonfmu FMUs among them ({', '.join(tooled)}): their Python runs in this interpreter"
    return "compiled", "asked for" if requested == "compiled" else "every FMU is native"
