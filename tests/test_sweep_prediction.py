"""The sweep's classes use the prediction beside them (issue 33, item 2): a run that looks stable while its
full-cycle spectral radius is above 1 is ``unstable-predicted``, counted apart in the console, and the radius is
drawn on a log scale with its contour radius = 1."""

import os
import subprocess
import sys

import pytest
from comanip.orchestrator.sweep.classes import GROWING, STABLE, UNSTABLE_PREDICTED, point_class

from tests.optional import import_optional

QUIET = {"saturated_fraction": 0.0, "estimate_error_growth": 0.5, "estimate_error_last_N": 0.01}


def test_a_quiet_run_with_a_radius_above_1_is_unstable_predicted_and_nothing_else_changes():
    assert point_class("ok", QUIET, 1.12) == UNSTABLE_PREDICTED
    assert point_class("ok", QUIET, 0.99) == STABLE and point_class("ok", QUIET, None) == STABLE
    growing = {**QUIET, "estimate_error_growth": 1.5, "estimate_error_last_N": 1.0}
    assert point_class("ok", growing, 137.0) == GROWING  # the run's own evidence first
    assert point_class("diverged", None, 0.5) == "diverged" and point_class("failed", None, 2.0) == "failed"


def _paper_load_point(m_final, stop_time):
    from comanip.plant.parameters import PLANT_PARAMETERS

    params = {f"Plant.{k}": v[0] for k, v in PLANT_PARAMETERS.items()}
    params["Plant.m_final"] = m_final
    return {"point": 0, "params": params, "scheme": "gauss-seidel", "stop_time": stop_time, "step": 1e-4,
            "in_process": True, "digest": None, "floquet": True}


def test_a_short_run_of_a_loop_predicted_unstable_is_its_own_class():
    """The paper's load falling to 4 kg: 2 s end quiet (the load still 18.7 kg); the radius at 4 kg is 137."""
    from comanip.orchestrator.sweep.worker import run_point

    row = run_point(_paper_load_point(4.0, 2.0))
    assert row["status"] == "ok" and row["floquet_radius"] > 1.0
    assert point_class("ok", row["metrics"]) == STABLE  # what the class said without the prediction
    assert row["class"] == UNSTABLE_PREDICTED


def test_the_console_counts_unstable_predicted_apart(tmp_path):
    import_optional("distributed", "pip install 'comanip[sweep]' (dask[distributed])")
    import_optional("pyarrow", "pip install 'comanip[sweep]' (pyarrow)")
    spec = tmp_path / "short.toml"
    spec.write_text('stop_time = 2.0\n[[axis]]\nname = "Plant.m_final"\nvalues = [4.0, 10.0]\n')
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    proc = subprocess.run([sys.executable, "-m", "comanip", "sweep", str(spec), "--in-process", "--workers", "1",
                           "--no-progress", "--out", str(tmp_path / "short.parquet")],
                          capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert "sweep: 2 points: 1 stable, 1 unstable-predicted, 0 saturated, 0 growing, 0 diverged, 0 failed" \
        in proc.stdout, proc.stdout


def _rows():
    """A 3 x 3 grid whose radius crosses 1 (0.5 .. 40): the classes as a sweep would give them."""
    rows = []
    for i, m in enumerate((4.0, 6.0, 8.0)):
        for j, s in enumerate((0.8, 1.0, 1.2)):
            r = 0.5 * 3.0 ** (2 * j - i)
            rows.append({"Plant.m_final": m, "model_error": s, "status": "ok", "floquet_radius": r,
                         "class": UNSTABLE_PREDICTED if r > 1 else STABLE})
    return rows


@pytest.mark.parametrize("on_grid", [True, False])
def test_the_radius_is_drawn_on_a_log_scale_with_its_contour_at_1(on_grid):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from comanip.orchestrator.sweep import plot
    from matplotlib.colors import LogNorm

    rows = _rows()
    if not on_grid:  # a sampled sweep: the points off a grid
        rows = [{**r, "model_error": r["model_error"] + 0.01 * k} for k, r in enumerate(rows)]
    fig, ax = plt.subplots()
    limits = plot._colour_limits([r["floquet_radius"] for r in rows], "floquet_radius")
    plot._map(fig, ax, rows, "Plant.m_final", "model_error", "floquet_radius", limits, {})
    coloured = [c for c in ax.collections if getattr(c, "norm", None) is not None and c.get_array() is not None]
    assert coloured and all(isinstance(c.norm, LogNorm) for c in coloured[:1])
    assert limits[0] <= min(r["floquet_radius"] for r in rows) and limits[1] >= max(r["floquet_radius"] for r in rows)
    labels = ax.get_legend_handles_labels()[1] + [t.get_text() for t in (ax.get_legend().get_texts()
                                                                          if ax.get_legend() else [])]
    assert "radius = 1 (predicted boundary)" in labels
    plt.close(fig)


def test_one_axis_draws_the_radius_on_a_log_axis_with_the_line_at_1():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from comanip.orchestrator.sweep import plot

    rows = [r for r in _rows() if r["model_error"] == 1.2]
    fig, ax = plt.subplots()
    plot._curve(ax, rows, "Plant.m_final", "floquet_radius", {})
    assert ax.get_yscale() == "log" and "radius = 1 (predicted boundary)" in ax.get_legend_handles_labels()[1]
    plt.close(fig)


def test_a_point_whose_load_has_no_final_mass_has_no_radius():
    """A square-wave or table mass law has no mass the run settles with: the column is empty, not a number at
    Plant.m_final (which that law does not use); the same point with the exponential law has one."""
    from comanip.orchestrator.sweep.worker import floquet_radius

    base = {"Plant.m_final": 20.0, "Plant.m_a": 10.0, "Plant.m_b": 50.0, "Plant.m_period": 0.02}
    assert floquet_radius({**base, "Plant.m_law": 1}, "gauss-seidel", 1e-4) is None
    assert floquet_radius({**base, "Plant.m_law": 2}, "gauss-seidel", 1e-4) is None
    assert 0 < floquet_radius({**base, "Plant.m_law": 0}, "gauss-seidel", 1e-4) < 1
