"""What a run will do, worked out and checked before any FMU is instantiated or any file written.

Everything a caller can get wrong is found here and reported as one line
(``UserError``) naming the option or file and what is allowed: the experiment
(start, stop, step: finite, a whole number >= 1 of steps, not more than
``MAX_STEPS``), the output interval, every parameter value against its FMU's
model description (``values.check_value``), the modes, and the rule that the
controller samples at the macro step.

Parameter values are applied in this order, each over the ones before: the
FMUs' start values, the system's (its SSD and parameter sets), then the
caller's layers in order (``comanip run``: ``--ssv`` files, ``--start-values``,
``--set``; a sweep: its SSV files, ``[fixed]``, the point's axes; Python:
``parameters``); then what comanip derives: the controller's ``h`` (the macro
step, unless it was given) and its ``mode``.  The master finally tells a
controller its host delay (``Controller.delay_steps``) unless a value was
given.  Each value keeps where it came from, for messages and for metrics.json.
"""

import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

from ...plant.time_grid import MAX_STEPS_PER_CALL, STEP_RTOL, TIME_RTOL, points_in, steps_in
from ..errors import UserError
from .values import FMU_DEFAULT, Setting, check_value, parse_assignment, start_value

__all__ = ["MODES", "CLI_NAMES", "PYTHON_NAMES", "MAX_STEPS",
           "MAX_SAMPLES_PER_STEP", "MAX_TABLE_BYTES", "STEP_RTOL", "TIME_RTOL", "RunRequest",
           "Plan", "parse_duration", "check_request", "experiment", "output_every", "result_columns",
           "max_table_bytes", "check_table", "system_settings", "ssv_settings", "request_settings",
           "resolve_settings", "check_cycle_steps", "choose_modes", "check_connections", "make_plan", "whole_steps",
           "SCHEMES"]

MODES = {"es": 1, "baseline": 0}  # mode name -> Controller.mode
# RunRequest's fields as the command line names them (its flags), and as the Python API does (its keywords)
CLI_NAMES = {"mode": "--mode", "stop_time": "--stop-time", "step": "--step", "scheme": "--scheme",
             "output_every": "--output-every", "output_interval": "--output-interval", "output_file": "--output-file",
             "ssv": "--ssv", "ssp": "--ssp", "native": "--native", "out": "--out", "real_time": "--real-time",
             "late_budget": "--late-budget", "cpu": "--cpu", "rt_priority": "--rt-priority"}
PYTHON_NAMES = {key: key for key in CLI_NAMES}
SCHEMES = ("gauss-seidel", "jacobi")
MAX_STEPS = 10**9  # macro steps in one run (10^5 steps take ~2 s here)
# The result table (float64, rows x columns) is held in memory during the run: at most a quarter of the
# machine's memory and at most this (the paper scenario's 19 columns: 28 million rows, 2,800 s at every step).
MAX_TABLE_BYTES = 4 * 2**30
# The time grid's tolerances and the most fixed steps in one communication step: one rule for the FMUs and
# for these checks (plant/time_grid.py): a stop time within TIME_RTOL h of a whole number of steps is that
# number; a sampler's h lies in [step / MAX_SAMPLES_PER_STEP, step] and divides the step within STEP_RTOL.
MAX_SAMPLES_PER_STEP = MAX_STEPS_PER_CALL


@dataclass
class RunRequest:
    """What a caller asks of a run; every field optional (None: the system's own).

    ``ssv``: parameter set files applied in order; ``start_values``: (name, text) pairs
    (fmpy's form); ``set``: 'Component.parameter=value' texts; ``parameters``: {'Component.parameter':
    value} with Python values (Python callers); in that order.  ``output_interval``: seconds, a number
    or a text with a unit ('1ms').
    """

    mode: str = None  # 'es', 'baseline', 'both' (None: both, or one run without Controller.mode)
    stop_time: float = None  # [s]
    step: float = None  # macro step [s]
    scheme: str = None  # 'gauss-seidel' or 'jacobi'
    ssv: list = field(default_factory=list)
    start_values: list = field(default_factory=list)
    set: list = field(default_factory=list)
    parameters: dict = field(default_factory=dict)
    output_every: int = None  # record every N-th macro step
    output_interval: object = None
    output_file: Path = None  # the CSV of a single mode (comanip run's --output-file)
    # how messages name each field: as the caller wrote it (the CLI's flags; the Python API's keywords: PYTHON_NAMES)
    names: dict = field(default_factory=lambda: dict(CLI_NAMES))

    def name(self, key):
        """How the caller spells the field ``key`` ('stop_time' -> '--stop-time' on the command line)."""
        return self.names.get(key, key)


