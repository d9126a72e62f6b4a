"""The person (issue 33, item 5): docs/stability.md's lightest stable load against the human's gain K
(benchmarks/human_gain_boundary.py, docs/figures/lightest_load_vs_human_gain.*) is the analysis' answer today and
holds in co-simulation at three gains; Human.K as a sweep axis carries its prediction."""

import json
from pathlib import Path

import pytest
from comanip.controller.design import spectral_radius_of
from comanip.controller.design.floquet import LoopSpec, mass_boundary, monodromy

FIGURES = Path(__file__).resolve().parents[1] / "docs" / "figures"
NAME = "lightest_load_vs_human_gain"
CHECKED = (150.0, 1000.0, 2000.0)  # [N/m] the gains simulated
OFFSET = 0.5  # [kg] either side of the boundary


def _published():
    data = json.loads((FIGURES / f"{NAME}.json").read_text(encoding="utf-8"))
    return {p["K"]: p for p in data["points"] if (p["D"], p["D_hat"]) == (0, 0)}


def test_the_figure_is_there_and_spans_100_to_2000_n_per_m():
    points = _published()
    assert (FIGURES / f"{NAME}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert min(points) == 100.0 and max(points) == 2000.0 and len(points) >= 8
    assert all(p["verdict"] == "boundary" and p["monotone"] for p in points.values())


@pytest.mark.parametrize("K", CHECKED)
def test_the_published_boundary_is_the_analysis_answer(K):
    b = _published()[K]["boundary_kg"]
    again = mass_boundary(lambda m: monodromy(LoopSpec(m=m, parameters={"Human.K": K})).spectral_radius,
                          b - 0.2, b + 0.2, 3, 1e-3)
    assert again.verdict == "boundary" and abs(again.boundary - b) <= 2e-3


def _simulated_class(K, mass):
    from comanip.orchestrator.errors import SimulationError
    from comanip.orchestrator.sweep.classes import DIVERGED, point_class

    from comanip import simulate

    try:
        outcome = simulate(stop_time=10.0, mode="es",
                           parameters={"Human.K": K, "Plant.m_final": mass, "Plant.m_delta": 0.0})
    except SimulationError as exc:
        assert exc.kind == DIVERGED, exc
        return DIVERGED
    return point_class("ok", outcome.metrics["es"])


@pytest.mark.parametrize("K", CHECKED)
def test_the_boundary_holds_in_cosimulation_half_a_kilogram_either_side(K, fmus):
    from comanip.orchestrator.sweep.classes import STABLE

    b = _published()[K]["boundary_kg"]
    assert _simulated_class(K, b + OFFSET) == STABLE
    assert _simulated_class(K, b - OFFSET) != STABLE


def test_human_gain_as_a_sweep_axis_carries_its_prediction(tmp_path, fmus):
    """Issue 33: a 6.5 kg load has r = 0.994 at K = 500 and 1.094 at K = 2,000."""
    from comanip.orchestrator.sweep.runner import SweepOptions, prepare
    from comanip.orchestrator.sweep.spec import parse_spec
    from comanip.orchestrator.sweep.worker import run_point

    text = ('stop_time = 0.05\n[fixed]\n"Plant.m_delta" = 0.0\n"Plant.m_final" = 6.5\n'
            '[[axis]]\nname = "Human.K"\nvalues = [500.0, 2000.0]\n'
            '[[axis]]\nname = "Human.T_p"\nvalues = [0.1, 0.2]\n')
    path = tmp_path / "person.toml"
    path.write_text(text)
    plan = prepare(parse_spec(text, path), SweepOptions(table=tmp_path / "t.parquet", in_process=True))
    radii = {}
    for task in plan.tasks:
        p = task["params"]
        radii[p["Human.K"], p["Human.T_p"]] = run_point(task)["floquet_radius"]
        assert radii[p["Human.K"], p["Human.T_p"]] == spectral_radius_of(6.5, K=p["Human.K"], Tp=p["Human.T_p"])
    assert radii[500.0, 0.1] < 1.0 < radii[2000.0, 0.1]
    assert radii[500.0, 0.2] != radii[500.0, 0.1]
