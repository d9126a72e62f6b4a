"""The felt amplification is what the arm really did to the load: m x'' - F_H, from the run's own CSV.

With the controller's nominal arm off by a factor s, the commanded amplification (its F_R over F_H)
is Phi / s, whatever the arm does; the felt one (the plant's F_load) is the force the load really
got.  Checked here through ``comanip run``: the per-cycle median of mean(m x'' - F_H) / mean(F_H),
computed from the CSV's load position, mass and human force alone (central differences of x), is
metrics.json's ``amplification_felt``.
"""

import json
import subprocess
import sys

import numpy as np
import pytest
from comanip.orchestrator.cosim.results import Result

ARM = {"l1": 0.6, "l2": 0.6, "m1": 2.0, "m2": 2.0, "J1": 0.06, "J2": 0.06}
T, N_T = 0.01, 100


def _felt_from_the_csv(r, axis, min_force=1.0):
    """Per full cycle with |mean F_H| > min_force: mean(m x'' - F_H) / mean(F_H), from x, m and F_H only."""
    h = r.time[1] - r.time[0]
    x, m, fh = r[f"Plant.{axis}"], r["Plant.m_load"], r[f"Human.F_H_{axis}"]
    v = np.gradient(x, h)  # the load's velocity, central differences (second order) of its position
    # over step k the arm exerts m (v_k+1 - v_k) / h - F_H,k (m at the step's middle: the mean of its ends)
    m_mid = 0.5 * (m[1:] + m[:-1])
    arm = m_mid * np.diff(v) / h - fh[:-1]
    ratios = []
    for start in range(N_T, (len(arm) // N_T - 1) * N_T, N_T):  # full cycles, not the first (differences settle)
        f_h = fh[start:start + N_T].mean()
        if abs(f_h) > min_force:
            ratios.append(arm[start:start + N_T].mean() / f_h)
    return float(np.median(ratios)), len(ratios)


@pytest.mark.parametrize("s", [0.7, 1.0, 1.3])
def test_the_felt_amplification_is_m_x_dd_minus_F_H_from_the_csv(fmus, tmp_path, s):
    sets = [f"--set=Controller.{k}={s * v!r}" for k, v in ARM.items()]
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "comanip", "run", "--mode", "es", "--stop-time", "1.5", "--no-plots",
                           "--out", str(out), *sets], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    m = json.loads((out / "metrics.json").read_text())["es"]
    r = Result.from_csv(out / "es.csv")
    for i, axis in enumerate("xy"):
        from_csv, counted = _felt_from_the_csv(r, axis)
        assert counted > 20
        assert m["amplification_felt"][i] == pytest.approx(from_csv, rel=2e-3), (axis, m["amplification_felt"])
    # the commanded amplification is Phi / s (the controller's own model), the felt one stays near 3
    assert m["amplification_commanded"] == pytest.approx([3.0 / s, 3.0 / s], rel=0.02)
    assert all(2.7 < a < 3.4 for a in m["amplification_felt"])
    if s == 1.0:
        assert m["amplification_felt"] == pytest.approx(m["amplification_commanded"], abs=0.01)
