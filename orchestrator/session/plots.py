"""The figures of ``comanip run`` (matplotlib, Agg): the paper's Figs. 6-8 and mass/amplification.

Each figure needs some columns (``NEEDS``) and, for the estimation zoom and the
per-cycle amplification, a row at every macro step; ``plot_all`` draws those
that apply to the runs it is given and says why it skipped the others.  Every
figure has a caption saying what a reader needs to read it, computed from the
run (no fixed numbers), and ending with what was run: the scheme, the mode and
every parameter that differs from the FMUs' defaults (``context``).  Figures are
rendered in memory and written through ``save`` (atomically).
"""

import io

import numpy as np

from ..cosim.metrics import REQUIRES, missing_columns, per_cycle_amplification
from .outputs import FIGURES

__all__ = ["plot_all", "FIGURES", "fig6_estimation", "fig7_displacement", "fig8_human_force",
           "mass_and_amplification"]

_F_H = ("Human.F_H_x", "Human.F_H_y")
NEEDS = {  # figure -> (columns, needs every macro step)
    "fig6_estimation.png": ((*_F_H, "Controller.F_hat_x", "Controller.F_hat_y", "Controller.phase"), True),
    "fig7_displacement.png": (("Plant.x", "Plant.y", "Human.x_d", "Human.y_d"), False),
    "fig8_human_force.png": (_F_H, False),
    "mass_and_amplification.png": (("Plant.m_load", *REQUIRES["amplification_commanded"]), True),
}
STYLES = {"es": ("tab:red", "E/S (estimate/scale)"), "baseline": ("tab:gray", "H + LC (baseline)"),
          "run": ("tab:blue", "run")}
CAPTION = dict(ha="left", va="bottom", fontsize=7.5, wrap=True, color="0.25")


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _png(fig):
    """The figure as PNG bytes; its caption (``_caption``) also as the PNG's Description text."""
    plt = _plt()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, metadata={"Description": fig.get_label()} if fig.get_label() else None)
    plt.close(fig)
    return buf.getvalue()


