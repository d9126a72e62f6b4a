"""The README's claims table against a real run: `comanip run` (paper scenario, 10 s, both modes) once.

The numbers are read from README.md itself, so the table and this test cannot drift apart: each is
asserted within the tolerance of the digits the table states (and the paper's Phi = 3 within 0.05).
"""

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from comanip.orchestrator.cosim.results import Result

README = Path(__file__).resolve().parents[1] / "README.md"


def _row(claim):
    """The 'measured here' cell of the claims table's row that starts with ``claim``."""
    for line in README.read_text().splitlines():
        if line.startswith(f"| {claim}"):
            return re.split(r"(?<!\\)\|", line)[2]  # cells split at the pipes that are not escaped
    raise AssertionError(f"README: no claims-table row starting {claim!r}")


def _numbers(pattern, text):
    m = re.search(pattern, text)
    assert m, f"README: {pattern!r} not in {text!r}"
    return [float(g) for g in m.groups()]


def _digits(x):
    """Half a unit of the last digit the README gives for ``x`` (its tolerance)."""
    text = repr(x)
    decimals = len(text.split(".")[1].rstrip("0")) if "." in text and "e" not in text else 0
    return 0.5 * 10 ** -decimals


@pytest.fixture(scope="module")
def run(fmus, tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    proc = subprocess.run([sys.executable, "-m", "comanip", "run", "--no-plots", "--out", str(out)],
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["provenance"]["experiment"]["stop_time_s"] == 10.0 and metrics["es"]["steps"] == 100000
    return metrics, out


@pytest.mark.slow
def test_the_readme_claims_table_is_what_the_run_shows(run):
    metrics, out = run
    es, base = metrics["es"], metrics["baseline"]

    # "not borne out": E/S gets within 1 cm sooner than the baseline, which overshoots
    t_es, t_base, overshoot_cm = _numbers(r"within 1 cm of the target at ([\d.]+) s with E/S, ([\d.]+) s with the "
                                          r"baseline, which also overshoots by ([\d.]+) cm", _row('"the desired'))
    assert es["t_within_1cm_s"] == pytest.approx(t_es, abs=_digits(t_es) + 1e-4)
    assert base["t_within_1cm_s"] == pytest.approx(t_base, abs=_digits(t_base) + 1e-4)
    assert es["t_within_1cm_s"] < base["t_within_1cm_s"] - 0.05
    b = Result.from_csv(out / "baseline.csv")
    overshoot = max(np.abs(b[f"Plant.{a}"] - b[f"Plant.{a}"][0]).max()
                    - abs(b[f"Human.{a}_d"][-1] - b[f"Plant.{a}"][0]) for a in "xy")  # beyond the target, per axis
    assert 100 * overshoot == pytest.approx(overshoot_cm, abs=_digits(overshoot_cm))

    # saturation: E/S never, the baseline a stated fraction of the time; E/S's peak force
    peak_x, peak_y, sat_pct = _numbers(r"E/S peak \\\|F_H\\\| ([\d.]+) N \(x\), ([\d.]+) N \(y\), never saturated; "
                                       r"baseline at the ±100 N limit ([\d.]+) % of the time", _row("only with E/S"))
    assert es["saturated_fraction"] == 0.0
    assert 100 * base["saturated_fraction"] == pytest.approx(sat_pct, abs=_digits(sat_pct))
    assert es["peak_F_H"] == pytest.approx([peak_x, peak_y], abs=_digits(peak_x)) and max(base["peak_F_H"]) == 100.0

    # amplification: the paper's 3, and the digits the README gives
    amp_x, amp_y = _numbers(r"\*\*([\d.]+) \(x\), ([\d.]+) \(y\)\*\*", _row("amplification"))
    assert es["amplification_commanded"] == pytest.approx([3.0, 3.0], abs=0.05)
    assert es["amplification_commanded"] == pytest.approx([amp_x, amp_y], abs=_digits(amp_x))
    n_cycles, mean_x, mean_y, ratio_x, ratio_y = _numbers(
        r"\((\d+) cycles with .*the mean of those ratios ([\d.]+) / ([\d.]+); the ratio of the means over all of "
        r"them, ([\d.]+) / ([\d.]+),", _row("amplification"))
    assert es["amplification_commanded_cycles"] == [n_cycles, n_cycles]
    assert es["amplification_commanded_mean_per_cycle"] == pytest.approx([mean_x, mean_y], abs=_digits(mean_x))
    assert es["amplification_commanded_ratio_of_means"] == pytest.approx([ratio_x, ratio_y], abs=_digits(ratio_x))
    assert base["amplification_commanded"] == [0.0, 0.0]
    felt_x, felt_y = _numbers(r"felt, .*?\*\*([\d.]+) \(x\), ([\d.]+) \(y\)\*\*", _row("amplification"))
    assert es["amplification_felt"] == pytest.approx([felt_x, felt_y], abs=_digits(felt_x))

    # the estimate and the set point
    err_mean, err_max, counted = _numbers(r"mean ([\d.]+) %, max ([\d.]+) % \((\d+) cycles", _row("the estimate"))
    assert 100 * es["estimate_error_mean"] == pytest.approx(err_mean, abs=_digits(err_mean))
    assert 100 * es["estimate_error_max"] == pytest.approx(err_max, abs=_digits(err_max))
    assert es["cycles_counted"] == counted
    final_es, final_base = _numbers(r"final error ([\d.e-]+) m \(E/S\), ([\d.e-]+) m \(baseline\)",
                                    _row("the set point"))
    assert es["final_error_m"] == pytest.approx(final_es, rel=0.05)
    assert base["final_error_m"] == pytest.approx(final_base, rel=0.05)
