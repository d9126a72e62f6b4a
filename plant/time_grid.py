"""The FMUs' time grid: when a communication point or step is a whole number of fixed steps h.

One copy of the rule for the FMUs (``fmus/comanip_fmu_support.StepClock``, which every FMU carries
with this module) and for the checks a run makes before anything starts (``orchestrator.scenario.plan``:
the stop time, ``Controller.h`` against the macro step).  docs/design.md, "Time grid", states it.

* A communication point within ``TIME_RTOL`` h of t_start + k h is t_k: hosts that add up h stay within
  it for more than 10^6 steps; a stop time within it of t_start + n h ends after n steps.
* A communication step within ``STEP_RTOL`` (relative) of n h is n steps: hosts that count time as
  t_k = t0 + k h pass t_{k+1} - t_k, which differs from h in the last bits (1e-12 h at t = 0.5 s).
* At most ``MAX_STEPS_PER_CALL`` fixed steps in one communication step (a sampler's h is at least the
  macro step / MAX_STEPS_PER_CALL).

Standard library only (the FMUs carry it).  Times and steps in seconds.
"""

# The default macro step h [s]: the paper scenario's (1e-4 s, 10 kHz), the FMUs' DefaultExperiment stepSize, the
# controller's default sampling step, and every tool's default where none is given.  One constant: it was a
# literal in ~15 places (issue 31, item 4).
MACRO_STEP = 1e-4
STEP_RTOL = 1e-9
TIME_RTOL = 1e-6
MAX_STEPS_PER_CALL = 1_000_000


def steps_in(step, h):
    """n if the communication step ``step`` [s] is a whole number n >= 1 of ``h`` [s] within STEP_RTOL, else None
    (also for a ratio that is not finite: a NaN step, 1e308 / 1e-4)."""
    ratio = step / h
    if ratio != ratio or ratio in (float("inf"), float("-inf")):
        return None
    n = int(round(ratio))
    return n if n >= 1 and abs(step - n * h) <= STEP_RTOL * n * h else None


def points_in(span, h):
    """n if the span ``span`` [s] from a communication point ends within TIME_RTOL h of n >= 1 further points."""
    n = int(round(span / h))
    return n if n >= 1 and abs(span - n * h) <= TIME_RTOL * h else None
