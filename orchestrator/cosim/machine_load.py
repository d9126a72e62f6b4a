"""The machine around a paced run (``comanip run --real-time``): its load before and during the run, and the
note a run gets when its steps ran late (docs/real-time.md, "When the machine is busy").

A paced run's lateness is the machine's as much as comanip's: on a machine whose cores are busy with other
work, steps start late because the loop is not scheduled.  ``MachineLoad`` records the load averages before
and after the run and, on Linux, how many CPUs were busy on average while it ran (``/proc/stat``) and how much
of that was this process (``os.times``).  ``late_note`` reads the run's lateness fields (the same from the
Python loop and the compiled one) and says, with those figures, when more than ``LATE_SHARE`` of the steps
started more than ``LATE_BY`` of h late.
"""

import os
import time
from pathlib import Path

__all__ = ["LATE_BY", "LATE_SHARE", "MachineLoad", "late_note"]

LATE_SHARE = 0.01  # a note when more than 1 % of the steps ...
LATE_BY = 0.10  # ... start later than 10 % of the macro step h (the p99 lateness above 0.1 h)


def _load_average():
    """The 1, 5 and 15 minute load averages, or None where the system has none."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except (AttributeError, OSError):
        return None


def _cpu_jiffies(stat=Path("/proc/stat")):
    """(busy, total) clock ticks of all CPUs since boot (Linux), or None: busy is everything but idle and iowait."""
    try:
        fields = stat.read_text().split("\n", 1)[0].split()
    except OSError:
        return None
    if len(fields) < 5 or fields[0] != "cpu":
        return None
    ticks = [int(x) for x in fields[1:9]]  # user nice system idle [iowait irq softirq steal]
    idle = ticks[3] + (ticks[4] if len(ticks) > 4 else 0)
    return sum(ticks) - idle, sum(ticks)


def _own_cpu_s():
    """CPU seconds this process has used (user + system)."""
    t = os.times()
    return t.user + t.system


class MachineLoad:
    """The machine's load from its creation (just before the run) to ``finish()`` (just after)."""

    def __init__(self):
        self.before = _load_average()
        self.jiffies = _cpu_jiffies()
        self.own = _own_cpu_s()
        self.wall = time.monotonic()

    def finish(self):
        """{cpus, load_average_before, load_average_after (1, 5, 15 min), cpus_busy (the mean number of CPUs busy
        during the run, every process), cpus_busy_this_process}; a figure the system cannot give is None."""
        wall = time.monotonic() - self.wall
        own = _own_cpu_s() - self.own
        cpus = os.cpu_count()
        busy = None
        now = _cpu_jiffies()
        if self.jiffies is not None and now is not None and now[1] > self.jiffies[1] and cpus:
            busy = round(cpus * (now[0] - self.jiffies[0]) / (now[1] - self.jiffies[1]), 2)
        return {"cpus": cpus, "load_average_before": self.before, "load_average_after": _load_average(),
                "cpus_busy": busy, "cpus_busy_this_process": round(own / wall, 2) if wall > 0 else None}


def _duration(s):
    """A lateness [s] in the unit that reads: us below 1 ms, ms below 1 s, else s."""
    return f"{s * 1e6:.1f} us" if s < 1e-3 else f"{s * 1e3:.1f} ms" if s < 1.0 else f"{s:.2f} s"


def _first(values):
    return "-" if not values else f"{values[0]:.2f}"


def _cause(metrics, machine):
    """Why the steps ran late, as far as the figures tell: other processes on the CPUs, or steps longer than h."""
    busy, own = machine.get("cpus_busy"), machine.get("cpus_busy_this_process")
    others = None if busy is None or own is None else max(busy - own, 0.0)
    factor = metrics.get("real_time_factor")
    if others is not None and others >= 0.5:
        return f"other processes kept {others:.1f} CPUs busy: the machine was too busy to pace this run"
    if factor is not None and factor < 1.0:
        return f"its steps take longer than h on this machine (real-time factor {factor:.2f})"
    return "the loop was not scheduled in time"


def late_note(metrics, h, machine):
    """The note for ``metrics`` (a paced mode's metrics.json object: ``lateness_p99_s``, ``steps``, ...) of a run
    with macro step ``h`` [s] on a machine as ``MachineLoad.finish`` saw it, or None when at most LATE_SHARE of
    the steps started more than LATE_BY h late."""
    p99 = metrics.get("lateness_p99_s")
    if p99 is None or p99 <= LATE_BY * h:
        return None
    worst = metrics.get("lateness_max_s")
    busy = machine.get("cpus_busy")
    during = "" if busy is None else (f"; {busy:.1f} of {machine.get('cpus')} CPUs busy during it, "
                                      f"{machine.get('cpus_busy_this_process') or 0.0:.1f} of them this run")
    return (f"more than {LATE_SHARE:.0%} of the {metrics.get('steps')} steps started more than {LATE_BY:.0%} of h "
            f"= {LATE_BY * h * 1e6:g} us late (p99 lateness {_duration(p99)}"
            + ("" if worst is None else f", max {_duration(worst)}")
            + f"; load average {_first(machine.get('load_average_before'))} before the run, "
              f"{_first(machine.get('load_average_after'))} after{during}): {_cause(metrics, machine)}; an idle core "
              "gives real-time figures (--cpu, --rt-priority; docs/real-time.md)")
