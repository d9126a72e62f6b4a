"""The class of a sweep point: one rule, from how its run ended and its metrics (docs/sweep.md, "Classes").

In order, the first that holds:

* ``failed``: the run did not start or stopped for any reason but a fault of the loop (a refused
  parameter, a missing FMU, a crash): nothing is known about the loop;
* ``diverged``: the loop left its bounds (the controller's |F_hat| <= 10 F_H_max or its torque bound,
  a non-finite state): the FMU stopped the run with a ``diverged`` fault;
* ``saturated``: the human was at its force limit F_max for more than ``SATURATED_SHARE`` of the
  steps: the person could not push as the loop demanded (an unstable loop held by the saturation
  looks like this: bounded, far off);
* ``growing``: the run ended, but the estimate error |F_hat - F_H| at the window ends grew over its
  end: its max over the last ``GROWTH_SPAN_S`` = 0.5 s exceeds the max over the 0.5 s before
  (``estimate_error_growth`` > ``GROWTH_RATIO``) and ``GROWTH_FLOOR_N`` (a settled error wanders
  below that): an unstable loop too slow to diverge within the horizon;
* ``unstable-predicted``: none of these, but the point's full-cycle spectral radius (``floquet_radius``,
  ``comanip design floquet`` at the point's parameters) is above 1: the run looks stable, the linearised
  loop is not -- the horizon was too short for the unstable mode to grow from its seed (a 2 s run at
  radius 137 can end quiet);
* ``stable``: none of these.

A run whose human saturated is ``saturated`` whatever its error does (a limit cycle held by the
saturation has an error growth of about 1).  A baseline run (no estimate) is never ``growing``.
The thresholds are module constants, stated in the table's metadata.
"""

from ..cosim.metrics import GROWTH_SPAN_S

__all__ = ["CLASSES", "STABLE", "UNSTABLE_PREDICTED", "SATURATED", "GROWING", "DIVERGED", "FAILED", "point_class",
           "RULE", "SATURATED_SHARE", "GROWTH_RATIO", "GROWTH_FLOOR_N", "RADIUS_STABLE"]

STABLE, SATURATED, GROWING, DIVERGED, FAILED = "stable", "saturated", "growing", "diverged", "failed"
UNSTABLE_PREDICTED = "unstable-predicted"
CLASSES = (STABLE, UNSTABLE_PREDICTED, SATURATED, GROWING, DIVERGED, FAILED)  # from the best to the worst
RADIUS_STABLE = 1.0  # a full-cycle spectral radius above this predicts an unstable loop
SATURATED_SHARE = 0.01  # of the run's steps with |F_H| at F_max on either axis
GROWTH_RATIO = 1.0
GROWTH_FLOOR_N = 0.05  # [N]
RULE = {"saturated_share": SATURATED_SHARE, "growth_span_s": GROWTH_SPAN_S, "growth_ratio": GROWTH_RATIO,
        "growth_floor_N": GROWTH_FLOOR_N, "radius_stable": RADIUS_STABLE}


def point_class(status, metrics, radius=None):
    """The class of a point whose run ended with ``status`` ('ok', 'diverged', 'failed') and gave ``metrics``;
    ``radius``: its predicted full-cycle spectral radius (None: not computed)."""
    if status == "failed":
        return FAILED
    if status == "diverged":
        return DIVERGED
    metrics = metrics or {}
    share = metrics.get("saturated_fraction")
    if share is not None and share > SATURATED_SHARE:
        return SATURATED
    growth, last = metrics.get("estimate_error_growth"), metrics.get("estimate_error_last_N")
    if growth is not None and last is not None and growth > GROWTH_RATIO and last > GROWTH_FLOOR_N:
        return GROWING
    if radius is not None and radius > RADIUS_STABLE:
        return UNSTABLE_PREDICTED
    return STABLE
