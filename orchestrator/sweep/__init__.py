"""Robustness studies: many co-simulations over the axes of a spec, on Dask, into one table.

* ``spec``: the TOML spec and the points it spans (standard library only);
* ``worker``: one point on a Dask worker (``run_point``) and the plugin that brings the system there;
* ``table``: the journal while a sweep runs, the Parquet/CSV table, resume;
* ``runner``: preparing the points and running them on a LocalCluster or an existing cluster;
* ``plot``: heat maps, curves with bands, the stability boundary;
* ``bench``: points per second on 1 and 2 workers (``python -m comanip.orchestrator.sweep.bench``).

The command is ``comanip sweep`` (``orchestrator/cli/sweep.py``); the format and the behaviour
are in ``docs/sweep.md``.  Imports: ``cosim`` and ``system`` below, never ``cli`` or ``hil``.
"""

__all__ = ["spec", "worker", "table", "runner", "plot"]
