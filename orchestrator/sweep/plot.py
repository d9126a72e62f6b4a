"""Figures of a sweep's table (``comanip sweep plot TABLE``).

One figure, one panel per metric column (a per-axis metric: its x and y
panels side by side, on one colour scale):

* two axes on a grid: a heat map, one equal cell per grid value (the median over any other axes), values
  written in the cells of small grids.  Every point has a class (``classes``: stable, unstable-predicted,
  saturated, growing, diverged, failed); a cell whose points are not all stable shows its worst class as a
  hatch of its own, and the **edge of the stable region** is drawn as a thick line between stable
  cells and the others; failed cells are grey;
* two axes not on a grid (sampled): a scatter coloured by the metric, each class but stable with a
  marker of its own;
* one axis: the median against the axis with bands (the range and the 25-75 % range over the other
  axes), the x values where a point is not stable shaded by its worst class.

Axes carry their units (the table's metadata), and the title says what the points share: the mode and
the scheme, unless they are axes themselves.
"""

import io
import math
from collections import defaultdict
from pathlib import Path

from comanip.plant.errors import Error

from .. import files
from .classes import CLASSES, DIVERGED, FAILED, GROWING, SATURATED, STABLE, UNSTABLE_PREDICTED
from .table import BOOKKEEPING, read_rows

__all__ = ["plot_table", "PlotError", "LABELS", "DEFAULT_METRICS", "CLASS_STYLES"]

DEFAULT_METRICS = ("amplification_felt", "peak_F_H")
LABELS = {
    "amplification_felt": "felt amplification: median over cycles of mean F_load / mean F_H [-]",
    "amplification_felt_ratio_of_means": "felt amplification: mean F_load / mean F_H [-]",
    "amplification_felt_mean_per_cycle": "felt amplification: mean over cycles of F_load / F_H [-]",
    "amplification_commanded": "commanded amplification: median over cycles of mean F_R / mean F_H [-]",
    "amplification_commanded_ratio_of_means": "commanded amplification: mean F_R / mean F_H [-]",
    "amplification_commanded_mean_per_cycle": "commanded amplification: mean over cycles of F_R / F_H [-]",
    "peak_F_H": "peak |F_H| [N]",
    "saturated_fraction": "time at the human's force limit [fraction]",
    "estimate_error_mean": "estimate error at window ends (mean, relative) [-]",
    "estimate_error_max": "estimate error at window ends (max, relative) [-]",
    "estimate_error_growth": "estimate error growth over the last second [-]",
    "floquet_radius": "full-cycle spectral radius at the final mass [-]",
    "t_within_1cm_s": "time to within 1 cm of the target [s]",
    "final_error_m": "final position error [m]",
    "wall_s": "wall time of the point [s]",
}
# class -> (hatch, edge colour, scatter marker, curve shading); stable has none
CLASS_STYLES = {
    UNSTABLE_PREDICTED: ("\\\\", "tab:red", "v", "tab:pink"),
    SATURATED: ("//", "tab:orange", "s", "tab:orange"),
    GROWING: ("..", "tab:purple", "^", "tab:purple"),
    DIVERGED: ("xx", "0.15", "x", "red"),
    FAILED: (None, "0.5", "D", "0.6"),
}
_WORST = {c: i for i, c in enumerate(CLASSES)}  # stable < unstable-predicted < saturated < ... < failed


class PlotError(Error, ValueError):
    """A plot request the table cannot satisfy; the message names what is available."""


def _label(column):
    for suffix in ("_x", "_y"):
        if column.endswith(suffix) and column[:-2] in LABELS:
            base = LABELS[column[:-2]]
            return f"{base}, {suffix[1]} axis"
    return LABELS.get(column, column)


def _axis_label(name, units):
    unit = (units or {}).get(name)
    return f"{name} [{'-' if unit == '1' else unit}]" if unit else name