HOST_DELAY_SOURCE = "the master (its host delay, docs/design.md)"  # the source of the delay the scheme applies


@dataclass
class Plan:
    system: object
    start: float
    stop: float
    step: float
    n_steps: int
    every: int  # record every N-th macro step
    scheme: str
    modes: list  # 'es', 'baseline' (comanip's controller) or 'run' (a system without Controller.mode)
    csv_names: dict  # mode -> CSV file name in the output folder
    settings: dict  # 'Component.name' -> Setting: the system's and the user's values and derived ones
    fmus: dict  # component -> system.Fmu
    mode_key: str = None  # 'Controller.mode' when the system has modes
    notes: list = field(default_factory=list)  # said before the run
    ssv_files: list = field(default_factory=list)

    def parameters(self, mode):
        """{'Component.name': value} for the master in ``mode``."""
        out = {k: s.value for k, s in self.settings.items()}
        if self.mode_key is not None:
            out[self.mode_key] = MODES[mode]
        return out

    def applied(self, mode, applied_delays):
        """Every parameter value of every component in ``mode``: {'C.name': {'value', 'source'}}, defaults included."""
        out = {}
        for comp, fmu in self.fmus.items():
            for v in fmu.md.modelVariables:
                if v.causality == "parameter":
                    out[f"{comp}.{v.name}"] = {"value": start_value(v), "source": FMU_DEFAULT}
        for key, s in self.settings.items():
            out[key] = {"value": s.value, "source": s.source}
        if self.mode_key is not None:
            out[self.mode_key] = {"value": MODES[mode], "source": f"the {mode} run (--mode sets Controller.mode)"}
        for key, value in (applied_delays or {}).items():
            out[key] = {"value": value, "source": HOST_DELAY_SOURCE}
        return out

    def setting_of(self, key):
        """Where the value of ``key`` came from (for messages)."""
        s = self.settings.get(key)
        if s is not None:
            return f"{key} = {s.value!r} ({s.source})"
        comp, _, name = key.partition(".")
        fmu = self.fmus.get(comp)
        v = fmu.variables.get(name) if fmu else None
        return f"{key} = {start_value(v)!r} ({FMU_DEFAULT})" if v is not None else key


# ------------------------------------------------------------------------------------------ time


_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "ns": 1e-9}


def parse_duration(text, option):
    """'1e-3', '1 ms', '100us' -> seconds (a finite number > 0); UserError otherwise."""
    m = re.fullmatch(r"\s*([-+0-9.eEinfa]+)\s*(s|ms|us|µs|ns)?\s*", str(text))
    try:
        value = float(m.group(1)) * _UNITS[m.group(2) or "s"] if m else float("nan")
    except ValueError:
        value = float("nan")
    if not (math.isfinite(value) and value > 0):
        raise UserError(f"{option} {text}: expected a duration > 0 in seconds, e.g. 1e-3 or 1ms (units s, ms, us)")
    return value


def _finite(option, value, what):
    if value is not None and not math.isfinite(value):
        raise UserError(f"{option} {value}: must be a finite number ({what})")


def check_request(request):
    """The numbers of a request alone (before the system is read); messages name the fields as the caller does."""
    n = request.name
    _finite(n("stop_time"), request.stop_time, "seconds")
    _finite(n("step"), request.step, "seconds")
    if request.stop_time is not None and request.stop_time <= 0:
        raise UserError(f"{n('stop_time')} {request.stop_time:g}: must be > 0 s")
    if request.step is not None and request.step <= 0:
        raise UserError(f"{n('step')} {request.step:g}: must be > 0 s")
    if request.output_every is not None and request.output_every < 1:
        raise UserError(f"{n('output_every')} {request.output_every}: must be an integer >= 1 (record every N-th "
                        "step)")
    if request.mode not in (None, "both", *MODES):
        raise UserError(f"{n('mode')} {request.mode}: es, baseline or both")
    if request.scheme not in (None, *SCHEMES):
        raise UserError(f"{n('scheme')} {request.scheme}: gauss-seidel or jacobi")


