"""Numbers that say whether a run shows what the paper claims (metrics.json).

Each metric needs some columns (``REQUIRES``); for a system that lacks them (a
foreign SSD) the metric is left out and ``not_applicable`` says why.  The cycle
metrics (amplification, estimate error) also need a row at every macro step.

Amplification (eqs. 28-31: the robot's force averages Phi times the human's F_H
over a cycle T), in two kinds, each per full cycle over the cycles whose |mean F_H|
exceeds ``min_force`` [N]:

* ``amplification_commanded``: mean F_R / mean F_H, F_R the force the controller
  *commands* in its own nominal arm model (Controller.F_R_*).  With a nominal
  model off by a factor s it is Phi / s, whatever the arm really does;
* ``amplification_felt``: mean F_load / mean F_H, F_load the force the arm really
  exerted on the load, m(t) x'' - F_H from the plant's true dynamics
  (Plant.F_load_*: its mean over each step).  That is what the person is helped by.
  The plant's F_load of the step [t_k, t_k+1] is in the row of t_k+1 (it is the
  plant's output after that step; docs/design.md), so it is paired with the F_H of
  row k, the force applied over the same step.

Each is the *median* of the per-cycle ratios (robust); the mean of the per-cycle
ratios and the ratio of the means over all counted cycles are reported beside it
(``<kind>_mean_per_cycle``, ``<kind>_ratio_of_means``).  The ratio of means is
ill-conditioned when the mean force changes sign over the run (a constant 30 kg
load: 3.21 on x while every per-cycle ratio is about 3.00).
"""

import json
import math

import numpy as np
from comanip.controller.design.jsonable import jsonable

__all__ = ["REQUIRES", "AMPLIFICATIONS", "cycle_indices", "mode_metrics", "per_cycle_amplification",
           "amplification_summary", "error_growth", "GROWTH_SPAN_S", "missing_columns", "jsonable", "json_text"]

# metric -> the columns it needs (a metric is computed only when the result has all of them)
_F_H = ("Human.F_H_x", "Human.F_H_y")
_TARGET = ("Plant.x", "Plant.y", "Human.x_d", "Human.y_d")
REQUIRES = {
    "amplification_commanded": ("Controller.F_R_x", "Controller.F_R_y", *_F_H),
    "amplification_felt": ("Plant.F_load_x", "Plant.F_load_y", *_F_H),
    "estimate_error": ("Controller.F_hat_x", "Controller.F_hat_y", *_F_H),
    "peak_F_H": _F_H,
    "saturated_fraction": _F_H,
    "t_within_1cm_s": _TARGET,
    "final_error_m": _TARGET,
}
CYCLE_METRICS = ("amplification_commanded", "amplification_felt", "estimate_error")  # need a row every macro step
AMPLIFICATIONS = {"commanded": "Controller.F_R_{}", "felt": "Plant.F_load_{}"}  # kind -> the robot's force column
_ROW_OF_STEP = {"commanded": 0, "felt": 1}  # rows after the row of F_H that hold the force of the same step


def missing_columns(result, metric):
    """The columns ``metric`` needs that ``result`` lacks (empty: it applies)."""
    return [c for c in REQUIRES[metric] if c not in result.names]


def cycle_indices(result, T, T0):
    """(starts, window_ends, n_T): row indices of the full cycles' t = kT and t = kT + T0, and the rows per cycle.

    T, T0 [s].  The rows must be at every macro step.
    """
    t = result.time
    # the row spacing (the last step may be shorter in other hosts' results); T for a result of one row
    h = np.median(np.diff(t[:-1])) if len(t) > 2 else (t[-1] - t[0] if len(t) == 2 and t[-1] > t[0] else T)
    n_T, n_T0 = int(round(T / h)), int(round(T0 / h))
    full = (len(t) - 1) // n_T
    # no full cycle: no index to make (n_T beyond a C long, e.g. T = 1e300 s, would overflow np.arange's product)
    starts = np.arange(full) * n_T if full else np.zeros(0, dtype=np.int64)
    return starts, starts + n_T0, n_T


