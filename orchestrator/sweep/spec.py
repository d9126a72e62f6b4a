"""The sweep spec (TOML, ``docs/sweep.md``): what to run, the axes, and the points they span.

Standard library only (and comanip's errors and safe file reading).  ``load_spec(path)`` reads and checks
the file's shape (every error is a ``SpecError``: one line naming the file and the key);
``Spec.points()`` lists the points, each a dict {axis name: value}, in a fixed
order: the grid and list axes' Cartesian product (the first axis slowest),
each combined with the ``n`` joint samples of the sampled axes (Latin hypercube
or uniform random, seeded, so a spec always spans the same points).
``Spec.assignments(point, base)`` turns a point into the parameter values it
sets, and ``check_against(system)`` checks the names against a system.
"""

import hashlib
import json
import math
import random
from dataclasses import dataclass, field
from pathlib import Path

from ..cosim.loop_build import LOOPS
from ..errors import UserError
from .table import BOOKKEEPING

__all__ = ["SpecError", "EXAMPLE_SPEC", "Axis", "Spec", "load_spec", "parse_spec", "SETTING_AXES", "MODES", "SCHEMES",
           "MAX_POINTS", "MAX_SPEC_BYTES"]

MODES = {"es": 1, "baseline": 0}  # mode name -> Controller.mode
SCHEMES = ("gauss-seidel", "jacobi")
SETTING_AXES = {"mode": tuple(MODES), "scheme": SCHEMES}  # axes over a run setting, not a parameter
MAX_POINTS = 1_000_000
# the worked example (docs/sweep.md), installed with the package: comanip sweep --example
EXAMPLE_SPEC = Path(__file__).with_name("sweep-model-error.toml")
MAX_SPEC_BYTES = 16 * 2**20
TOP_KEYS = {"system", "ssv", "mode", "scheme", "stop_time", "step", "fixed", "axis", "sampling", "loop"}
AXIS_KEYS = {"name", "values", "grid", "range", "scale", "set", "description"}
GRID_KEYS = {"start", "stop", "num", "spacing"}
SAMPLING_KEYS = {"method", "n", "seed"}
SAMPLING_METHODS = ("lhs", "random")


class SpecError(UserError):
    """A malformed sweep spec; the message names the file and the key."""


def _toml():
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib
    return tomllib


def _number(value, where, integer=False):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SpecError(f"{where}: {value!r} is not a number")
    if not math.isfinite(value):
        raise SpecError(f"{where}: {value!r} is not finite")
    if integer and not isinstance(value, int):
        raise SpecError(f"{where}: {value!r} is not an integer")
    return value


def _is_parameter_name(name):
    comp, dot, par = name.partition(".")
    return bool(comp and dot and par and "." not in par)


@dataclass
class Axis:
    """One axis.  ``kind``: 'values' (a list or a grid) or 'range' (sampled, [low, high]).

    ``targets``: the parameters it sets: itself if its name is ``Component.parameter``;
    ``scale`` targets get their base value times the axis value, ``set`` targets the value.
    """

    name: str
    kind: str
    values: tuple = ()
    low: float = None
    high: float = None
    scale: tuple = ()
    set: tuple = ()
    description: str = None

    @property
    def setting(self):
        return self.name in SETTING_AXES

    @property
    def targets(self):
        direct = (self.name,) if _is_parameter_name(self.name) and not (self.scale or self.set) else ()
        return direct + tuple(self.set) + tuple(self.scale)