def whole_steps(span, h):
    """n if ``span`` [s] is a whole number n >= 1 of ``h`` [s] (within TIME_RTOL steps), else None."""
    return points_in(span, h)


def experiment(system, shown, stop_time=None, step=None, stop_option="--stop-time", step_option="--step"):
    """(start, stop, step, n_steps): the system's DefaultExperiment with ``stop_time`` and ``step`` over it.

    ``stop_option``/``step_option``: how messages name a given stop time and step.
    """
    start = system.start_time if system.start_time is not None else 0.0
    if not math.isfinite(start):
        raise UserError(f"{shown}: DefaultExperiment startTime {start!r}: must be a finite number [s]")
    if stop_time is None and system.stop_time is not None and not math.isfinite(system.stop_time):
        raise UserError(f"{shown}: DefaultExperiment stopTime {system.stop_time!r}: must be a finite number [s]")
    if step is None and system.step_size is not None and not (math.isfinite(system.step_size)
                                                              and system.step_size > 0):
        raise UserError(f"{shown}: step size {system.step_size!r}: must be a finite number > 0 [s]")
    for option, value in ((stop_option, stop_time), (step_option, step)):
        _finite(option, value, "seconds")
    stop = stop_time if stop_time is not None else system.stop_time
    h = step if step is not None else system.step_size
    if h is None:
        raise UserError(f"{shown}: the system has no step size: give {step_option} H [s]")
    if stop is None:
        raise UserError(f"{shown}: the system has no stop time: give {stop_option} S [s]")
    if h <= 0:
        raise UserError(f"{step_option} {h:g}: must be > 0 s")
    stop_from = stop_option if stop_time is not None else f"{shown}: stopTime"
    step_from = step_option if step is not None else f"{shown}: step size"
    if stop <= start:
        raise UserError(f"{stop_from} {stop:g}: must be after the start time {start:g} s")
    if h > stop - start:
        raise UserError(f"{step_from} {h:g} s is longer than the run ({stop_from} {stop:g} s, from {start:g} s)")
    if (stop - start) / h > MAX_STEPS:
        given = [f"{o} {v:g}" for o, v in ((stop_option, stop_time), (step_option, step)) if v is not None]
        culprit = " with ".join(given) if given else f"{shown}: stopTime {stop:g} with step size {h:g}"
        raise UserError(f"{culprit}: {(stop - start) / h:.3g} steps of h = {h:g} s from {start:g} s to {stop:g} s, "
                        f"more than {MAX_STEPS:.0e} (fewer steps: a shorter stop time or a longer step)")
    n = whole_steps(stop - start, h)
    if n is None:
        lower = start + math.floor((stop - start) / h) * h
        raise UserError(f"{stop_from} {stop:g}: the run must last a whole number of steps h = {h:g} s from "
                        f"{start:g} s (e.g. {lower:g} or {lower + h:g})")
    return start, stop, h, n


def result_columns(fmus):
    """The columns of a run's result table: time, and every Real, Integer and Boolean output of every FMU
    (the master records them all; ``fmus``: {component: system.Fmu})."""
    return 1 + sum(1 for f in fmus.values() for v in f.md.modelVariables
                   if v.causality == "output" and v.type in ("Real", "Integer", "Boolean"))


