"""Co-simulation: run the system and measure what a run shows.

* ``master``: the fixed-step fmpy master (Gauss-Seidel or Jacobi) over a System's FMUs;
* ``closed_loop``: the same sampled-data system in-process, without FMI (the yardstick);
* ``results``: a run's columns and rows, CSV in and out;
* ``metrics``: the numbers of metrics.json (amplification, estimate error, saturation, ...);
* ``bench``: ``python -m comanip.orchestrator.cosim.bench``, µs per macro step and real-time factor.

The timing contract they share is ``docs/design.md``.
"""
