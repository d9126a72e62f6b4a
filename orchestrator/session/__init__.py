"""The run as a library session: one home for what a run owns (docs/design.md, "The run session").

* ``session``: ``Session`` (one run: the request checked, the output folder, the per-mode loop, metrics
  and provenance, partial results and what is kept on failure or a signal, the figures), its ``Outcome``,
  its ``Report``, and ``run_mode``, the one loop that loads, steps and frees a co-simulation;
* ``simulate``: ``comanip.simulate``, the session without an output folder;
* ``outputs``: the output folder and its rule (a folder that shows the files of one run, never losing a user's);
* ``provenance``: where a run's results came from (version, commit, host, hashes);
* ``stops``: Ctrl-C and SIGTERM, acted on only where it is safe;
* ``plots``: the figures (the paper's Figs. 6-8, mass and amplification).
"""

from .session import Outcome, Report, Session, run_mode
from .simulate import simulate

__all__ = ["Session", "Outcome", "Report", "run_mode", "simulate"]