def _numeric(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _class(row):
    return row.get("class") or {"ok": STABLE, "diverged": DIVERGED}.get(row.get("status"), FAILED)


def _worst(classes):
    return max(classes, key=lambda c: _WORST.get(c, len(CLASSES))) if classes else None


def _metric_columns(rows, metrics, path, inputs=()):
    columns = set().union(*(r.keys() for r in rows)) if rows else set()
    out = []
    for m in metrics:
        if m in columns:
            out.append([m])
        elif f"{m}_x" in columns and f"{m}_y" in columns:
            out.append([f"{m}_x", f"{m}_y"])
        else:
            skip = set(inputs) | set(BOOKKEEPING) - {"wall_s", "floquet_radius"}
            numeric = sorted(c for c in columns - skip if any(_numeric(r.get(c)) for r in rows))
            raise PlotError(f"{path}: no metric {m!r} (numeric columns: {', '.join(numeric)})")
    return out


def _positions(values):
    """(sorted distinct values, position of each, categorical?)."""
    distinct = sorted(set(values), key=lambda v: (isinstance(v, str), v))
    categorical = any(not _numeric(v) for v in distinct)
    pos = {v: (i if categorical else float(v)) for i, v in enumerate(distinct)}
    return distinct, pos, categorical


def _edges(centres):
    """Cell edges around sorted centres (midpoints; half a gap beyond the ends)."""
    if len(centres) == 1:
        c = centres[0]
        d = abs(c) * 0.1 or 0.5
        return [c - d, c + d]
    mids = [(a + b) / 2 for a, b in zip(centres, centres[1:])]
    return [centres[0] - (mids[0] - centres[0])] + mids + [centres[-1] + (centres[-1] - mids[-1])]


def _median(values):
    v = sorted(values)
    n = len(v)
    return None if not n else (v[n // 2] if n % 2 else (v[n // 2 - 1] + v[n // 2]) / 2)


def _quantile(values, q):
    v = sorted(values)
    if not v:
        return None
    k = (len(v) - 1) * q
    lo, hi = math.floor(k), math.ceil(k)
    return v[lo] + (v[hi] - v[lo]) * (k - lo)


RADIUS = "floquet_radius"  # drawn on a log scale with its contour radius = 1 (the predicted stability boundary)


def _colour_limits(values, column=None):
    """Colour limits that keep a few wild values (near instability) from washing out the rest; the radius: all of
    them (log scale: 0.99 and 2.3e7 both shown), its range widened to hold 1."""
    if column == RADIUS and values:
        lo, hi = min(min(values), 0.9), max(max(values), 1.1)
        return lo, hi
    if not values:
        return 0.0, 1.0
    lo, hi = _quantile(values, 0.03), _quantile(values, 0.97)
    if lo == hi:
        lo, hi = lo - 0.5, hi + 0.5
    return lo, hi


def _valued(rows, column):
    """The rows that have a value of ``column`` to show: those whose run ended (not failed, not diverged); the
    radius, a prediction, of every point that has one."""
    if column == RADIUS:
        return [r for r in rows if _numeric(r.get(column)) and r[column] > 0]
    return [r for r in rows if _class(r) not in (FAILED, DIVERGED) and _numeric(r.get(column))]


def _colours(column, vmin, vmax):
    """The colour scale's keywords: a log norm for the radius, else linear limits."""
    if column != RADIUS:
        return {"vmin": vmin, "vmax": vmax}
    from matplotlib.colors import LogNorm

    return {"norm": LogNorm(vmin=vmin, vmax=vmax)}


def _radius_one(ax, xs, ys, zs, label="radius = 1 (predicted boundary)"):
    """The contour radius = 1 through the points (xs, ys) with radii zs, where radii lie on both sides of 1."""
    import numpy as np

    zs = np.asarray(zs, float)
    if len(zs) < 3 or not (zs.min() < 1.0 < zs.max()):
        return
    try:
        cs = ax.tricontour(xs, ys, np.log10(zs), levels=[0.0], colors="red", linewidths=2.0, linestyles="--")
    except (ValueError, RuntimeError):  # collinear points: no triangulation
        return
    if cs.allsegs and any(len(seg) for seg in cs.allsegs[0]):
        ax.plot([], [], color="red", lw=2.0, ls="--", label=label)


def _title(meta, path, n_rows, complete):
    settings, axes = meta.get("settings", {}), set(meta.get("axes") or [])
    shared = []
    for key in ("mode", "scheme"):
        if key not in axes and settings.get(key):
            shared.append(f"{key} {settings[key]}")
    shared.append(f"{settings.get('stop_time', '?')} s")
    if settings.get("in_process"):
        shared.append("in-process")
    n = meta.get("points", n_rows)
    return (f"{Path(meta.get('spec_path', path)).name}: {n_rows} of {n} points" + ("" if complete else " (partial)")
            + "; " + ", ".join(shared))


def plot_table(path, metrics=None, x=None, y=None, out=None):
    """Draw the figure of a table (or a journal: its finished points); returns the PNG path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    meta, rows, complete = read_rows(path)
    axes = list(meta.get("axes") or [])
    units = meta.get("units") or {}
    if not rows:
        raise PlotError(f"{path}: no points yet")
    for name, what in ((x, "--x"), (y, "--y")):
        if name is not None and name not in axes:
            raise PlotError(f"{what} {name}: not an axis of {path} (axes: {', '.join(axes)})")
    x = x or axes[0]
    if y is None:
        rest = [a for a in axes if a != x]
        y = rest[0] if rest else None
    if y == x:
        raise PlotError(f"--x and --y are both {x}")
    groups = _metric_columns(rows, metrics or DEFAULT_METRICS, path, list(meta.get("inputs") or []) + axes)
    ncols = max(len(g) for g in groups)
    fig, grid = plt.subplots(len(groups), ncols, figsize=(5.6 * ncols, 4.6 * len(groups)), squeeze=False)
    for i, group in enumerate(groups):
        limits = _colour_limits([r[c] for c in group for r in _valued(rows, c)], group[0])  # one scale for x and y
        for j in range(ncols):
            ax = grid[i][j]
            if j >= len(group):
                ax.axis("off")
                continue
            if y is None:
                _curve(ax, rows, x, group[j], units)
            else:
                _map(fig, ax, rows, x, y, group[j], limits, units)
    fig.suptitle(_title(meta, path, len(rows), complete), fontsize=10)
    fig.tight_layout()
    out = Path(out) if out else path.with_name(path.name.split(".")[0] + ".png")
    files.check_target(out, provable=is_figure, why="a figure comanip drew")  # before the drawing is rendered
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, metadata={"Software": FIGURE_MARK.decode()})
    plt.close(fig)
    files.write_atomic(out, buf.getvalue(), replace=False, provable=is_figure, why="a figure comanip drew")
    return out


FIGURE_MARK = b"comanip sweep plot"  # the PNG's Software text: how a later plot proves the file is comanip's


def is_figure(path):
    """True if ``path`` is a regular file holding a PNG that ``comanip sweep plot`` drew (its Software text)."""
    return files.has_marker(path, b"\x89PNG", where="head", size=8) and files.has_marker(path, FIGURE_MARK,
                                                                                        where="head", size=4096)


def _tick(v):
    return f"{v:.4g}" if _numeric(v) else str(v)


def _curve(ax, rows, x, column, units):
    distinct, pos, categorical = _positions([r[x] for r in rows])
    by = defaultdict(list)
    classes = defaultdict(set)
    for r in rows:
        classes[r[x]].add(_class(r))
    for r in _valued(rows, column):
        by[r[x]].append(r[column])
    xs = [pos[v] for v in distinct if by.get(v)]
    if xs:
        med = [_median(by[v]) for v in distinct if by.get(v)]
        lo = [min(by[v]) for v in distinct if by.get(v)]
        hi = [max(by[v]) for v in distinct if by.get(v)]
        q1 = [_quantile(by[v], 0.25) for v in distinct if by.get(v)]
        q3 = [_quantile(by[v], 0.75) for v in distinct if by.get(v)]
        if any(len(by[v]) > 1 for v in by):
            ax.fill_between(xs, lo, hi, color="C0", alpha=0.15, lw=0, label="range over the other axes")
            ax.fill_between(xs, q1, q3, color="C0", alpha=0.3, lw=0, label="25-75 %")
        ax.plot(xs, med, "o-", color="C0", ms=3, label="median")
    edges = _edges([pos[v] for v in distinct]) if not categorical else [i - 0.5 for i in range(len(distinct) + 1)]
    labelled = set()
    for k, v in enumerate(distinct):
        worst = _worst(classes[v] - {STABLE})
        if worst is not None:
            ax.axvspan(edges[k], edges[k + 1], color=CLASS_STYLES[worst][3], alpha=0.18, lw=0,
                       label=f"a point {worst}" if worst not in labelled else None)
            labelled.add(worst)
    if categorical:
        ax.set_xticks(range(len(distinct)), [_tick(v) for v in distinct])
    if column == RADIUS and xs:
        ax.set_yscale("log")
        ax.axhline(1.0, color="red", ls="--", lw=1.5, label="radius = 1 (predicted boundary)")
    ax.set_xlabel(_axis_label(x, units))
    ax.set_ylabel(_label(column), fontsize=8)
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)


def _map(fig, ax, rows, x, y, column, limits, units):
    xd, xpos, xcat = _positions([r[x] for r in rows])
    yd, ypos, ycat = _positions([r[y] for r in rows])
    cells = defaultdict(list)
    for r in rows:
        cells[(r[x], r[y])].append(r)
    on_grid = len(xd) * len(yd) <= 4 * len(rows) and len(cells) == len(xd) * len(yd) and len(xd) > 1 < len(yd)
    vmin, vmax = limits
    if not on_grid:
        ok = _valued(rows, column)
        sc = ax.scatter([xpos[r[x]] for r in ok], [ypos[r[y]] for r in ok], c=[r[column] for r in ok],
                        cmap="viridis", s=30, **_colours(column, vmin, vmax))
        if column == RADIUS:
            _radius_one(ax, [xpos[r[x]] for r in ok], [ypos[r[y]] for r in ok], [r[column] for r in ok])
        for cls, (_, colour, marker, _) in CLASS_STYLES.items():
            bad = [r for r in rows if _class(r) == cls]
            if bad:
                ax.scatter([xpos[r[x]] for r in bad], [ypos[r[y]] for r in bad], marker=marker, facecolors="none"
                           if marker not in ("x",) else colour, edgecolors=colour, s=40, label=cls)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
        fig.colorbar(sc, ax=ax, extend="both")
    else:
        _grid_map(fig, ax, cells, xd, yd, column, vmin, vmax)
        xcat = ycat = True
    if xcat:
        ax.set_xticks(range(len(xd)), [_tick(v) for v in xd])
    if ycat:
        ax.set_yticks(range(len(yd)), [_tick(v) for v in yd])
    ax.set_xlabel(_axis_label(x, units))
    ax.set_ylabel(_axis_label(y, units))
    ax.set_title(_label(column), fontsize=8.5)


def _grid_map(fig, ax, cells, xd, yd, column, vmin, vmax):
    """A heat map of one equal cell per grid value (grids are often uneven: 2, 4, 6, 10, 20 kg)."""
    import numpy as np
    from matplotlib.patches import Patch

    xe, ye = [i - 0.5 for i in range(len(xd) + 1)], [i - 0.5 for i in range(len(yd) + 1)]
    z = np.full((len(yd), len(xd)), np.nan)
    worst = np.full((len(yd), len(xd)), None, dtype=object)
    for (vx, vy), rs in cells.items():
        i, j = yd.index(vy), xd.index(vx)
        good = [r[column] for r in _valued(rs, column)]
        if good:
            z[i, j] = _median(good)
        worst[i, j] = _worst({_class(r) for r in rs})
    mesh = ax.pcolormesh(xe, ye, np.ma.masked_invalid(z), cmap="viridis", shading="flat",
                         **_colours(column, vmin, vmax))
    fig.colorbar(mesh, ax=ax, extend="both")
    if column == RADIUS:
        have = [(j, i, z[i, j]) for i in range(len(yd)) for j in range(len(xd)) if not np.isnan(z[i, j])]
        if have:
            _radius_one(ax, *zip(*have))
    small = len(xd) <= 14 and len(yd) <= 14
    seen = set()
    for i in range(len(yd)):
        for j in range(len(xd)):
            cls = worst[i, j]
            box = ([xe[j], xe[j + 1], xe[j + 1], xe[j]], [ye[i], ye[i], ye[i + 1], ye[i + 1]])
            if cls == FAILED:
                ax.fill(*box, facecolor="0.85", edgecolor="0.6", lw=0.5)
            elif cls in CLASS_STYLES:
                hatch, colour, _, _ = CLASS_STYLES[cls]
                ax.fill(*box, facecolor="none", edgecolor=colour, hatch=hatch, lw=0)
            if cls is not None and cls != STABLE:
                seen.add(cls)
            if small and not np.isnan(z[i, j]):
                level = mesh.norm(z[i, j])
                ax.text(j, i, f"{z[i, j]:.3g}", ha="center", va="center", fontsize=7.5, fontweight="bold",
                        color="w" if level < 0.55 else "k")
    first = True
    stable = worst == STABLE
    for i in range(len(yd)):  # the edge of the stable region: between stable cells and the others
        for j in range(len(xd)):
            for di, dj in ((0, 1), (1, 0)):
                a, b = i + di, j + dj
                if a < len(yd) and b < len(xd) and stable[i, j] != stable[a, b]:
                    xs = [xe[j + 1]] * 2 if dj else [xe[j], xe[j + 1]]
                    ys = [ye[i], ye[i + 1]] if dj else [ye[i + 1]] * 2
                    ax.plot(xs, ys, color="red", lw=2.5, label="edge of the stable region" if first else None)
                    first = False
    handles, labels = ax.get_legend_handles_labels()
    for cls in CLASSES:
        if cls in seen:
            hatch, colour, _, _ = CLASS_STYLES[cls]
            handles.append(Patch(facecolor="0.85" if cls == FAILED else "none", edgecolor=colour, hatch=hatch))
            labels.append(cls)
    if handles:  # below the map, where it hides no cell
        ax.legend(handles, labels, fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=len(handles),
                  frameon=False)
    ax.set_xlim(xe[0], xe[-1])
    ax.set_ylim(ye[0], ye[-1])