def _caption(fig, text, bottom, context=""):
    """A caption under the axes, in the bottom ``bottom`` fraction of the figure; ``context``: what was run."""
    if context:
        text = f"{text} Run: {context}."
        bottom += 0.022 * (1 + len(context) // 140)
    fig.tight_layout(rect=(0, bottom, 1, 1))
    fig.text(0.01, 0.01, text, **CAPTION)
    fig.set_label(text)  # the PNG's Description (_png)


def settling_in_window(es, T, T0, tol=0.05, min_force=1.0):
    """Median over the estimation windows (|F_H| > min_force [N] at their end) of the time [s] after the window's
    start from which the estimate stays within ``tol`` of F_H to the window's end (None: no window counted)."""
    t = es.time
    h = float(np.median(np.diff(t[:-1]))) if len(t) > 2 else T
    n_T, n_T0 = int(round(T / h)), int(round(T0 / h))
    times = []
    for s in range(0, len(t) - n_T0, n_T):
        fh = np.hypot(es["Human.F_H_x"][s:s + n_T0 + 1], es["Human.F_H_y"][s:s + n_T0 + 1])
        if fh[-1] <= min_force:
            continue
        err = np.hypot(es["Controller.F_hat_x"][s:s + n_T0 + 1] - es["Human.F_H_x"][s:s + n_T0 + 1],
                       es["Controller.F_hat_y"][s:s + n_T0 + 1] - es["Human.F_H_y"][s:s + n_T0 + 1])
        outside = np.nonzero(err > tol * np.maximum(fh, min_force))[0]
        times.append((outside[-1] + 1) * h if len(outside) else 0.0)
    return float(np.median(times)) if times else None


def zoom_start(es, T, span=0.03):
    """Start [s] of a cycle-aligned span of ``span`` seconds around the largest |F_H| (the human pushes hardest)."""
    f = np.hypot(es["Human.F_H_x"], es["Human.F_H_y"])
    t = es.time
    i = int(np.argmax(f))
    t0 = max(t[0], min(t[i] - span / 2, t[-1] - span))
    return np.floor(t0 / T + 1e-9) * T, float(t[i])


def fig6_estimation(es, T, T0, span=0.03, context=""):
    """PNG bytes: F_H and its estimate over ``span`` seconds where the human pushes hardest (paper Fig. 6)."""
    plt = _plt()
    start, t_peak = zoom_start(es, T, span)
    t = es.time
    end = min(start + span, t[-1])
    sel = (t >= start - 1e-12) & (t <= end + 1e-12)
    phase = es["Controller.phase"][sel]
    fig, axes = plt.subplots(2, 1, figsize=(8, 6.2), sharex=True)
    for ax, axis in zip(axes, "xy"):
        tt = t[sel] * 1e3
        fh = es[f"Human.F_H_{axis}"][sel]
        est = es[f"Controller.F_hat_{axis}"][sel]
        estimating = np.where(phase == 0, est, np.nan)
        held = np.where(phase == 1, est, np.nan)
        ax.plot(tt, fh, color="k", lw=1.6, label=r"$F_H$ (human)")
        ax.plot(tt, estimating, color="tab:red", lw=1.2, label=r"$\hat F_H$ during estimation")
        ax.plot(tt, held, color="tab:red", lw=1.0, ls="--", label=r"$\hat F_H$ held (amplification)")
        k = int(np.ceil(start / T - 1e-9))
        while k * T < end - 1e-12:  # only the windows that start inside the data shown
            ax.axvspan(k * T * 1e3, min(k * T + T0, end) * 1e3, color="tab:blue", alpha=0.12, lw=0)
            k += 1
        ax.set_xlim(start * 1e3, end * 1e3)
        ax.set_ylabel(f"force {axis} [N]")
        ax.grid(alpha=0.3)
    axes[0].set_title(f"Human force estimation (shaded: estimation windows T0 = {T0 * 1e3:g} ms of T = {T * 1e3:g} ms)")
    axes[0].legend(loc="best", fontsize=8)
    axes[1].set_xlabel("time [ms]")
    settle = settling_in_window(es, T, T0)
    settled = (f"in this run the estimate is within 5 % of F_H from {settle * 1e3:.2f} ms after a window's start "
               f"on (median over the windows), inside T0 = {T0 * 1e3:g} ms" if settle is not None and settle <= T0
               else "in this run the estimate does not settle within 5 % inside the windows" if settle is not None
               else "no window with |F_H| > 1 N to measure its settling")
    _caption(fig, f"Zoom: {(end - start) * 1e3:g} ms around the largest |F_H| (t = {t_peak:.3f} s), "
                  f"starting at a cycle boundary. At each window start the robot's force drops from "
                  f"Psi F_hat to F_hat, and the estimator, restarting from the held estimate, sees the step in "
                  f"acceleration: the spike is its transient; {settled}. The estimate at the window's end is held "
                  f"through the amplification phase.", 0.11, context)
    return _png(fig)


def fig7_displacement(runs, context=""):
    """PNG bytes: the load's displacement in each run and the operator's target (paper Fig. 7)."""
    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(8, 5.8), sharex=True)
    any_run = next(iter(runs.values()))
    for ax, axis in zip(axes, "xy"):
        for mode, r in runs.items():
            c, label = STYLES.get(mode, STYLES["run"])
            ax.plot(r.time, r[f"Plant.{axis}"] - r[f"Plant.{axis}"][0], color=c, label=label)
        ax.plot(any_run.time, any_run[f"Human.{axis}_d"] - any_run[f"Plant.{axis}"][0], color="k", ls=":",
                label="operator's target")
        ax.set_ylabel(f"{axis} displacement [m]")
        ax.grid(alpha=0.3)
    axes[0].set_title("Load displacement")
    axes[0].legend(fontsize=8)
    axes[1].set_xlabel("time [s]")
    shown = min(any_run.time[-1], 2.0)
    for ax in axes:
        ax.set_xlim(0, shown)
    _caption(fig, f"From the load's position at t = 0; the first {shown:g} s of the run.", 0.045, context)
    return _png(fig)


def fig8_human_force(runs, F_max, context=""):
    """PNG bytes: the human's force in each run and its saturation ±F_max [N] (paper Fig. 8)."""
    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(8, 5.8), sharex=True)
    for ax, axis in zip(axes, "xy"):
        for mode, r in runs.items():
            c, label = STYLES.get(mode, STYLES["run"])
            ax.plot(r.time, r[f"Human.F_H_{axis}"], color=c, label=label)
        ax.axhline(F_max, color="k", lw=0.8, ls="--")
        ax.axhline(-F_max, color="k", lw=0.8, ls="--", label=f"saturation ±{F_max:g} N")
        ax.set_ylabel(f"$F_{{H,{axis}}}$ [N]")
        ax.grid(alpha=0.3)
        ax.set_xlim(0, min(r.time[-1], 2.0))
    axes[0].set_title("Human force")
    axes[0].legend(fontsize=8)
    axes[1].set_xlabel("time [s]")
    _caption(fig, "The force the operator model applies to the load; at the dashed lines it saturates "
                  "(the person cannot push harder).", 0.045, context)
    return _png(fig)


