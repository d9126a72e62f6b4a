"""The co-simulation side of comanip, one sub-package per concern.

* ``cosim``: the fmpy co-simulation master, the in-process closed loop, results, metrics;
* ``system``: the system description, SSP 1.0 (SSD, SSV, .ssp archives, the connection rules);
* ``hil``: hardware in the loop, the target side (``comanip target``) and the HIL system;
* ``cli``: the ``comanip`` command, one module per command, the figures;
* ``sweep``: robustness studies, many co-simulations on Dask into one table (``comanip sweep``);
* ``scenario``: a run as a library: opening a system, the parameter values and their checks, the
  plan, running it (``comanip.simulate``); ``comanip run``, ``comanip sweep`` and Python callers share it;
* ``fmu_build``: building the FMUs from ``fmus/`` and finding a component's FMU;
* ``errors``: comanip's exceptions, with fields (kind, component, call, status, time, parameter);
* ``files``: writing a file so that one that looks complete is complete.

Imports point down (``cli`` → ``sweep`` → ``scenario`` → ``hil`` → ``cosim`` → ``system``), never up.
The constants here are the package-data folders that everything else reads, found through
``importlib.resources`` (so they are the same in a source checkout and in an installed wheel).
"""

from importlib import resources
from pathlib import Path

__all__ = ["FMU_SOURCES", "SSP_DIR", "SOURCE_CHECKOUT"]


def _folder(package):
    """The folder of a package-data package (a real folder: comanip is never imported from a zip)."""
    return Path(str(resources.files(package)))


FMU_SOURCES = _folder("comanip.fmus")  # the slave scripts, their support module, the shim's C source
SSP_DIR = _folder("comanip.ssp")  # comanip.ssd and its parameter sets

# The git checkout this code runs from (an editable install), or None (a wheel in site-packages).
SOURCE_CHECKOUT = Path(__file__).resolve().parent.parent
if not (SOURCE_CHECKOUT / ".git").exists() or not (SOURCE_CHECKOUT / "pyproject.toml").is_file():
    SOURCE_CHECKOUT = None
