"""The Plant's mass laws (plant/mass_laws.py, plant/parameters.py mass_law_of): exponential, square wave, table.

Unit tests of the laws' values at times where the answer is known by hand, their one-line refusals, and the laws
selected by parameters end to end: `comanip run --set`, an SSV, a sweep point.  The C twin is held to these laws
bit for bit by tests/test_native_models.py and tests/test_native_fmus.py.
"""

import math
import subprocess
import sys

import pytest
from comanip.plant.mass_laws import PiecewiseLinearMass, SquareWaveMass
from comanip.plant.parameters import PLANT_PARAMETERS, PLANT_RANGES, make_plant
from comanip.plant.validation import ParameterError
from fmpy.util import read_csv

SQUARE = {"m_law": 1, "m_a": 40.0, "m_b": 15.0, "m_period": 0.02, "m_start": 0.00505}  # switches off the 0.1 ms grid
TABLE = {"m_law": 2, "m_points": 3, "m_t0": 0.01, "m_m0": 50.0, "m_t1": 0.03, "m_m1": 10.0, "m_t2": 0.05,
         "m_m2": 30.0}


def test_the_square_wave_is_m_a_before_its_start_and_over_each_first_half_period():
    law = make_plant(SQUARE).mass
    assert [law(t) for t in (0.0, 0.005, 0.0051, 0.0150, 0.0151, 0.025, 0.0251, 1.0053, 1.0153)] == \
        [40.0, 40.0, 40.0, 40.0, 15.0, 15.0, 40.0, 40.0, 15.0]
    assert SquareWaveMass(40.0, 15.0, 0.02).bounds() == (15.0, 40.0)


def test_the_table_interpolates_linearly_and_is_constant_beyond_its_ends():
    law = make_plant(TABLE).mass
    assert law(0.0) == 50.0 and law(0.01) == 50.0 and law(0.03) == 10.0 and law(0.05) == 30.0 and law(9.0) == 30.0
    assert law(0.02) == pytest.approx(30.0, abs=1e-12)  # half way from 50 to 10
    assert law(0.045) == pytest.approx(25.0, abs=1e-12)  # three quarters of the way from 10 to 30
    assert law(math.nan) == 30.0  # a NaN time: the last mass (the C twin's too)
    assert PiecewiseLinearMass([0.0], [7.0])(3.0) == 7.0


def test_the_default_law_is_today_s_exponential():
    plant = make_plant()
    assert PLANT_PARAMETERS["m_law"][0] == 0
    assert plant.mass(0.0) == 50.0 and plant.mass(2.0) == 10.0 + 40.0 * math.exp(-1.0)


@pytest.mark.parametrize("values, words", [
    ({"m_law": 3}, "parameter m_law = 3 is out of range: allowed an integer in [0, 2]"),
    ({"m_period": 0.0}, "parameter m_period = 0.0 is out of range: allowed > 0"),
    ({"m_points": 9}, "parameter m_points = 9 is out of range: allowed an integer in [1, 8]"),
    ({**TABLE, "m_t2": 0.03}, "parameter m_t2 = 0.03 is out of range: allowed > m_t1 = 0.03 (strictly increasing"),
    ({"m_m5": -1.0}, "parameter m_m5 = -1.0 is out of range: allowed > 0"),
])
def test_a_bad_mass_law_parameter_is_a_one_line_parameter_error(values, words):
    with pytest.raises(ParameterError) as caught:
        make_plant(values)
    assert words in str(caught.value) and "\n" not in str(caught.value)


def test_every_mass_law_parameter_has_a_declared_range_or_is_any_real():
    names = [n for n in PLANT_PARAMETERS if n.startswith("m_")]
    assert set(PLANT_RANGES) >= {n for n in names if n not in ("m_delta", "m_start")}


def _run(tmp_path, *args):
    return subprocess.run([sys.executable, "-m", "comanip", "run", "--mode", "es", "--stop-time", "0.06",
                           "--no-plots", "--out", str(tmp_path), *args], capture_output=True, text=True, timeout=300)


def test_comanip_run_takes_the_square_wave_from_set(fmus, tmp_path):
    sets = [a for name, value in SQUARE.items() for a in ("--set", f"Plant.{name}={value}")]
    out = _run(tmp_path, *sets)
    assert out.returncode == 0, out.stderr
    rows = read_csv(tmp_path / "es.csv")
    law = SquareWaveMass(40.0, 15.0, 0.02, 0.00505)
    assert list(rows["Plant.m_load"]) == [law(t) for t in rows["time"]]
    assert set(rows["Plant.m_load"]) == {40.0, 15.0}


def test_comanip_run_takes_the_table_from_an_ssv(fmus, tmp_path):
    from comanip.orchestrator.system.ssv import write_ssv

    ssv = write_ssv(tmp_path / "table.ssv", {f"Plant.{name}": value for name, value in TABLE.items()})
    out = _run(tmp_path / "out", "--ssv", str(ssv))
    assert out.returncode == 0, out.stderr
    rows = read_csv(tmp_path / "out" / "es.csv")
    law = PiecewiseLinearMass([0.01, 0.03, 0.05], [50.0, 10.0, 30.0])
    assert list(rows["Plant.m_load"]) == pytest.approx([law(t) for t in rows["time"]], rel=1e-12)  # t: k h


def test_a_table_whose_times_do_not_increase_is_refused_in_one_line(fmus, tmp_path):
    out = _run(tmp_path, "--set", "Plant.m_law=2", "--set", "Plant.m_t1=0.0")
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "m_t1 = 0.0 is out of range: allowed > m_t0 = 0.0 (strictly increasing times)" in \
        lines[0] and "Traceback" not in out.stderr


def test_a_sweep_point_runs_a_square_wave():
    from comanip.orchestrator.sweep.worker import run_point

    params = {f"Plant.{k}": v[0] for k, v in PLANT_PARAMETERS.items()}
    params.update({f"Plant.{k}": v for k, v in SQUARE.items()})
    row = run_point({"point": 0, "params": params, "scheme": "gauss-seidel", "stop_time": 0.05, "step": 1e-4,
                     "in_process": True, "digest": None, "floquet": False})
    assert row["status"] == "ok", row["message"]
