"""fmusim, the Modelica Association's reference FMI host (modelica/Reference-FMUs before "Remove fmusim").

``fmusim(cache)``: the binary ``$COMANIP_FMUSIM`` names; else ``fmusim`` on PATH; else one built here,
once, into the pytest cache from the sources of ``$COMANIP_FMUSIM_SRC`` (a checkout of
modelica/Reference-FMUs at a commit before "Remove fmusim", e.g. c8d4e6d, "Bump FMUSim GUI version to
0.0.39"), or of the snapshot ``<shared>/vendor/Reference-FMUs-<commit>.tar.gz`` (its ``fmusim``,
``include`` and ``src`` folders: ``git archive -o Reference-FMUs-c8d4e6d.tar.gz c8d4e6d fmusim include
src``; ``<shared>`` is ``$COMANIP_SHARED``, else ``../shared``), with the C compiler against Debian's
libxml2-dev, libminizip-dev and libsundials-dev (offline: the sources' CMake build downloads its
dependencies; this does not).  Without any of them the test is skipped with that reason, and fails in CI
(COMANIP_REQUIRE_OPTIONAL=1), as DCPLib's and OMSimulator's do: the snapshot is in <shared>/vendor there.
"""

import hashlib
import os
import shutil
import subprocess
from pathlib import Path

from tests.optional import c_compiler, unavailable

__all__ = ["fmusim", "FMUSIM_SOURCES"]

FMUSIM_SOURCES = (  # fmusim/CMakeLists.txt's sources (without the bundled zlib/minizip: Debian's instead)
    "../src/FMI.c", "../src/FMI1.c", "../src/FMI2.c", "../src/FMI3.c", "csv.c", "FMIUtil.c", "FMIEuler.c",
    "FMICVode.c", "FMIModelDescription.c", "FMIRecorder.c", "FMIZip.c", "FMISimulation.c", "FMIStaticInput.c",
    "FMI1CSSimulation.c", "FMI1MESimulation.c", "FMI2CSSimulation.c", "FMI2MESimulation.c", "FMI3CSSimulation.c",
    "FMI3MESimulation.c", "fmusim.c", "miniunzip.c", "../src/structured_variable_name.tab.c",
    "../src/structured_variable_name.yy.c",
)
HEADERS = ("/usr/include/libxml2/libxml/parser.h", "/usr/include/minizip/unzip.h", "/usr/include/cvode/cvode.h")
HOW = ("set COMANIP_FMUSIM to an fmusim binary, or COMANIP_FMUSIM_SRC to a modelica/Reference-FMUs checkout "
       "before the commit 'Remove fmusim' (e.g. c8d4e6d), or put its snapshot at <shared>/vendor/"
       "Reference-FMUs-<commit>.tar.gz (git archive ... fmusim include src); built here against Debian's "
       "libxml2-dev, libminizip-dev, libsundials-dev")


def _vendor_sources(cache):
    """The folder the newest ``<shared>/vendor/Reference-FMUs-*.tar.gz`` is extracted to (once), or None."""
    import tarfile

    from tests.vendor_build import shared_dir

    tarballs = sorted((shared_dir() / "vendor").glob("Reference-FMUs-*.tar.gz"))
    if not tarballs:
        return None
    tarball = tarballs[-1]
    digest = hashlib.sha256(tarball.read_bytes()).hexdigest()[:16]
    folder = Path(cache.mkdir(f"reference-fmus-{digest}"))
    if not (folder / "fmusim" / "fmusim.c").is_file():
        with tarfile.open(tarball) as tar:
            tar.extractall(folder, filter="data")
    return str(folder)


def fmusim(cache):
    """The path of a working fmusim (see the module's docstring); skip or fail naming what to provide."""
    given = os.environ.get("COMANIP_FMUSIM") or shutil.which("fmusim")
    if given:
        return Path(given)
    src = os.environ.get("COMANIP_FMUSIM_SRC") or _vendor_sources(cache)
    if not src:
        # required in CI, as DCPLib and OMSimulator are: <shared>/vendor holds the Reference-FMUs snapshot
        unavailable(f"no fmusim: {HOW}")
    folder = Path(src) / "fmusim"
    if not (folder / "fmusim.c").is_file():
        unavailable(f"COMANIP_FMUSIM_SRC={src} has no fmusim/fmusim.c (a checkout from after 'Remove fmusim'?); "
                    f"{HOW}")
    missing = [h for h in HEADERS if not Path(h).is_file()]
    if missing:
        unavailable(f"building fmusim needs {', '.join(missing)} (apt-get install -y libxml2-dev libminizip-dev "
                    "libsundials-dev)")
    digest = hashlib.sha256(b"".join((folder / s).read_bytes() for s in FMUSIM_SOURCES)).hexdigest()[:16]
    out = Path(cache.mkdir(f"fmusim-{digest}")) / "fmusim"
    if not out.is_file():
        cmd = [c_compiler(), "-O2", "-w", "-I.", "-I../include", "-I/usr/include/libxml2", "-I/usr/include/minizip",
               '-DFMUSIM_VERSION="reference-fmus"',
               "-DSUN_COMM_NULL=NULL",  # Debian's SUNDIALS 6: SUNContext_Create takes a plain pointer
               *FMUSIM_SOURCES, "-o", str(out) + ".tmp", "-lxml2", "-lminizip", "-lz", "-lsundials_cvode",
               "-lsundials_nvecserial", "-ldl", "-lm"]
        proc = subprocess.run(cmd, cwd=folder, capture_output=True, text=True)
        if proc.returncode != 0:
            raise AssertionError(f"building fmusim from {folder} failed:\n{proc.stderr[-2000:]}")
        os.replace(str(out) + ".tmp", out)
    return out


if __name__ == "__main__":  # python -m tests.native.fmusim_support (.ci/run): build into the cache the tests use
    import sys

    import pytest

    from tests.omsimulator_support import RepositoryCache

    try:
        print(fmusim(RepositoryCache()))
    except (pytest.skip.Exception, pytest.fail.Exception) as exc:
        print(f"fmusim: {exc}", file=sys.stderr)
        sys.exit(1)