def per_cycle_amplification(result, T, T0, axis, min_force=1.0, kind="commanded", cycles=None):
    """Per full cycle with |mean F_H| > min_force [N]: (start times [s], mean F / mean F_H, mean F, mean F_H).

    ``kind``: 'commanded' (F = the controller's F_R) or 'felt' (F = the plant's F_load, module doc).
    Forces in N; the ratio is dimensionless (the paper's Phi on average, eqs. 28-31).  ``cycles``: the
    result's ``cycle_indices`` if known.
    """
    starts, _, n_T = cycles or cycle_indices(result, T, T0)
    n, shift = len(starts) * n_T, _ROW_OF_STEP[kind]
    f = result[AMPLIFICATIONS[kind].format(axis)][shift: shift + n].reshape(-1, n_T).mean(axis=1)
    fh = result[f"Human.F_H_{axis}"][:n].reshape(-1, n_T).mean(axis=1)
    keep = np.abs(fh) > min_force
    return result.time[starts][keep], f[keep] / fh[keep], f[keep], fh[keep]


def _number(x):
    """A float for JSON: + 0.0 turns -0.0 into 0.0; NaN/inf become None."""
    x = float(x) + 0.0
    return x if math.isfinite(x) else None


def amplification_summary(result, T, T0, min_force=1.0, kind="commanded", cycles=None):
    """{'amplification_<kind>': [x, y] median per cycle, '..._mean_per_cycle', '..._ratio_of_means',
    '..._cycles': [n_x, n_y], '..._min_force_N'}; None for an axis without counted cycles (dimensionless).
    ``cycles``: the result's ``cycle_indices`` if known."""
    med, mean, ratio, count = [], [], [], []
    cycles = cycles or cycle_indices(result, T, T0)
    for axis in "xy":
        _, r, f, fh = per_cycle_amplification(result, T, T0, axis, min_force, kind, cycles)
        count.append(int(len(r)))
        med.append(_number(np.median(r)) if len(r) else None)
        mean.append(_number(r.mean()) if len(r) else None)
        ratio.append(_number(f.sum() / fh.sum()) if len(r) else None)
    key = f"amplification_{kind}"
    return {key: med, f"{key}_mean_per_cycle": mean, f"{key}_ratio_of_means": ratio, f"{key}_cycles": count,
            f"{key}_min_force_N": float(min_force)}


GROWTH_SPAN_S = 0.5  # the estimate error's envelope: its max over the last span against the span before [s]


def error_growth(times, error, span=GROWTH_SPAN_S):
    """{'estimate_error_last_N': max |F_hat - F_H| at the window ends over the last ``span`` s [N],
    'estimate_error_before_N': the same over the ``span`` s before [N], 'estimate_error_growth': their ratio}:
    above 1, the error's envelope grows at the end of the run (a loop too slow to diverge within the
    horizon).  None where there is no estimate or the run is shorter than 2 ``span``."""
    none = {"estimate_error_last_N": None, "estimate_error_before_N": None, "estimate_error_growth": None}
    if error is None or len(times) < 2 or times[-1] - times[0] < 2 * span:
        return none
    end = times[-1]
    last = error[times > end - span].max()
    before = error[(times > end - 2 * span) & (times <= end - span)].max()
    return {"estimate_error_last_N": _number(last), "estimate_error_before_N": _number(before),
            "estimate_error_growth": _number(last / before) if before > 0 else None}


