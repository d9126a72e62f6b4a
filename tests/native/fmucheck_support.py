"""The FMU Compliance Checker (modelica-tools/FMUComplianceChecker, ``fmuCheck.linux64``) for the tests.

Built once from the snapshots ``<shared>/vendor/FMUComplianceChecker-c704b98.tar.gz`` and
``fmi-library-2.0.3.tar.gz`` by ``<shared>/tools/build-fmucheck.sh`` into the pytest cache
(tests/vendor_build.py: keyed by the tarball's hash, under a lock, a skip naming what is missing, a
failure in CI).  It checks FMI 1.0 and 2.0 FMUs only.

``check(exe, fmu, out_dir, *options)`` runs it on one FMU (``-l 3``: warnings and errors logged) and
returns a ``Check``: its log, the counts of errors and warnings it reports in its closing summary (and of
the FMU's own warning/error messages), and the output CSV (``-o``) it wrote.
"""

import hashlib
import re
import subprocess
from dataclasses import dataclass
from pathlib import Path

from tests.native.hostrun import clean_env
from tests.vendor_build import build_snapshot, shared_dir

__all__ = ["fmucheck", "check", "Check", "SNAPSHOT"]

SNAPSHOT = "FMUComplianceChecker-c704b98"
DEBIAN = ("cmake", "make", "gcc", "g++", "git")
BUILD_TIMEOUT_S = 1800  # 2-4 minutes on two idle cores


def fmucheck(cache):
    """The path of ``fmuCheck.linux64``, built here once (see the module's docstring)."""
    tarball = shared_dir() / "vendor" / f"{SNAPSHOT}.tar.gz"
    prefix = None
    if tarball.is_file():  # build_snapshot's folder for it (the script installs into $PREFIX, not its argument)
        digest = hashlib.sha256(tarball.read_bytes()).hexdigest()[:16]
        prefix = Path(cache.mkdir(f"fmucheck-{digest}")) / "install"
    folder = build_snapshot(cache, "FMUCheck", SNAPSHOT, "build-fmucheck.sh", DEBIAN, BUILD_TIMEOUT_S,
                            env={"PREFIX": str(prefix)} if prefix else None)
    return folder / "install" / "fmuCheck.linux64"


@dataclass
class Check:
    returncode: int
    log: str
    errors: int
    warnings: int
    fmu_messages: int  # the FMU's own log messages of status warning or worse
    output: Path

    def lines(self, level):
        """The log lines of ``level`` ('ERROR', 'WARNING', 'FATAL')."""
        return [line for line in self.log.splitlines() if line.startswith(f"[{level}]")]


_CHECKER = re.compile(r"Checker reported:\s*(\d+) Warning\(s\)\s*(\d+) Error\(s\)")
_FMU = re.compile(r"FMU reported:\s*(\d+) warning\(s\) and error\(s\)")


def check(exe, fmu, out_dir, *options, timeout=600):
    """``fmuCheck.linux64 -l 3 -e LOG -o OUT -t TMP [options] FMU`` in a clean environment: a ``Check``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    log, out, tmp = out_dir / "fmucheck.log", out_dir / "fmucheck.csv", out_dir / "unpack"
    tmp.mkdir(exist_ok=True)
    cmd = [str(exe), "-l", "3", "-e", str(log), "-o", str(out), "-t", str(tmp), *map(str, options), str(fmu)]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=clean_env(), timeout=timeout)
    text = (log.read_text(errors="replace") if log.exists() else "") + proc.stderr + proc.stdout
    errors, warnings, fmu_messages = _counts(text)
    return Check(proc.returncode, text, errors, warnings, fmu_messages, out)


def _counts(text):
    """(errors, warnings, the FMU's own warning and error messages) from fmuCheck's closing summary."""
    checker, fmu = _CHECKER.search(text), _FMU.search(text)
    if checker is None or fmu is None:
        raise AssertionError(f"fmuCheck wrote no summary:\n{text[-3000:]}")
    return int(checker.group(2)), int(checker.group(1)), int(fmu.group(1))


if __name__ == "__main__":  # python -m tests.native.fmucheck_support: build into the cache the tests use
    import sys

    import pytest

    from tests.omsimulator_support import RepositoryCache

    try:
        print(fmucheck(RepositoryCache()))
    except (pytest.skip.Exception, pytest.fail.Exception) as exc:
        print(f"fmuCheck: {exc}", file=sys.stderr)
        sys.exit(1)
        sys.exit(1)