@dataclass
class Spec:
    path: Path
    system: Path = None  # an .ssd or .ssp (None: the repository's ssp/comanip.ssd)
    ssv: list = field(default_factory=list)
    mode: str = "es"
    scheme: str = "gauss-seidel"
    stop_time: float = None  # s (None: the system's)
    step: float = None  # s (None: the system's)
    loop: str = None  # python | compiled (None: compiled where every FMU is native); the results are the same bits
    fixed: dict = field(default_factory=dict)
    axes: list = field(default_factory=list)
    method: str = None  # sampling: lhs | random
    n: int = None
    seed: int = 0
    text: str = ""

    # ------------------------------------------------------------------ points
    @property
    def grid_axes(self):
        return [a for a in self.axes if a.kind == "values"]

    @property
    def sampled_axes(self):
        return [a for a in self.axes if a.kind == "range"]

    def count(self):
        n = math.prod(len(a.values) for a in self.grid_axes)
        return n * (self.n if self.sampled_axes else 1)

    def samples(self):
        """The n joint samples of the sampled axes: [{name: value}] (Latin hypercube or uniform, seeded)."""
        axes = self.sampled_axes
        if not axes:
            return [{}]
        rng = random.Random(self.seed)
        cols = []
        for a in axes:
            if self.method == "lhs":  # one value in each of n equal strata, strata shuffled per axis
                u = [(i + rng.random()) / self.n for i in range(self.n)]
                rng.shuffle(u)
            else:
                u = [rng.random() for _ in range(self.n)]
            cols.append([a.low + x * (a.high - a.low) for x in u])
        return [{a.name: col[i] for a, col in zip(axes, cols)} for i in range(self.n)]

    def points(self):
        """Every point, in order: [{axis name: value}] (axes in the spec's order)."""
        grid = [{}]
        for a in self.grid_axes:
            grid = [dict(g, **{a.name: v}) for g in grid for v in a.values]
        samples = self.samples()
        order = [a.name for a in self.axes]
        return [{k: {**g, **s}[k] for k in order} for g in grid for s in samples]

    def assignments(self, point, base):
        """(settings, parameters) a point sets: ({'mode', 'scheme'}, {'Component.parameter': value}).

        ``base``: {'Component.parameter': value} to scale from (the system's and the fixed values).
        """
        settings = {"mode": self.mode, "scheme": self.scheme}
        params = {}
        for a in self.axes:
            v = point[a.name]
            if a.setting:
                settings[a.name] = v
                continue
            for t in a.targets:
                if t in a.scale:
                    if t not in base:
                        raise SpecError(f"{self.path}: axis {a.name}: no base value of {t} to scale")
                    params[t] = base[t] * v
                else:
                    params[t] = v
        return settings, params

    # ------------------------------------------------------------------ identity
    def fingerprint(self, extra=None):
        """A hash of everything that decides the points and their results (resume refuses another)."""
        data = {
            "system": str(self.system) if self.system else None, "ssv": [str(s) for s in self.ssv],
            "mode": self.mode, "scheme": self.scheme, "stop_time": self.stop_time, "step": self.step,
            "fixed": self.fixed, "method": self.method, "n": self.n, "seed": self.seed,
            "axes": [[a.name, a.kind, list(a.values), a.low, a.high, list(a.scale), list(a.set)] for a in self.axes],
            "extra": extra,
        }
        return hashlib.sha256(json.dumps(data, sort_keys=True, default=str).encode()).hexdigest()[:16]

    def check_against(self, parameters, integer_parameters=()):
        """Check every parameter the spec names against ``parameters`` (the system's names); SpecError if not."""
        names = set(parameters)
        for key in self.fixed:
            if names and key not in names:
                raise SpecError(f"{self.path}: [fixed] {key}: the system has no such parameter ({_near(key, names)})")
        for a in self.axes:
            for t in a.targets:
                if names and t not in names:
                    raise SpecError(f"{self.path}: axis {a.name}: the system has no parameter {t} "
                                    f"({_near(t, names)})")
                if t in integer_parameters and t not in a.scale:
                    bad = [v for v in a.values if not float(v).is_integer()]
                    if bad or a.kind == "range":
                        raise SpecError(f"{self.path}: axis {a.name}: {t} is an Integer: give whole values, "
                                        f"not {bad[0] if bad else 'a range'}")


