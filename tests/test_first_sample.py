"""Controller.first_sample: skip (0, default) or stale (1) at a window's first sample, everywhere it matters.

* The analysis: docs/stability.md's table of boundaries for both conventions, h = 0.1 and 0.2 ms, is what the
  full-cycle tool computes (the spectral radius on both sides of each boundary).
* The analysis against simulation, both conventions at h = 0.1 ms, D = 0: 0.3 kg above the tool's boundary the
  in-process loop settles, 0.3 kg below it does not (short runs started next to the equilibrium).
* The in-process loop and the FMUs under the master (`comanip run --set`) apply it: the runs equal the default's
  until the first sample of the second window and differ there; a bad value is a one-line error.
The C twin and the native FMUs are held to the Python controller in both conventions by tests/test_native_models.py
and tests/test_native_fmus.py.
"""

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from comanip.controller.design.floquet import LoopSpec, boundary, spectral_radius, target_pose
from comanip.orchestrator.cli import main
from comanip.orchestrator.cosim.closed_loop import simulate_closed_loop
from fmpy.util import read_csv

DOC = Path(__file__).resolve().parents[1] / "docs" / "stability.md"


def _doc_table():
    """[(D, D^, h [s], {0: skip boundary, 1: stale boundary} [kg])] from docs/stability.md's first-sample table."""
    text = DOC.read_text()
    section = text[text.index("## The first sample of a window"):]
    rows = re.findall(r"^\| (\d) \| (\d) \| ([\d.]+) \| ([\d.]+) \| ([\d.]+) \|$", section, re.M)
    return [(int(D), int(Dh), float(h) * 1e-3, {0: float(skip), 1: float(stale)}) for D, Dh, h, skip, stale in rows]


def _spec(m, convention, D=0, D_hat=0, h=1e-4):
    return LoopSpec(m=m, D=D, D_hat=D_hat, h=h, parameters={"Controller.first_sample": convention})


def test_the_documented_boundaries_are_the_tool_s_for_both_conventions():
    table = _doc_table()
    assert {(D, Dh, h) for D, Dh, h, _ in table} >= {(0, 0, 1e-4), (0, 0, 2e-4)} and len(table) == 6
    for D, D_hat, h, bounds in table:
        for convention, b in bounds.items():
            below = spectral_radius(_spec(b - 0.01, convention, D, D_hat, h))
            above = spectral_radius(_spec(b + 0.01, convention, D, D_hat, h))
            assert below >= 1.0 > above, (D, D_hat, h, convention, b, below, above)
    skip, stale = table[0][3][0], table[0][3][1]
    assert stale > skip  # the stale acceleration costs load


def _swing_growth(m, convention):
    """The in-process loop at rest at the analysed pose, the person's target 2 mm away, constant load m [kg],
    1.5 s: the largest step-to-step change of F_R_x over [1.25, 1.5) s over that over [0.5, 0.75) s; inf if the
    controller's bound stopped the run."""
    q = target_pose()
    params = {"Plant.m_final": m, "Plant.m_delta": 0.0, "Plant.q1_0": q[0], "Plant.q2_0": q[1],
              "Human.dx_d": 0.002, "Human.dy_d": 0.0, "Human.t_move": 0.0, "Controller.first_sample": convention}
    try:
        r = simulate_closed_loop(params, stop_time=1.5)
    except ArithmeticError:
        return float("inf")
    t, f = r.time, np.asarray(r["Controller.F_R_x"])

    def swing(a, b):
        return np.abs(np.diff(f[(t >= a) & (t < b)])).max()

    return swing(1.25, 1.5) / swing(0.5, 0.75)


@pytest.mark.parametrize("convention, near", [(0, 6.35), (1, 6.55)], ids=["skip", "stale"])
def test_the_boundary_holds_in_simulation_for_both_conventions(convention, near):
    b = boundary(_spec(near, convention), near - 0.5, near + 0.5, n_grid=3, tol=0.01)
    assert b.verdict == "boundary" and b.boundary == pytest.approx(near, abs=0.02)
    assert _swing_growth(b.boundary + 0.3, convention) < 1.0
    assert _swing_growth(b.boundary - 0.3, convention) > 1.0


def test_the_in_process_loop_applies_the_stale_acceleration_from_the_second_window_on():
    skip = simulate_closed_loop({}, stop_time=0.02)
    stale = simulate_closed_loop({"Controller.first_sample": 1}, stop_time=0.02)
    f_skip, f_stale = np.asarray(skip["Controller.F_R_x"]), np.asarray(stale["Controller.F_R_x"])
    k = int(np.argmax(f_skip != f_stale))
    assert np.array_equal(skip.data[:100], stale.data[:100])  # the first window starts at rest: x''_0 = 0
    assert k == 100 and stale.time[k] == pytest.approx(0.01)  # the second window's first sample


def test_design_floquet_takes_the_convention_from_set(capsys):
    assert main(["design", "floquet", "--mass", "6.45", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["stable"]
    assert main(["design", "floquet", "--mass", "6.45", "--set", "Controller.first_sample=1", "--json"]) == 1
    assert not json.loads(capsys.readouterr().out)["stable"]


def _run(tmp_path, *args):
    return subprocess.run([sys.executable, "-m", "comanip", "run", "--mode", "es", "--stop-time", "0.02",
                           "--no-plots", "--out", str(tmp_path), *args], capture_output=True, text=True, timeout=300)


def test_comanip_run_takes_the_convention_from_set_and_refuses_a_bad_one(fmus, tmp_path):
    assert _run(tmp_path / "skip").returncode == 0
    out = _run(tmp_path / "stale", "--set", "Controller.first_sample=1")
    assert out.returncode == 0, out.stderr
    skip, stale = read_csv(tmp_path / "skip" / "es.csv"), read_csv(tmp_path / "stale" / "es.csv")
    differ = np.flatnonzero(skip["Controller.F_R_x"] != stale["Controller.F_R_x"])
    assert len(differ) and skip["time"][differ[0]] == pytest.approx(0.01)
    bad = _run(tmp_path / "bad", "--set", "Controller.first_sample=2")
    lines = bad.stderr.strip().splitlines()
    assert bad.returncode == 2 and len(lines) == 1 and "first_sample = 2 is out of range" in lines[0], bad.stderr