def max_table_bytes():
    """How large a run's result table may be [bytes]: a quarter of this machine's memory, at most MAX_TABLE_BYTES."""
    try:
        memory = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, OSError, ValueError):
        memory = 4 * MAX_TABLE_BYTES
    return min(MAX_TABLE_BYTES, memory // 4)


def _bytes(n):
    return f"{n / 2**30:.3g} GiB" if n >= 2**30 else f"{n / 2**20:.3g} MiB"


def check_table(n_steps, every, columns, stop_from, every_option="--output-every"):
    """UserError if the result table of a run (float64, one row per recorded step and the last) would need more
    memory than ``max_table_bytes()``; ``stop_from`` names the run's length as the user gave it, ``every_option``
    the option that records every N-th step (None: there is none)."""
    rows = (n_steps - 1) // every + 2
    need, limit = rows * columns * 8, max_table_bytes()
    if need > limit:
        fewer = f"record fewer rows ({every_option} N, now {every}) or " if every_option else ""
        raise UserError(f"{stop_from}: the result table would need {rows:.4g} rows x {columns} columns x 8 bytes = "
                        f"{_bytes(need)}, more than {_bytes(limit)} (a quarter of this machine's memory, at most "
                        f"{_bytes(MAX_TABLE_BYTES)}): {fewer}shorten the run")


def output_every(every, interval, step, n_steps, names=None):
    """Record every N-th macro step: ``every`` (--output-every N), or ``interval`` (--output-interval, seconds).

    ``names``: how messages name the two ({'output_every': ..., 'output_interval': ...}; default the CLI's flags).
    """
    names = names or CLI_NAMES
    by_every, by_interval = names["output_every"], names["output_interval"]
    if interval is not None:
        seconds = parse_duration(interval, by_interval)
        k = whole_steps(seconds, step)
        if k is None:
            raise UserError(f"{by_interval} {interval}: must be a whole multiple of the step "
                            f"h = {step:g} s (or use {by_every} N steps)")
        if k > n_steps:
            raise UserError(f"{by_interval} {interval}: longer than the run ({n_steps} steps of "
                            f"{step:g} s); to record every N-th step use {by_every} N")
        if every is not None and every != k:
            raise UserError(f"{by_interval} {interval} is {k} steps, {by_every} {every}: give one of them")
        every = k
    every = every or 1
    if every > n_steps:
        raise UserError(f"{by_every} {every}: more than the run's {n_steps} steps")
    return every


# ------------------------------------------------------------------------------------------ values


def system_settings(system, shown, show=str):
    """{'C.name': Setting} of the system's own parameters; the source is the parameter set that gave each."""
    from ..system.ssv import read_ssv

    origin = {}
    for src in system.parameter_sources:
        path = Path(system.base_dir or ".") / src
        try:
            values = read_ssv(path)
        except Exception:  # read_ssd read it already; a second read only labels the values
            continue
        for key, value in values.items():
            if key in system.parameters and system.parameters[key] == value:
                origin[key] = show(str(path))
    out = {}
    for key, value in system.parameters.items():
        comp = key.partition(".")[0]
        if comp not in system.components:
            raise UserError(f"{shown}: parameter binding {key!r} names no component "
                            f"({', '.join(system.components)})")
        out[key] = Setting(value, origin.get(key, shown))
    return out


def ssv_settings(system, path, option="--ssv"):
    """{'C.name': Setting} of a parameter set file (``option`` names it in messages), typed by the system."""
    from ..system.parameters import check_types
    from ..system.ssd import SSPError
    from ..system.ssv import SSVError, read_ssv
    from ..system.xmlsafe import UnsafeXML, file_kind

    path = Path(path)
    if not path.is_file():
        why = "no such file" if not path.exists() else f"{file_kind(path.stat().st_mode)}, not a regular file"
        raise UserError(f"{option} {path}: {why}")
    try:
        values = check_types(system, read_ssv(path), path)  # a Boolean for a Real is an error
    except (OSError, SSVError, SSPError, UnsafeXML, UnicodeError) as exc:
        detail = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise UserError(f"{option} {path}: {detail.replace(f'{path}: ', '')}") from None
    out = {}
    for key, value in values.items():
        if key.partition(".")[0] not in system.components:
            raise UserError(f"{option} {path}: parameter {key!r} names no component of the system "
                            f"({', '.join(system.components)})")
        out[key] = Setting(value, f"{option} {path}", True)
    return out


def request_settings(request, system):
    """{'C.name': Setting} of a request: its SSV files in order, start_values, set, parameters."""
    out = {}
    for ssv in request.ssv:
        out.update(ssv_settings(system, ssv, request.name("ssv")))
    pairs = [(f"{n}={v}", f"--start-values {n} {v}", "--start-values") for n, v in request.start_values]
    pairs += [(text, f"--set {text}", "--set") for text in request.set]
    for text, source, option in pairs:
        key, value = parse_assignment(text, system, option)
        out[key] = Setting(value, source, True)
    for key, value in request.parameters.items():
        if key.partition(".")[0] not in system.components:
            raise UserError(f"parameters[{key!r}]: no component {key.partition('.')[0]!r} "
                            f"(components: {', '.join(system.components)})")
        out[key] = Setting(value, f"parameters[{key!r}]", True)
    return out


def _sampling_step(settings, fmus, step, step_given, shown, step_option="--step"):
    """The controller samples at the macro step: its h follows the run's step unless the caller gave it.

    Given by the caller (or set by the system while no step is given), h must divide the step: the
    controller takes whole multiples of its h (``StepClock``), anything else is refused before the run.
    """
    notes = []
    for comp, fmu in fmus.items():
        if not fmu.samples_at_h():
            continue
        key = f"{comp}.h"
        s = settings.get(key)
        if (s is None or not s.user) and (step_given or s is None):
            source = f"{step_option} (the controller samples at the macro step)" if step_given else \
                f"the macro step of {shown}"
            settings[key] = Setting(step, source)
            continue
        h = s.value
        if not h > 0:  # the FMU declares min 0 for a strict > 0 (FMI has no open bounds)
            raise UserError(f"{s.source}: {key} = {h!r} s: must be > 0 s (the controller's sampling step; leave "
                            f"{key} unset to have it follow {step_option})")
        if step / h > MAX_SAMPLES_PER_STEP:
            raise UserError(f"{s.source}: {key} = {h:g} s: at most {MAX_SAMPLES_PER_STEP:.0e} samples per macro "
                            f"step of {step:g} s, so h >= {step / MAX_SAMPLES_PER_STEP:g} s (leave {key} unset to "
                            f"have it follow {step_option})")
        n = steps_in(step, h)
        if n is None:
            step_from = f"{step_option} {step:g}" if step_given else f"the macro step {step:g} s of {shown}"
            raise UserError(f"{s.source}: {key} = {h:g} s does not divide {step_from}: the controller takes only "
                            f"whole multiples of its h (leave {key} unset to have it follow {step_option})")
        if n > 1:
            notes.append(f"{key} = {h:g} s ({s.source}) with a macro step of {step:g} s: the controller takes "
                         f"{n} of its steps per macro step, on inputs held over the step")
    return notes


def check_cycle_steps(settings, fmus, step):
    """A controller's cycle T [s] (its Real parameter ``T``) is at most ``MAX_STEPS`` macro steps of ``step`` [s].

    A longer cycle never completes in a run (a run has at most ``MAX_STEPS`` steps), and its count of steps does
    not fit the metrics' row indices: ``Controller.T=1e300`` raised an OverflowError after es.csv was written
    (issue 31, item 6).  Refused here, before any FMU is instantiated, naming where the value came from.
    """
    for comp, fmu in fmus.items():
        v = fmu.variables.get("T")
        if not fmu.samples_at_h() or v is None or v.causality != "parameter" or v.type != "Real":
            continue
        key = f"{comp}.T"
        s = settings.get(key)
        T = s.value if s is not None else start_value(v)
        if isinstance(T, (int, float)) and math.isfinite(T) and T / step > MAX_STEPS:
            where = s.source if s is not None else FMU_DEFAULT
            raise UserError(f"{where}: {key} = {T:g} s is {T / step:.3g} macro steps of {step:g} s, more than "
                            f"{MAX_STEPS:.0e}: a cycle that no run completes (a run has at most {MAX_STEPS:.0e} "
                            "steps)")


def resolve_settings(system, fmus, shown, layers, step, step_given, base=None, step_option="--step"):
    """(settings, notes): the system's values (``base``: ``system_settings``) with ``layers`` ({'C.name':
    Setting} each, in order) over them, every value checked against its FMU, the controller's h derived."""
    settings = dict(system_settings(system, shown) if base is None else base)
    for layer in layers:
        settings.update(layer)
    connected = {(c.end_element, c.end_connector) for c in system.connections}
    for key, s in settings.items():
        s.value = check_value(key, s, fmus[key.partition(".")[0]], connected)
    notes = _sampling_step(settings, fmus, step, step_given, shown, step_option)
    check_cycle_steps(settings, fmus, step)
    return settings, notes


def choose_modes(mode, system, settings, fmus):
    """(modes, mode_key, note) of a run: ``mode`` ('es', 'baseline', 'both', None) and a given Controller.mode.

    A system without an Integer parameter Controller.mode runs once ('run').  A Controller.mode the
    caller gave selects that mode alone (against another ``mode`` it is an error).
    """
    ctrl = fmus.get("Controller")
    v = ctrl.variables.get("mode") if ctrl is not None else None
    if v is None or v.causality != "parameter" or v.type != "Integer":
        if mode not in (None, "both"):
            raise UserError(f"--mode {mode}: the system {system.name!r} has no Controller.mode parameter; "
                            "it runs once (run.csv)")
        return ["run"], None, None
    key = "Controller.mode"
    pinned = settings.get(key)
    if pinned is not None and pinned.user:
        by_value = {1: "es", 0: "baseline"}
        chosen = by_value.get(pinned.value)
        if chosen is None:  # (the FMU's declared range is checked before)
            raise UserError(f"{pinned.source}: Controller.mode = {pinned.value!r}: allowed 0 (baseline) or 1 (es)")
        if mode not in (None, "both", chosen):
            raise UserError(f"{pinned.source} asks for the {chosen} mode, --mode {mode} for another: "
                            "give one of them (--mode sets Controller.mode: es 1, baseline 0)")
        del settings[key]  # the mode is the plan's, applied per run
        return [chosen], key, f"{pinned.source}: running the {chosen} mode only"
    settings.pop(key, None)  # the system's own value is the default that the mode replaces
    return (["es", "baseline"] if mode in (None, "both") else [mode]), key, None


def check_connections(system, fmus, shown):
    """The connection rules (``system.rules``) against the FMUs' variables; UserError naming the system file and the
    first connection that breaks one (the master would refuse it at set-up, naming no file)."""
    from ..system.rules import arrow, connection_problems
    from ..system.ssd import Connector

    variables = {comp: f.variables for comp, f in fmus.items()}

    def connector(component, name):
        v = variables.get(component, {}).get(name)
        return None if v is None else Connector(v.name, v.causality, v.type, v.unit)

    for i, c, problem in connection_problems(system, connector):
        raise UserError(f"{shown}: Connection[{i}] {arrow(c)}: {problem}")


def make_plan(request, opened, on_build=None):
    """Check everything of ``request`` on the ``OpenSystem`` and return the Plan; UserError for what is wrong.

    ``on_build(system)``: called before comanip's FMUs are built (when missing or stale).
    """
    from .system import describe_fmus

    check_request(request)
    system, shown, show = opened.system, opened.shown, opened.show
    n = request.name
    start, stop, step, n_steps = experiment(system, shown, request.stop_time, request.step, n("stop_time"), n("step"))
    every = output_every(request.output_every, request.output_interval, step, n_steps, request.names)
    scheme = request.scheme or system.scheme or "gauss-seidel"
    base = system_settings(system, shown, show)  # a binding that names no component: before anything is built
    layer = request_settings(request, system)
    fmus = describe_fmus(system, show, on_build)
    check_connections(system, fmus, shown)
    stop_from = f"{n('stop_time')} {stop:g}" if request.stop_time is not None else f"{shown}: stopTime {stop:g}"
    check_table(n_steps, every, result_columns(fmus), stop_from, n("output_every"))
    settings, notes = resolve_settings(system, fmus, shown, [layer], step, request.step is not None, base,
                                       n("step"))
    modes, mode_key, note = choose_modes(request.mode, system, settings, fmus)
    notes = ([note] if note else []) + notes
    csv_names = {m: f"{m}.csv" for m in modes}
    if request.output_file is not None:
        if len(modes) > 1:
            raise UserError(f"{n('output_file')} {request.output_file}: one CSV is one mode; add --mode es or "
                            "--mode baseline (or use --out DIR for both)")
        csv_names = {modes[0]: Path(request.output_file).name}
    return Plan(system, start, stop, step, n_steps, every, scheme, modes, csv_names, settings, fmus, mode_key,
                notes, list(request.ssv))
