"""``comanip design``: analyze, synthesize, sample, cycle -- text, JSON, SSV and errors."""

import json
import shutil
import subprocess
import sys

import cvxpy as cp
import pytest
from comanip.orchestrator.cli import main
from comanip.orchestrator.system.ssv import read_ssv


def run(capsys, *argv):
    code = main(["design", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def run_json(capsys, *argv):
    code, out, err = run(capsys, *argv, "--json")
    return code, json.loads(out), err


# ----------------------------------------------------------------------------- analyze


def test_analyze_paper_text(capsys):
    code, out, err = run(capsys, "analyze", "--gains", "1e5,-5", "--mass", "10", "50", "--rho", "4000")
    assert code == 0 and err == ""
    assert "certified       yes" in out
    assert "rho_max         4444.44 1/s" in out
    assert "bound 3*4/rho = 3 ms" in out
    assert "same on both axes" in out


def test_analyze_paper_json(capsys):
    code, a, _ = run_json(capsys, "analyze", "--gains", "1e5,-5", "--mass", "10", "50", "--rho", "4000")
    assert code == 0
    assert a["certified"] is True
    assert a["rho_max"] == pytest.approx(2e5 / 45, rel=1e-3)
    assert a["P"] == [[pytest.approx(1.0)]]
    assert a["settling_time_bound_s"] == pytest.approx(0.003)
    assert a["iss_gain"] == pytest.approx(0.001)
    assert a["T0_min_s"] == pytest.approx(0.003)
    assert a["settling_time_exact_s"] == pytest.approx(0.0013481, rel=1e-4)


def test_analyze_json_through_the_console_script(tmp_path):
    exe = shutil.which("comanip")
    cmd = [exe] if exe else [sys.executable, "-m", "comanip"]
    proc = subprocess.run(
        cmd + ["design", "analyze", "--gains", "1e5,-5", "--mass", "10", "50", "--json"],
        capture_output=True, text=True, timeout=120, cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    a = json.loads(proc.stdout)
    assert a["certified"] is True and a["rho_max"] == pytest.approx(4444.44, rel=1e-3)
    for key in ("P", "settling_time_bound_s", "settling_time_exact_s", "iss_gain", "T0_min_s"):
        assert a[key] is not None


def test_analyze_not_certifiable_exits_1_with_the_reason(capsys):
    code, a, _ = run_json(capsys, "analyze", "--gains", "1e5,0,0", "--mass", "10", "50")
    assert code == 1
    assert a["certified"] is False and "not Hurwitz" in a["reason"]


def test_analyze_write_ssv_round_trips(capsys, tmp_path):
    path = tmp_path / "paper.ssv"
    code, out, _ = run(capsys, "analyze", "--gains", "1e5,-5", "--mass", "10", "50", "--write-ssv", str(path))
    assert code == 0 and f"wrote {path}" in out
    values = read_ssv(path)
    assert values == {
        "Controller.p": 1, "Controller.K_0": 1e5, "Controller.K_1": -5.0,
        "Controller.M_min": 10.0, "Controller.M_max": 50.0,
    }  # fmt: skip
    assert isinstance(values["Controller.p"], int) and isinstance(values["Controller.K_1"], float)


def test_analyze_refuses_to_write_uncertified_gains(capsys, tmp_path):
    path = tmp_path / "bad.ssv"
    code, _, err = run(capsys, "analyze", "--gains", "1e5,0,0", "--mass", "10", "50", "--write-ssv", str(path))
    assert code == 2 and not path.exists()
    assert "not writing" in err and len(err.strip().splitlines()) == 1


# ----------------------------------------------------------------------------- synthesize


def test_synthesize_json_and_ssv(capsys, tmp_path):
    path = tmp_path / "p2.ssv"
    code, s, _ = run_json(
        capsys, "synthesize", "--p", "2", "--Kp", "0", "--mass", "10", "50", "--rho", "2000", "--write-ssv", str(path)
    )
    assert code == 0
    assert len(s["gains"]) == 3 and s["gains"][-1] == 0.0
    assert s["analysis"]["certified"] and s["analysis"]["rho_max"] >= 2000.0
    assert s["sampled"]["stable"] is True
    values = read_ssv(path)
    assert values["Controller.p"] == 2
    assert [values[f"Controller.K_{i}"] for i in range(3)] == s["gains"]
    assert (values["Controller.M_min"], values["Controller.M_max"]) == (10.0, 50.0)


def test_synthesize_accepts_a_negative_Kp(capsys):
    code, s, _ = run_json(capsys, "synthesize", "--p", "1", "--Kp", "-5", "--mass", "10", "50", "--rho", "4000")
    assert code == 0
    assert s["gains"][0] == pytest.approx(4004.0 * 45.0 / 2.0, rel=1e-6) and s["gains"][1] == -5.0


def test_synthesize_text_warns_when_the_sampled_loop_is_unstable(capsys):
    code, out, _ = run(capsys, "synthesize", "--p", "2", "--Kp", "0", "--mass", "10", "50", "--rho", "4000")
    assert code == 0
    assert "warning: the sampled loop is unstable at h = 0.0001 s" in out


# ----------------------------------------------------------------------------- sample


def test_sample_json_and_plot(capsys, tmp_path):
    png = tmp_path / "radius.png"
    code, s, _ = run_json(
        capsys, "sample", "--gains", "1e5,-5", "--mass", "10", "50", "--step", "1e-4", "--plot", str(png)
    )
    assert code == 0
    assert s["stable"] is True
    assert all(len(row) == 2 and row[1] < 1.0 for row in s["spectral_radius"])
    assert s["min_stable_mass"] == pytest.approx(5.0, rel=1e-4)
    assert s["max_stable_step_s"] == pytest.approx(3e-4, rel=1e-4)
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_sample_with_the_paper_arm_inertia(capsys):
    code, s, _ = run_json(
        capsys, "sample", "--gains", "1e5,-5", "--mass", "10", "50", "--step", "1e-4", "--arm-inertia", "paper"
    )
    assert code == 0
    assert s["arm_inertia"] == [pytest.approx(2 / 3), pytest.approx(8 / 3)]
    assert 3.2e-4 < s["max_stable_step_s"] < 3.3e-4


def test_sample_unstable_exits_1(capsys):
    code, out, _ = run(capsys, "sample", "--gains", "1e5,-5", "--mass", "10", "50", "--step", "4e-4")
    assert code == 1
    assert "UNSTABLE" in out and "stable over [10, 50] kg: NO" in out


# ----------------------------------------------------------------------------- cycle


def test_cycle_paper_psi_7_with_the_vibration_warning(capsys):
    code, c, _ = run_json(capsys, "cycle", "--T", "0.01", "--T0", "0.005", "--Phi", "3", "--settling", "0.003")
    assert code == 0
    assert c["Psi"] == pytest.approx(7.0)
    assert len(c["warnings"]) == 1 and "40-300 Hz" in c["warnings"][0]


def test_cycle_text(capsys):
    code, out, _ = run(capsys, "cycle", "--T", "0.002", "--T0", "0.001", "--Phi", "3")
    assert code == 0 and "Psi = (Phi T + T0)/(T - T0) = 7" in out and "no rule broken" in out


# ----------------------------------------------------------------------------- errors


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["analyze", "--gains", "1e5,abc", "--mass", "10", "50"], "--gains '1e5,abc': K_1 = 'abc' is not a number"),
        (["analyze", "--gains", "1e5", "--mass", "10", "50"], "parameter p = 0"),
        (["analyze", "--gains", "1e5,-5,1", "--mass", "10", "50"], "K_1 = -5.0 is out of range: allowed >= 0"),
        (["analyze", "--gains", "1e5,-10", "--mass", "10", "50"], "K_1 = -10.0 is out of range: allowed > -M_min"),
        (["synthesize", "--p", "1", "--Kp", "-20", "--mass", "10", "50", "--rho", "1000"], "allowed > -M_min"),
        (["synthesize", "--p", "0", "--Kp", "0", "--mass", "10", "50", "--rho", "1000"], "parameter p = 0"),
        (["synthesize", "--p", "1", "--Kp", "0", "--mass", "10", "50", "--rho", "-1"], "parameter rho = -1.0"),
        (["sample", "--gains", "1e5,-5", "--mass", "10", "50", "--step", "0"], "parameter h = 0.0"),
        (["cycle", "--T", "0.01", "--T0", "0.02", "--Phi", "3"], "parameter T0 = 0.02"),
    ],
)
def test_user_errors_are_one_line_exit_2(capsys, argv, needle):
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1
    assert err.startswith("comanip design: error: ") and needle in err