def _near(name, names):
    comp = name.partition(".")[0]
    same = sorted(n for n in names if n.startswith(comp + "."))
    if same:
        return "parameters of " + comp + ": " + ", ".join(n.partition(".")[2] for n in same)
    return "components: " + ", ".join(sorted({n.partition(".")[0] for n in names}))


def load_spec(path):
    """Read and check a spec file; SpecError (one line naming the file and the key) if it is malformed.

    The file must be a regular file (a FIFO or a device is refused before a byte is read) of at most
    ``MAX_SPEC_BYTES`` in UTF-8 (TOML's encoding).
    """
    from ..system.xmlsafe import NotRegularFile, read_regular

    path = Path(path)
    try:
        data = read_regular(path, MAX_SPEC_BYTES)
    except NotRegularFile as exc:
        raise SpecError(str(exc)) from None
    except OSError as exc:
        raise SpecError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if len(data) > MAX_SPEC_BYTES:
        raise SpecError(f"{path}: larger than {MAX_SPEC_BYTES // 2**20} MiB: not a sweep spec")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise SpecError(f"{path}: not UTF-8 text (TOML is UTF-8): byte {exc.start} (line {line}) is "
                        f"0x{data[exc.start]:02x}") from None
    return parse_spec(text, path)


def parse_spec(text, path=Path("spec.toml")):
    """A Spec from TOML text; relative paths in it are taken from ``path``'s folder."""
    path = Path(path)
    try:
        data = _toml().loads(text)
    except Exception as exc:  # tomllib.TOMLDecodeError: its message names the line and column
        raise SpecError(f"{path}: not valid TOML: {exc}") from None
    where = str(path)
    unknown = sorted(set(data) - TOP_KEYS)
    if unknown:
        raise SpecError(f"{where}: unknown key {unknown[0]!r} (allowed: {', '.join(sorted(TOP_KEYS))})")
    spec = Spec(path=path, text=text)
    folder = path.parent
    if "system" in data:
        if not isinstance(data["system"], str) or Path(data["system"]).suffix not in (".ssd", ".ssp"):
            raise SpecError(f"{where}: system: expected the path of an .ssd or .ssp file, not {data['system']!r}")
        spec.system = folder / data["system"]
    ssv = data.get("ssv", [])
    if isinstance(ssv, str):
        ssv = [ssv]
    if not isinstance(ssv, list) or not all(isinstance(s, str) for s in ssv):
        raise SpecError(f"{where}: ssv: expected a path or a list of paths of .ssv files")
    spec.ssv = [folder / s for s in ssv]
    spec.mode = data.get("mode", "es")
    if spec.mode not in MODES:
        raise SpecError(f"{where}: mode = {spec.mode!r}: allowed {', '.join(MODES)}")
    spec.scheme = data.get("scheme", "gauss-seidel")
    if spec.scheme not in SCHEMES:
        raise SpecError(f"{where}: scheme = {spec.scheme!r}: allowed {', '.join(SCHEMES)}")
    spec.loop = data.get("loop")
    if spec.loop is not None and spec.loop not in LOOPS:
        raise SpecError(f"{where}: loop = {spec.loop!r}: allowed {', '.join(LOOPS)}")
    for key in ("stop_time", "step"):
        if key in data:
            v = _number(data[key], f"{where}: {key}")
            if v <= 0:
                raise SpecError(f"{where}: {key} = {v!r}: must be > 0 [s]")
            setattr(spec, key, float(v))
    fixed = data.get("fixed", {})
    if not isinstance(fixed, dict):
        raise SpecError(f"{where}: [fixed]: expected a table of \"Component.parameter\" = value")
    for key, value in fixed.items():
        if not _is_parameter_name(key):
            raise SpecError(f"{where}: [fixed] {key!r}: expected \"Component.parameter\"")
        if isinstance(value, (dict, list)):
            raise SpecError(f"{where}: [fixed] {key}: expected a number, true/false or a string")
        if isinstance(value, float) and not math.isfinite(value):
            raise SpecError(f"{where}: [fixed] {key} = {value!r} is not finite")
    spec.fixed = dict(fixed)
    axes = data.get("axis", [])
    if not isinstance(axes, list) or not all(isinstance(a, dict) for a in axes):
        raise SpecError(f"{where}: axis: expected [[axis]] tables")
    if not axes:
        raise SpecError(f"{where}: no [[axis]]: a sweep needs at least one axis")
    for i, raw in enumerate(axes):
        spec.axes.append(_axis(raw, f"{where}: axis {i + 1}"))
        grid = math.prod(len(a.values) for a in spec.grid_axes)  # so far (the samples count later)
        if grid > MAX_POINTS:  # refused before the next axis is built
            raise SpecError(f"{where}: axis {spec.axes[-1].name}: {grid} points so far: at most {MAX_POINTS}")
    _check_axes(spec, where)
    sampling = data.get("sampling")
    if spec.sampled_axes:
        if not isinstance(sampling, dict):
            raise SpecError(f"{where}: axis {spec.sampled_axes[0].name} has a range: it needs a [sampling] table "
                            f"(method = \"lhs\" or \"random\", n, seed)")
        bad = sorted(set(sampling) - SAMPLING_KEYS)
        if bad:
            raise SpecError(f"{where}: [sampling] unknown key {bad[0]!r} (allowed: {', '.join(sorted(SAMPLING_KEYS))})")
        spec.method = sampling.get("method", "lhs")
        if spec.method not in SAMPLING_METHODS:
            raise SpecError(f"{where}: [sampling] method = {spec.method!r}: allowed {', '.join(SAMPLING_METHODS)}")
        if "n" not in sampling:
            raise SpecError(f"{where}: [sampling] n: the number of samples is missing")
        spec.n = _number(sampling["n"], f"{where}: [sampling] n", integer=True)
        if spec.n < 1:
            raise SpecError(f"{where}: [sampling] n = {spec.n}: must be >= 1")
        if spec.n > MAX_POINTS:  # refused before a sample is drawn
            raise SpecError(f"{where}: [sampling] n = {spec.n}: at most {MAX_POINTS} points in a sweep")
        spec.seed = _number(sampling.get("seed", 0), f"{where}: [sampling] seed", integer=True)
    elif sampling is not None:
        raise SpecError(f"{where}: [sampling] given but no axis has a range")
    if spec.count() > MAX_POINTS:
        raise SpecError(f"{where}: {spec.count()} points: at most {MAX_POINTS}")
    return spec


