"""comanip: human-robot co-manipulation of uncertain, time-varying loads as exchangeable simulation components.

The one import name of the distribution.  The repository's top-level folders are its
sub-packages (pyproject.toml maps them, docs/code-map.md):

* ``comanip.plant``: arm + load dynamics, mass laws, the human-operator model (standard library only);
* ``comanip.controller``: the estimate/scale controller; ``comanip.controller.design`` its LMI tools;
* ``comanip.hil_link``: the hardware-in-the-loop wire protocols (standard library only);
* ``comanip.fmus``: the FMU sources (pythonfmu slave scripts, the FMI shim's C source): package data;
* ``comanip.ssp``: the system description and its parameter sets: package data;
* ``comanip.orchestrator``: the co-simulation master, SSP, the FMU build, sweeps, the command line.

The main job as a function (``comanip.orchestrator.session``, the run's library session)::

    import comanip
    outcome = comanip.simulate(mode="es", stop_time=2.0, parameters={"Controller.Phi": 2.0})
    outcome.metrics["es"]["amplification_commanded"]   # x, y: per-cycle median of mean F_R / mean F_H

Importing ``comanip`` imports nothing else (``simulate``, the errors and ``__version__`` load on first
use): the FMUs carry ``comanip.plant`` and ``comanip.controller`` and must not pull in numpy and fmpy, and
``python -m comanip`` reaches ``comanip.command``, which handles Ctrl-C from its first line, at once
(``importlib.metadata`` alone took ~20 ms, a window where a signal gave Python's own traceback).
"""

__all__ = ["__version__", "simulate", "Outcome", "Error", "UserError", "SimulationError"]

_LAZY = {"simulate": "comanip.orchestrator.session", "Outcome": "comanip.orchestrator.session",
         "Error": "comanip.plant.errors",
         "UserError": "comanip.orchestrator.errors", "SimulationError": "comanip.orchestrator.errors"}


def __getattr__(name):
    if name == "__version__":
        return _version()
    if name not in _LAZY:
        raise AttributeError(f"module 'comanip' has no attribute {name!r}")
    import importlib

    return getattr(importlib.import_module(_LAZY[name]), name)


def _version():
    from importlib import metadata

    try:
        return metadata.version("comanip")
    except metadata.PackageNotFoundError:  # run from a source tree that is not installed
        return "0+unknown"
