"""OMSimulator for the host tests: built once from the source snapshot, run, its results and log read.

The snapshot (``<shared>/vendor/OMSimulator-acb56d9-3rdParty-1168b8e.tar.gz``, OSMC-PL/GPL 3) is built by
``<shared>/tools/build-omsimulator.sh`` (5-13 minutes on two cores) into the pytest cache, keyed by the
tarball's hash, and reused; ``<shared>`` is ``$COMANIP_SHARED`` or ``<repo>/../shared``.  Nothing from
OMSimulator is copied into the repository.  When a prerequisite is missing the tests skip with a reason
naming what to install, or fail if ``COMANIP_REQUIRE_OPTIONAL=1`` (CI).  CI builds it before the test
command, with the same function and cache (the suite has to stay short)::

    python -m tests.omsimulator_support        # builds into .pytest_cache/d/omsimulator-<hash>, prints it

What the tests rely on (measured with this snapshot):

* the CLI's exit status is 0 for an ``.ssp`` even when a step fails: success is read from its log
  (``failures``: no ``error:`` line, no ``info: N errors``);
* results: ``--resultFile=r.mat`` is MAT v4 in OpenModelica's layout (``read_mat``), two rows per
  communication point (after the step, after the inputs were updated: ``last_per_time`` keeps the
  last), signal names ``<model>.<system>.<component>.<variable>`` (CLI, ``.ssp``),
  ``<system>.<component>.<variable>`` (Python API) or ``<variable>`` (one FMU alone);
* time: its fixed-step master adds h up (t_{k+1} = t_k + h in floating point) and clips the last
  step at the stop time (``oms_times``);
* the Python API (``PYTHONPATH=install/lib/<arch>``, needs lxml) ignores the SSD's step size (its
  default is 1e-3 s) and must be given ``setFixedStepSize``.
"""

import os
import re
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tests.vendor_build import build_snapshot

__all__ = ["Omsimulator", "omsimulator_build", "failures", "read_mat", "last_per_time", "oms_times",
           "RepositoryCache", "SNAPSHOT"]

ROOT = Path(__file__).resolve().parents[1]
SNAPSHOT = "OMSimulator-acb56d9-3rdParty-1168b8e"
DEBIAN = ("cmake", "g++", "make", "libicu-dev")
BUILD_TIMEOUT_S = 2400  # ~330 s on two idle cores, ~760 s loaded


@dataclass(frozen=True)
class Omsimulator:
    install: Path

    @property
    def cli(self):
        """The command-line tool."""
        return self.install / "bin" / "OMSimulator"

    @property
    def python_path(self):
        """The folder that holds the ``OMSimulator`` Python package (install/lib/<arch>)."""
        return next(p.parent.parent for p in sorted((self.install / "lib").glob("*/OMSimulator/__init__.py")))

    def env(self, **extra):
        """An environment for OMSimulator's processes: its Python package importable, no other PYTHON* setting."""
        env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
        env["PYTHONPATH"] = str(self.python_path)
        env.update(extra)
        return env


class RepositoryCache:
    """``pytest``'s cache folder seen without pytest (``<repo>/.pytest_cache/d/<name>``), for the build command."""

    def __init__(self, root=ROOT):
        self.root = Path(root) / ".pytest_cache" / "d"

    def mkdir(self, name):
        path = self.root / name
        path.mkdir(parents=True, exist_ok=True)
        return path


def omsimulator_build(cache):
    """The built OMSimulator snapshot (``cache``: pytest's, or ``RepositoryCache``); skip or fail if it cannot be had
    (tests/vendor_build.py)."""
    return Omsimulator(build_snapshot(cache, "OMSimulator", SNAPSHOT, "build-omsimulator.sh", DEBIAN, BUILD_TIMEOUT_S)
                       / "install")


# ---------------------------------------------------------------------------- its log and results

_ERRORS = re.compile(r"^info:\s+([0-9]+) errors", re.MULTILINE)


def failures(text):
    """The lines of OMSimulator's output that say a run failed: every ``error:`` line, an ``info: N errors`` (N > 0)."""
    bad = [line for line in text.splitlines() if line.startswith("error:")]
    bad += [m.group(0) for m in _ERRORS.finditer(text) if int(m.group(1)) > 0]
    return bad


def read_mat(path):
    """{signal: array over the rows} of a MAT v4 result in OpenModelica's layout (name, dataInfo, data_1, data_2).

    ``name`` is stored transposed (one column of characters per signal); ``dataInfo[0]`` is the block
    (1: data_1, constants; 2: data_2, one column per row), ``dataInfo[1]`` the 1-based column, negative
    for a negated alias.  The first signal is ``time``.
    """
    from scipy.io import loadmat

    m = loadmat(str(path), chars_as_strings=False)
    raw = m["name"]
    names = ["".join(raw[:, j]).rstrip("\x00 ") for j in range(raw.shape[1])]
    info, d1, d2 = m["dataInfo"], m["data_1"], m["data_2"]
    out = {}
    for j, name in enumerate(names):
        block, col = (2, 1) if j == 0 else (int(info[0, j]), int(info[1, j]))
        values = d2[abs(col) - 1, :] if block == 2 else np.full(d2.shape[1], d1[abs(col) - 1, 0])
        out[name] = -values if col < 0 else values
    return out


def last_per_time(result):
    """One row per communication point: OMSimulator writes a second one after the inputs were updated."""
    t = result["time"]
    keep = np.r_[t[1:] != t[:-1], True]
    return {name: values[keep] for name, values in result.items()}


def oms_times(stop, h):
    """OMSimulator's communication points from 0 to ``stop`` [s] at step ``h`` [s]: t_{k+1} = t_k + h added up in
    floating point, the last step clipped at ``stop`` (its fixed-step master, SystemWC::doStep)."""
    times = [0.0]
    while times[-1] < stop:
        times.append(min(times[-1] + h, stop))
    return np.array(times)


if __name__ == "__main__":  # .ci/run: build before the test command, into the cache the tests use
    import pytest

    try:
        print(omsimulator_build(RepositoryCache()).install)
    except (pytest.skip.Exception, pytest.fail.Exception) as exc:
        print(f"OMSimulator: {exc}", file=sys.stderr)
        sys.exit(1)
