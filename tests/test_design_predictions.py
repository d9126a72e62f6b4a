"""Every prediction at the parameters that are simulated (issue 33, item 1): ``design floquet`` and ``design sample``
honour --set, --step and --ssv or refuse in one line, and the sweep's ``floquet_radius`` is the point's own.

At h = 2e-4 s, a Jacobi host (D = 1) without compensation (D^ = 0), the boundary the analysis predicts is checked
by co-simulation (``comanip.simulate``) 0.5 kg either side: above it the run's estimate error decays, below it the
loop diverges."""

import json

import pytest
from comanip.controller.design import sample_analysis, spectral_radius_of
from comanip.controller.design.floquet import LoopSpec, mass_boundary, monodromy
from comanip.orchestrator.cli import main
from comanip.orchestrator.system.ssv import write_ssv

H = 2e-4  # [s] the step of issue 33's report
JACOBI_NO_COMPENSATION = ["--delay-steps", "1", "--compensation", "0"]


def design(capsys, *argv):
    code = main(["design", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def floquet_json(capsys, *argv):
    code, out, err = design(capsys, "floquet", *argv, "--json")
    assert err == "", err
    return code, json.loads(out)


def test_floquet_analyses_the_step_given_by_set_by_step_and_by_an_ssv(capsys, tmp_path):
    expected = spectral_radius_of(20.0, h=H, D=1, D_hat=0)
    assert expected > 1.0 > spectral_radius_of(20.0, D=1, D_hat=0)  # 7.97 at 0.2 ms; 0.990 at 0.1 ms
    ssv = tmp_path / "step.ssv"
    write_ssv(ssv, {"Controller.h": H})
    for how in (["--set", f"Controller.h={H}"], ["--step", str(H)], ["--ssv", str(ssv)]):
        code, d = floquet_json(capsys, "--mass", "20", *JACOBI_NO_COMPENSATION, *how)
        assert code == 1 and d["spectral_radius"] == expected and not d["stable"], how
        assert d["step_s"] == H and d["parameters"]["Controller.h"] == H


def test_floquet_honours_the_cycle_the_gains_and_the_person(capsys):
    for setting, spec in (("Controller.T0=0.004", {"Controller.T0": 0.004}),
                          ("Controller.K_0=80000", {"Controller.K_0": 80000.0}),
                          ("Controller.Phi=2", {"Controller.Phi": 2.0}),
                          ("Human.K=2000", {"Human.K": 2000.0}),
                          ("Human.T_p=0.2", {"Human.T_p": 0.2})):
        code, d = floquet_json(capsys, "--mass", "6.5", "--set", setting)
        assert d["spectral_radius"] == monodromy(LoopSpec(m=6.5, parameters=spec)).spectral_radius, setting
        assert d["spectral_radius"] != monodromy(LoopSpec(m=6.5)).spectral_radius, setting
    code, d = floquet_json(capsys, "--set", "Plant.m_final=20", "--set", "Controller.delay_steps=0",
                           "--delay-steps", "1", "--step", str(H))
    assert d["mass_kg"] == 20.0 and d["compensation"] == 0 and d["spectral_radius"] == pytest.approx(
        spectral_radius_of(20.0, h=H, D=1, D_hat=0), rel=1e-12)


@pytest.mark.parametrize("argv, message", [
    (["floquet", "--step", "1e-4", "--set", "Controller.h=2e-4"], "Controller.h = 0.0002 s and --step 0.0001"),
    (["floquet", "--set", "Plant.m_delta=40"], "Plant.m_delta = 40 kg: the analysis has a constant load"),
    (["floquet", "--set", "Plant.m_law=1"], "Plant.m_law = 1: the analysis has a constant load"),
    (["sample", "--set", "Controller.first_sample=1"], "Controller.first_sample is not in the estimation loop"),
    (["floquet", "--set", "Plant.m_final=20", "--mass", "10"], "Plant.m_final = 20 kg and --mass 10"),
    (["floquet", "--set", "Plant.m_final=20", "--mass-range", "5", "30"], "Plant.m_final = 20 kg and --mass-range"),
    (["floquet", "--set", "Controller.delay_steps=1", "--compensation", "0"],
     "Controller.delay_steps = 1 and --compensation 0"),
    (["sample", "--set", "Human.K=2000"], "Human.K is not in the estimation loop it analyses"),
    (["sample", "--set", "Controller.T0=0.004"], "Controller.T0 is not in the estimation loop"),
    (["sample", "--gains", "1e5,-5", "--set", "Controller.K_0=2e5"], "--gains and Controller.K_0"),
    (["sample", "--step", "1e-4", "--set", "Controller.h=2e-4"], "Controller.h = 0.0002 s and --step 0.0001"),
    (["floquet", "--ssv", "/nonexistent/x.ssv"], "--ssv /nonexistent/x.ssv:"),
])
def test_a_parameter_the_analysis_cannot_honour_is_refused_in_one_line(capsys, argv, message):
    code, out, err = design(capsys, *argv)
    assert code == 2 and out == "" and message in err and err.count("\n") == 1, err


def test_sample_analyses_the_estimator_parameters_given(capsys):
    code, out, err = design(capsys, "sample", "--set", f"Controller.h={H}", "--set", "Controller.K_0=80000",
                            "--set", "Controller.delay_steps=1", "--delay-steps", "1", "--json")
    d = json.loads(out)
    ref = sample_analysis([80000.0, -5.0], 10.0, 50.0, H, delay_steps=1, compensation=1)
    assert d["h"] == H and d["gains"] == [80000.0, -5.0] and d["compensation"] == [1]
    assert d["spectral_radius"] == ref.to_dict()["spectral_radius"]
    assert d["parameters"]["Controller.h"] == H


# ----------------------------------------------------------------------------- the h = 2e-4 boundary, simulated


@pytest.fixture(scope="module")
def boundary_2e4():
    """The lightest stable constant load at h = 2e-4 s, D = 1, D^ = 0 (issue 33: 28.40 kg), to 1 g."""
    b = mass_boundary(lambda m: monodromy(LoopSpec(m=m, D=1, D_hat=0, h=H, parameters={"Controller.h": H}))
                      .spectral_radius, 20.0, 40.0, 3, 1e-3)
    assert b.verdict == "boundary" and 20.0 < b.boundary < 40.0
    return b.boundary


def _simulate(mass, stop_time=3.0):
    from comanip import simulate

    return simulate(stop_time=stop_time, step=H, scheme="jacobi", mode="es",
                    parameters={"Plant.m_final": mass, "Plant.m_delta": 0.0, "Controller.delay_steps": 0})


def test_half_a_kilogram_above_the_h_2e4_boundary_the_cosimulation_decays(boundary_2e4, fmus):
    from comanip.orchestrator.sweep.classes import STABLE, point_class

    metrics = _simulate(boundary_2e4 + 0.5).metrics["es"]
    assert point_class("ok", metrics) == STABLE
    assert metrics["estimate_error_growth"] < 1.0 and metrics["saturated_fraction"] == 0.0


def test_half_a_kilogram_below_the_h_2e4_boundary_the_cosimulation_diverges(boundary_2e4, fmus):
    from comanip.orchestrator.errors import DIVERGED, SimulationError

    with pytest.raises(SimulationError) as caught:
        _simulate(boundary_2e4 - 0.5)
    assert caught.value.kind == DIVERGED and "(estimator diverged)" in str(caught.value)


# ----------------------------------------------------------------------------- the sweep's column


def test_a_sweep_point_at_step_2e4_with_a_radius_above_1_diverges(tmp_path, fmus):
    """Issue 33: Jacobi, no compensation, 20 kg at step 2e-4 diverged at 0.05 s while its column said 0.98996."""
    from comanip.orchestrator.sweep.runner import SweepOptions, prepare
    from comanip.orchestrator.sweep.spec import parse_spec
    from comanip.orchestrator.sweep.worker import run_point

    text = (f'scheme = "jacobi"\nstop_time = 0.3\nstep = {H}\n[fixed]\n"Plant.m_delta" = 0.0\n'
            '"Controller.delay_steps" = 0\n[[axis]]\nname = "Plant.m_final"\nvalues = [20.0]\n')
    path = tmp_path / "step.toml"
    path.write_text(text)
    plan = prepare(parse_spec(text, path), SweepOptions(table=tmp_path / "t.parquet", in_process=True))
    (task,) = plan.tasks
    assert task["step"] == H and task["params"]["Controller.h"] == H
    row = run_point(task)
    assert row["floquet_radius"] == spectral_radius_of(20.0, h=H, D=1, D_hat=0) > 1.0
    assert row["status"] == row["class"] == "diverged" and row["t_end_s"] < 0.3, row["message"]