KINDS = {  # amplification kind -> (symbol, marker style): felt hollow circles, commanded crosses, apart in colour
    "felt": ("$F_{load}$", dict(marker="o", ms=5.5, mew=1.0, mfc="none", color="tab:red")),
    "commanded": ("$F_R$", dict(marker="x", ms=4.5, mew=1.0, color="tab:blue")),
}


def mass_and_amplification(es, T, T0, Phi, min_force=1.0, context=""):
    """PNG bytes: the load's mass m(t) [kg] over the run, and the amplification per cycle (dimensionless), felt and
    commanded, in x and in y, over the time the cycles are counted."""
    plt = _plt()
    fig, axes = plt.subplots(3, 1, figsize=(8, 8.2), gridspec_kw=dict(height_ratios=(1, 1.2, 1.2)))
    axes[0].plot(es.time, es["Plant.m_load"], color="tab:green")
    axes[0].set_ylabel("load mass m(t) [kg]")
    axes[0].set_xlabel("time [s]")
    axes[0].set_xlim(es.time[0], es.time[-1])
    axes[0].set_title("Load mass (unknown to the controller) and the amplification it achieves")
    axes[0].grid(alpha=0.3)
    first, last = np.inf, -np.inf
    for ax, axis in zip(axes[1:], "xy"):
        for kind, (symbol, style) in KINDS.items():
            if missing_columns(es, f"amplification_{kind}"):
                continue
            tc, ratio, _, _ = per_cycle_amplification(es, T, T0, axis, min_force, kind)
            median = f", median {np.median(ratio):.3f}" if len(ratio) else ""
            ax.plot(tc, ratio, ls="none", **style, label=f"{kind} {symbol} / $F_H${median}")
            if len(tc):
                first, last = min(first, float(tc[0])), max(last, float(tc[-1]))
        ax.axhline(Phi, color="k", ls="--", lw=0.8, label=f"wanted $\\Phi$ = {Phi:g}")
        ax.set_ylabel(f"amplification in {axis} [-]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8.5, loc="lower left", bbox_to_anchor=(0, 1), ncol=3, frameon=False)  # above the data
    counted = np.isfinite(last)
    if counted:  # the amplification panels span the cycles counted (the mass panel shades them)
        margin = max(T, 0.03 * (last - first))
        for ax in axes[1:]:
            ax.set_xlim(first - margin, last + margin)
        axes[0].axvspan(first, last, color="tab:orange", alpha=0.15, lw=0, label="cycles counted (below)")
        axes[0].legend(fontsize=8.5, loc="upper right")
    axes[2].set_xlabel("time [s]")
    until = (f"after t = {last:.2f} s the operator barely pushes, so no cycle is counted" if counted
             else "no cycle is counted in this run")
    _caption(fig, f"Felt: the force the arm really exerted on the load (m x'' - F_H, the plant's true dynamics); "
                  f"commanded: the controller's F_R in its nominal model. One mark per cycle of T = {T * 1e3:g} ms "
                  f"with |mean F_H| > {min_force:g} N; {until} (the ratio of two near-zero means says nothing).",
             0.07, context)
    return _png(fig)


def _applies(name, runs, every_step):
    columns, dense = NEEDS[name]
    for r in runs.values():
        missing = [c for c in columns if c not in r.names]
        if missing:
            return f"the system has no column {', '.join(missing)}"
    if dense and not every_step:
        return "needs a row at every macro step (--output-every 1)"
    return None


def plot_all(runs, save, T, T0, Phi, F_max, every_step=True, context=""):
    """Draw the figures that apply to ``runs`` ({mode: Result}); ``save(name, png_bytes)`` writes one.

    ``context``: what was run, for every caption (scheme, mode, the parameters off their defaults).
    Returns (names written, {figure: why it was skipped}).
    """
    written, skipped = [], {}
    single = runs.get("es") or runs.get("run")
    for name in FIGURES:
        one = name in ("fig6_estimation.png", "mass_and_amplification.png")
        if one and single is None:
            skipped[name] = "needs the es mode"
            continue
        why = _applies(name, {"es": single} if one else runs, every_step)
        if why:
            skipped[name] = why
            continue
        if name == "fig6_estimation.png":
            data = fig6_estimation(single, T, T0, context=context)
        elif name == "mass_and_amplification.png":
            data = mass_and_amplification(single, T, T0, Phi, context=context)
        elif name == "fig7_displacement.png":
            data = fig7_displacement(runs, context=context)
        else:
            data = fig8_human_force(runs, F_max, context=context)
        save(name, data)
        written.append(name)
    return written, skipped
