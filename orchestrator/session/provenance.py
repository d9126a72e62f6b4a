"""Where a run's results came from: version and commit of comanip, the command, the host (metrics.json provenance)."""

import datetime
import hashlib
import os
import platform
import subprocess
import sys
import uuid

from .. import SOURCE_CHECKOUT

__all__ = ["comanip_version", "git_commit", "host_info", "sha256", "now", "new_run_id"]


def comanip_version():
    """The installed distribution's version (None if comanip is not installed)."""
    from importlib import metadata

    try:
        return metadata.version("comanip")
    except metadata.PackageNotFoundError:
        return None


def git_commit(root=SOURCE_CHECKOUT):
    """{'commit': hex, 'dirty': bool} of the source tree this code runs from; None when it is not a git checkout."""
    if root is None or not (root / ".git").exists():
        return None

    def git(*args):
        return subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, timeout=10,
                              stdin=subprocess.DEVNULL)

    try:
        head = git("rev-parse", "HEAD")
        if head.returncode != 0:
            return None
        status = git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return None
    return {"commit": head.stdout.strip(), "dirty": bool(status.stdout.strip()) if status.returncode == 0 else None}


def version_text():
    """'comanip 0.1.0 (git 1a2b3c4d, modified)' for --version."""
    version = comanip_version() or "(not installed)"
    git = git_commit()
    if git is None:
        return f"comanip {version}"
    return f"comanip {version} (git {git['commit'][:12]}{', modified' if git['dirty'] else ''})"


def host_info():
    """Python, platform, CPU count and load average of this machine."""
    try:
        load = list(os.getloadavg())
    except (OSError, AttributeError):
        load = None
    return {"python": sys.version.split()[0], "implementation": platform.python_implementation(),
            "executable": sys.executable, "platform": platform.platform(), "machine": platform.machine(),
            "cpu_count": os.cpu_count(), "load_average_1_5_15_min": load}


def sha256(path):
    """Hex SHA-256 of a file's content (None if it cannot be read)."""
    h = hashlib.sha256()
    try:
        with open(path, "rb") as f:
            for chunk in iter(lambda: f.read(1 << 20), b""):
                h.update(chunk)
    except OSError:
        return None
    return h.hexdigest()


def now():
    """The local time with its UTC offset, ISO 8601 to the millisecond."""
    return datetime.datetime.now().astimezone().isoformat(timespec="milliseconds")


def new_run_id():
    return uuid.uuid4().hex