def _axis(raw, where):
    unknown = sorted(set(raw) - AXIS_KEYS)
    if unknown:
        raise SpecError(f"{where}: unknown key {unknown[0]!r} (allowed: {', '.join(sorted(AXIS_KEYS))})")
    name = raw.get("name")
    if not isinstance(name, str) or not name.strip():
        raise SpecError(f"{where}: name: expected \"Component.parameter\", a name with scale/set, mode or scheme")
    where = f"{where.rpartition(':')[0]}: axis {name}"
    if name in BOOKKEEPING or name.startswith("metric."):  # a column of the table's own (issue 31, item 9)
        raise SpecError(f"{where}: the name is one of the table's own columns ({', '.join(BOOKKEEPING)}, "
                        "metric.*): give the axis another name")
    kinds = [k for k in ("values", "grid", "range") if k in raw]
    if len(kinds) != 1:
        raise SpecError(f"{where}: give exactly one of values = [...], grid = {{start, stop, num}}, "
                        "range = [low, high]")
    axis = Axis(name=name, kind="range" if kinds[0] == "range" else "values", description=raw.get("description"))
    for key in ("scale", "set"):
        targets = raw.get(key, [])
        if isinstance(targets, str):
            targets = [targets]
        if not isinstance(targets, list) or not all(isinstance(t, str) and _is_parameter_name(t) for t in targets):
            raise SpecError(f"{where}: {key}: expected a list of \"Component.parameter\"")
        setattr(axis, key, tuple(targets))
    if axis.setting:
        if axis.scale or axis.set or kinds[0] != "values":
            raise SpecError(f"{where}: a {name} axis takes values = [...] only (allowed: "
                            f"{', '.join(SETTING_AXES[name])})")
        values = raw["values"]
        if not isinstance(values, list) or not values or any(v not in SETTING_AXES[name] for v in values):
            raise SpecError(f"{where}: values = {values!r}: allowed {', '.join(SETTING_AXES[name])}")
        if len(set(values)) != len(values):
            raise SpecError(f"{where}: values repeat")
        axis.values = tuple(values)
        return axis
    if not _is_parameter_name(name) and not (axis.scale or axis.set):
        raise SpecError(f"{where}: not a \"Component.parameter\": a derived axis needs scale = [...] or set = [...]")
    if kinds[0] == "values":
        values = raw["values"]
        if not isinstance(values, list) or not values:
            raise SpecError(f"{where}: values: expected a non-empty list of numbers")
        axis.values = tuple(_number(v, f"{where}: values") for v in values)
    elif kinds[0] == "grid":
        axis.values = _grid(raw["grid"], where)
    else:
        rng = raw["range"]
        if not isinstance(rng, list) or len(rng) != 2:
            raise SpecError(f"{where}: range: expected [low, high]")
        axis.low, axis.high = (float(_number(v, f"{where}: range")) for v in rng)
        if not axis.low < axis.high:
            raise SpecError(f"{where}: range = {rng}: low must be < high")
    if len(set(axis.values)) != len(axis.values):
        raise SpecError(f"{where}: values repeat")
    return axis