def test_solver_failure_is_reported_as_such(capsys, monkeypatch):
    def broken(self, *args, **kwargs):
        raise cp.error.SolverError("simulated breakdown")

    monkeypatch.setattr(cp.Problem, "solve", broken)
    code, out, err = run(capsys, "analyze", "--gains", "1e5,-5", "--mass", "10", "50")
    assert code == 3 and out == ""
    assert err.startswith("comanip design analyze: error: solver failed: ") and "infeasible" not in err
    code, _, err = run(capsys, "synthesize", "--p", "1", "--Kp", "0", "--mass", "10", "50", "--rho", "1000")
    assert code == 3 and "solver failed" in err


def test_design_without_subcommand_prints_help(capsys):
    code, _, err = run(capsys)
    assert code == 2 and "analyze" in err and "synthesize" in err


# ----------------------------------------------------------------------------- defaults and the host's delay


def test_every_subcommand_defaults_to_the_paper_case(capsys):
    code, a, _ = run_json(capsys, "analyze")
    assert code == 0 and a["gains"] == [1e5, -5.0] and [a["M_min"], a["M_max"]] == [10.0, 50.0]
    assert a["rho_max"] == pytest.approx(4444.44, rel=1e-3)
    code, s, _ = run_json(capsys, "sample")
    assert code == 0 and s["h"] == 1e-4 and s["delay_steps"] == [0]
    assert s["min_stable_mass"] == pytest.approx(5.0, rel=1e-4)
    code, c, _ = run_json(capsys, "cycle")
    assert code == 0 and c["Psi"] == pytest.approx(7.0)