def mode_metrics(result, T, T0, F_max, min_force=1.0, every_step=True):
    """The metrics.json object of one run (docs/commands.md, "comanip run"; the README's claims table).

    T, T0 [s]: the controller's cycle; F_max [N]: the human's saturation; min_force [N]: cycles and
    windows with a smaller |F_H| are not counted.  ``every_step``: the rows are at every macro step
    (else the cycle metrics do not apply).  Metrics whose columns the result lacks are left out and
    named in ``not_applicable`` with the reason.
    """
    out, skipped = {}, {}
    known = []  # the result's cycle_indices, found once (the row spacing is a median over every row)

    def cycles():
        if not known:
            known.append(cycle_indices(result, T, T0))
        return known[0]

    def applies(metric):
        missing = missing_columns(result, metric)
        if missing:
            skipped[metric] = f"the system has no column {', '.join(missing)}"
        elif metric in CYCLE_METRICS and not every_step:
            skipped[metric] = "needs a row at every macro step (--output-every 1)"
        elif metric in CYCLE_METRICS and len(cycles()[0]) == 0:
            skipped[metric] = f"the run is shorter than one cycle T = {T!r} s"
        else:
            return True
        return False

    for kind in AMPLIFICATIONS:
        if applies(f"amplification_{kind}"):
            out.update(amplification_summary(result, T, T0, min_force, kind, cycles()))
    if applies("estimate_error"):
        _, ends, _ = cycles()
        fh = np.column_stack([result["Human.F_H_x"][ends], result["Human.F_H_y"][ends]])
        est = np.column_stack([result["Controller.F_hat_x"][ends], result["Controller.F_hat_y"][ends]])
        mag = np.hypot(fh[:, 0], fh[:, 1])
        keep = mag > min_force
        if np.any(est != 0.0) and keep.any():
            rel = np.hypot(*(est[keep] - fh[keep]).T) / mag[keep]
            out["estimate_error_mean"], out["estimate_error_max"] = _number(rel.mean()), _number(rel.max())
        else:  # compensation only: no estimate
            out["estimate_error_mean"] = out["estimate_error_max"] = None
        out["cycles_counted"] = int(keep.sum())
        out.update(error_growth(result.time[ends], np.hypot(*(est - fh).T) if np.any(est != 0.0) else None))
    if applies("peak_F_H"):
        out["peak_F_H"] = [_number(np.abs(result[c]).max()) for c in _F_H]
    if applies("saturated_fraction"):
        lim = F_max * (1 - 1e-9)
        sat = (np.abs(result["Human.F_H_x"]) >= lim) | (np.abs(result["Human.F_H_y"]) >= lim)
        out["saturated_fraction"] = _number(sat[:-1].mean()) if len(sat) > 1 else None
    if all([applies("t_within_1cm_s"), applies("final_error_m")]):  # the same columns: both or neither
        xd, yd = result["Human.x_d"][-1], result["Human.y_d"][-1]
        dist = np.hypot(result["Plant.x"] - xd, result["Plant.y"] - yd)
        within = np.nonzero(dist < 0.01)[0]
        out["t_within_1cm_s"] = _number(result.time[within[0]]) if len(within) else None
        out["final_error_m"] = _number(dist[-1])
    info = result.info
    out["steps"] = int(info.get("steps", len(result) - 1))
    out["wall_time_s"] = _number(info["wall_time_s"]) if "wall_time_s" in info else None
    out["real_time_factor"] = _number(info["real_time_factor"]) if "real_time_factor" in info else None
    if info.get("real_time"):  # orchestrator/cosim/realtime.py: each step's start against its deadline
        out["overruns"] = int(info.get("overruns", 0))
        out["max_lag_s"] = _number(info.get("max_lag_s", 0.0))
        for key in ("lateness_p50_s", "lateness_p99_s", "lateness_p999_s", "lateness_max_s", "late_budget_s",
                    "steps_over_budget", "fraction_over_budget"):
            if key in info:
                out[key] = _number(info[key]) if not isinstance(info[key], int) else info[key]
        if info.get("real_time_notes"):
            out["real_time_notes"] = list(info["real_time_notes"])
    if skipped:
        out["not_applicable"] = skipped
    return out


def json_text(obj):
    """Valid JSON text of ``obj`` (never a bare NaN: ``allow_nan=False`` after :func:`jsonable`)."""
    return json.dumps(jsonable(obj), indent=2, allow_nan=False) + "\n"