def _grid(grid, where):
    if not isinstance(grid, dict):
        raise SpecError(f"{where}: grid: expected {{start = ..., stop = ..., num = ...}}")
    bad = sorted(set(grid) - GRID_KEYS)
    if bad:
        raise SpecError(f"{where}: grid: unknown key {bad[0]!r} (allowed: {', '.join(sorted(GRID_KEYS))})")
    for key in ("start", "stop", "num"):
        if key not in grid:
            raise SpecError(f"{where}: grid: {key} is missing")
    start = float(_number(grid["start"], f"{where}: grid start"))
    stop = float(_number(grid["stop"], f"{where}: grid stop"))
    num = _number(grid["num"], f"{where}: grid num", integer=True)
    spacing = grid.get("spacing", "linear")
    if num < 1 or (num == 1 and start != stop):
        raise SpecError(f"{where}: grid num = {num}: must be >= 2 (1 only with start = stop)")
    if num > MAX_POINTS:  # refused before a value of it is made (10^12 values: gigabytes, minutes)
        raise SpecError(f"{where}: grid num = {num}: at most {MAX_POINTS} points in a sweep")
    if spacing not in ("linear", "log"):
        raise SpecError(f"{where}: grid spacing = {spacing!r}: allowed linear, log")
    if num == 1:
        return (start,)
    if spacing == "log":
        if start <= 0 or stop <= 0:
            raise SpecError(f"{where}: grid spacing = \"log\" needs start and stop > 0")
        a, b = math.log(start), math.log(stop)
        return tuple(math.exp(a + (b - a) * i / (num - 1)) for i in range(num))
    return tuple(start + (stop - start) * i / (num - 1) for i in range(num))


def _check_axes(spec, where):
    seen_names, seen_targets = set(), {}
    for a in spec.axes:
        if a.name in seen_names:
            raise SpecError(f"{where}: axis {a.name} appears twice")
        seen_names.add(a.name)
        for t in a.targets:
            if t in seen_targets:
                raise SpecError(f"{where}: axes {seen_targets[t]} and {a.name} both set {t}")
            if t in spec.fixed:
                raise SpecError(f"{where}: axis {a.name} sets {t}, which [fixed] sets too")
            seen_targets[t] = a.name
    if any(a.name == "mode" for a in spec.axes) and "Controller.mode" in spec.fixed:
        raise SpecError(f"{where}: a mode axis and [fixed] Controller.mode: give one")
