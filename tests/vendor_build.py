"""Third-party sources that tests build once (``<shared>/vendor/<snapshot>.tar.gz`` with its script in
``<shared>/tools/``): DCPLib (tests/dcp_support.py), OMSimulator (tests/omsimulator_support.py).

``build_snapshot`` builds into a cache folder named by the tarball's SHA-256, under a file lock (parallel
sessions wait for one build), marked done by a ``BUILT`` file; it skips with the reason (``unavailable``:
a failure where the optional tools are required) when the snapshot or a Debian package is missing, and a
failed build fails with its log's tail.
"""

import contextlib
import fcntl
import hashlib
import os
import shutil
import subprocess
import time
from pathlib import Path

import pytest

from tests.optional import unavailable

ROOT = Path(__file__).resolve().parents[1]


def shared_dir():
    return Path(os.environ.get("COMANIP_SHARED") or ROOT.parent / "shared")


def missing_debian(packages):
    """The Debian ``packages`` not installed (all of them where there is no dpkg: not Debian, cannot tell)."""
    if shutil.which("dpkg") is None:
        return list(packages)
    return [p for p in packages if subprocess.run(["dpkg", "-s", p], capture_output=True).returncode != 0]


@contextlib.contextmanager
def file_lock(path, timeout_s, what):
    """An exclusive flock on ``path`` (waits up to ``timeout_s``), so parallel sessions take turns."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w") as fh:
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() > deadline:
                    unavailable(f"{what} is held by another test session ({path}) for more than {timeout_s:.0f} s")
                time.sleep(0.2)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _build_env(extra, folder):
    """The build scripts' environment: this one, with ``extra``, and Debian's CMake first on PATH.  A virtual
    environment may put PyPI's CMake 4 (a dependency of a dependency) before Debian's 3.25, and CMake 4 cannot
    configure fmi-library (the FMU Compliance Checker's) at all; .ci/run installs Debian's, which the scripts were
    written for.  ``folder`` gets a ``cmake`` link to it, put first on PATH."""
    env = dict(os.environ, **(extra or {}))
    debian = Path("/usr/bin/cmake")
    if debian.is_file():
        links = Path(folder) / "debian-cmake"
        links.mkdir(exist_ok=True)
        for tool in ("cmake", "ctest", "cpack"):
            link, target = links / tool, debian.with_name(tool)
            if target.is_file() and not link.exists():
                link.symlink_to(target)
        env["PATH"] = os.pathsep.join([str(links), env.get("PATH", "")])
    return env


def build_snapshot(cache, name, snapshot, script_name, debian, timeout_s, env=None):
    """The folder ``cache.mkdir('<name lower-cased>-<digest>')`` with ``snapshot`` built into it by
    ``<shared>/tools/<script_name> <folder>`` (``env``: extra environment), built here if it is not yet."""
    shared = shared_dir()
    tarball = shared / "vendor" / f"{snapshot}.tar.gz"
    script = shared / "tools" / script_name
    if not tarball.is_file() or not script.is_file():
        unavailable(f"the {name} snapshot is not there: {tarball} and {script} (set COMANIP_SHARED to the "
                    f"folder holding vendor/ and tools/)")
    digest = hashlib.sha256(tarball.read_bytes()).hexdigest()[:16]
    out = Path(cache.mkdir(f"{name.lower()}-{digest}"))
    done = out / "BUILT"
    if done.is_file():
        return out
    missing = missing_debian(debian)
    if missing:
        unavailable(f"building {name} needs Debian packages {' '.join(missing)} "
                    f"(apt-get install -y --no-install-recommends {' '.join(missing)})")
    with file_lock(out / "build.lock", timeout_s, f"the {name} build"):
        if not done.is_file():
            log = out / "build.log"
            with open(log, "w") as fh:
                try:
                    r = subprocess.run(["bash", str(script), str(out)], stdout=fh, stderr=subprocess.STDOUT,
                                       env=_build_env(env, out), timeout=timeout_s)
                except subprocess.TimeoutExpired:
                    pytest.fail(f"building {name} took more than {timeout_s} s (log: {log})")
            if r.returncode != 0:
                tail = log.read_text(errors="replace")[-1500:]
                pytest.fail(f"building {name} failed (exit {r.returncode}, log {log}):\n{tail}")
            done.write_text(digest + "\n")
    return out
