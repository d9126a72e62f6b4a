"""Reference-FMU style regression: the first 0.2 s of three scenarios against tests/data (every 10th step).

tests/data/expected.json says what made each CSV (``python tests/data/make_expected.py``: the in-process
closed loop, the case's parameters, comanip's commit) and the tolerance per column.  The cases: the paper
scenario in both modes, and a step target whose human force sits at its 100 N limit.  The core and the
three FMUs through the master must both reproduce each file.  If the physics or the control law change on
purpose, regenerate the files and say why in the commit.
"""

import json
from pathlib import Path

import numpy as np
import pytest
from comanip.orchestrator import SSP_DIR
from comanip.orchestrator.cosim.closed_loop import simulate_closed_loop
from comanip.orchestrator.cosim.master import CoSimulation, MasterOptions
from comanip.orchestrator.system.ssd import read_ssd
from fmpy.util import read_csv

DATA = Path(__file__).parent / "data"
INDEX = json.loads((DATA / "expected.json").read_text())
CASES = sorted(INDEX["cases"])


def _expected(name):
    arr = read_csv(DATA / INDEX["cases"][name]["file"])  # the results format is fmpy-readable
    return list(arr.dtype.names), np.column_stack([arr[n] for n in arr.dtype.names])


def _compare(got, name):
    names, want = _expected(name)
    assert got.names == names
    assert got.data.shape == want.shape
    tol = INDEX["tolerances"]
    for i, column in enumerate(names):
        diff = np.abs(got.data[:, i] - want[:, i]).max()
        assert diff <= tol[column], (name, column, diff, tol[column])


def test_the_cases_cover_both_modes_and_a_saturated_human():
    cases = INDEX["cases"]
    assert {c["Controller.mode"] for c in cases.values()} == {0, 1}
    names, data = _expected("step_target_es_0.2s")
    fh = np.abs(data[:, names.index("Human.F_H_x")])
    assert (fh >= 100.0).mean() > 0.5 and fh.max() == 100.0  # the limit holds a good part of the window
    names, data = _expected("paper_baseline_0.2s")
    assert not data[:, names.index("Controller.F_R_x")].any()  # compensation only: no robot force
    assert set(INDEX["tolerances"]) == set(names)


@pytest.mark.parametrize("name", CASES)
def test_core_reproduces_expected_output(name):
    case = INDEX["cases"][name]
    got = simulate_closed_loop(case["parameters"], stop_time=INDEX["stop_time_s"], h=INDEX["h_s"],
                               output_interval=INDEX["output_every"], mode=case["Controller.mode"])
    _compare(got, name)


@pytest.mark.parametrize("name", CASES)
def test_fmus_reproduce_expected_output(fmus, name):
    case = INDEX["cases"][name]
    params = dict(case["parameters"], **{"Controller.mode": case["Controller.mode"]})
    options = MasterOptions(stop_time=INDEX["stop_time_s"], output_interval=INDEX["output_every"], parameters=params)
    with CoSimulation(read_ssd(SSP_DIR / "comanip.ssd"), options) as sim:
        got = sim.run()
    _compare(got, name)


TRAJECTORY = json.loads((DATA / "trajectory_10s.json").read_text())


@pytest.mark.parametrize("name", sorted(TRAJECTORY["cases"]))
def test_core_keeps_the_10s_trajectory(name):
    """The whole 10 s paper run (both modes) within 1e-12 m and rad of the one pinned by trajectory_10s.json's
    commit (the implementation before issue 26's rewrite for speed): a rewrite changes the last bits only."""
    case = TRAJECTORY["cases"][name]
    want = np.loadtxt(DATA / case["file"], delimiter=",", skiprows=1)
    got = simulate_closed_loop(stop_time=TRAJECTORY["stop_time_s"], h=TRAJECTORY["h_s"],
                               output_interval=TRAJECTORY["output_every"], mode=case["Controller.mode"])
    assert want.shape == (len(got), len(TRAJECTORY["columns"]))
    assert np.array_equal(got.time, want[:, 0])
    for i, column in enumerate(TRAJECTORY["columns"][1:], start=1):
        diff = np.abs(got[column] - want[:, i]).max()
        assert diff <= TRAJECTORY["tolerance_m"], (name, column, diff)
    # the pin is a trajectory that moves: the load travels about (0.2, -0.2) m
    assert abs(want[-1, 1] - want[0, 1]) > 0.1 and abs(want[-1, 2] - want[0, 2]) > 0.1
