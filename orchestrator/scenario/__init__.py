"""A run's request as a library: opening a system, the parameter values and every check of them, the plan.

``comanip run``, ``comanip sweep`` and Python callers share this package; the run
itself is the library session's (``orchestrator.session``), the command line only
parses and prints.

* ``system``: ``open_system`` (an SSD, an .ssp archive, comanip's own) and ``describe_fmus``;
* ``values``: a value from text, and ``check_value`` against its FMU (type, 32-bit Integers, min/max);
* ``plan``: the experiment, the precedence of values, the controller's h, the modes: ``make_plan``;
* ``run``: a plan's options for the master and the metrics of a result (``run_metrics``).
"""

from .plan import MODES, Plan, RunRequest, make_plan
from .run import cycle_settings, run_metrics
from .system import Fmu, OpenSystem, describe_fmus, open_system
from .values import Setting, check_value

__all__ = ["MODES", "Plan", "RunRequest", "make_plan", "cycle_settings", "run_metrics",
           "Fmu", "OpenSystem", "describe_fmus", "open_system", "Setting", "check_value"]