def test_sample_with_a_jacobi_host_delay(capsys):
    # The paper's controller (delay_steps 0) under one step of host delay: unstable below 12.07 kg.
    code, s, _ = run_json(capsys, "sample", "--delay-steps", "1", "--compensation", "0")
    assert code == 1 and s["stable"] is False
    assert s["min_stable_mass"] == pytest.approx(12.07, abs=0.01)
    assert s["delay_steps"] == [1] and s["compensation"] == [0]
    # Told the delay (the FMU's default delay_steps = 1): stable for host delays 0, 1 and 2.
    code, s, _ = run_json(capsys, "sample", "--delay-steps", "0,1,2", "--compensation", "1", "--arm-inertia", "paper")
    assert code == 0 and s["stable"] is True
    assert [d["delay_steps"] for d in s["by_delay"]] == [0, 1, 2]
    assert s["worst_radius"] == pytest.approx(max(d["worst_radius"] for d in s["by_delay"]))
    code, out, _ = run(capsys, "sample", "--delay-steps", "0,1,2", "--compensation", "1")
    assert code == 0 and "host delay 2 (delay_steps 1): stable" in out


def test_synthesize_for_several_delays_lowers_rho_until_all_are_stable(capsys):
    code, d, _ = run_json(capsys, "synthesize", "--delay-steps", "0,1,2", "--compensation", "0")
    assert code == 0
    assert d["rho_requested"] == 4000.0 and d["rho_lowered"] is True
    assert 1000.0 < d["rho"] < 4000.0
    assert d["sampled"]["stable"] is True and d["sampled"]["worst_radius"] < 0.99
    assert all(b["stable"] for b in d["sampled"]["by_delay"])
    # and the gains it gives are what the sampled analysis of the same delays calls stable
    gains = ",".join(repr(k) for k in d["gains"])
    code, s, _ = run_json(capsys, "sample", "--gains", gains, "--delay-steps", "0,1,2", "--compensation", "0")
    assert code == 0 and s["worst_radius"] == pytest.approx(d["sampled"]["worst_radius"])


@pytest.mark.parametrize("bad", ["x", "-1", "1,,2", "99"])
def test_bad_delay_list_is_one_line(capsys, bad):
    code, out, err = run(capsys, "sample", "--delay-steps", bad)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and "--delay-steps" in err
