"""Every parameter rule rejects a bad value with a message naming the parameter, the value and the range."""

import math

import pytest
from comanip.controller.parameters import controller_params
from comanip.plant.arm import PAPER_ARM, check_regular
from comanip.plant.parameters import make_human, make_plant
from comanip.plant.validation import ParameterError, SingularJacobianError, check_step

CASES = [
    # (factory, bad values, parameter named, words of the allowed range)
    (controller_params, {"h": 0.0}, "h", "> 0"),
    (controller_params, {"h": -1e-4}, "h", "> 0"),
    (controller_params, {"T0": 0.0}, "T0", "> 0"),
    (controller_params, {"T0": 0.01}, "T0", "0 < T0 < T"),
    (controller_params, {"T0": 0.02}, "T0", "0 < T0 < T"),
    (controller_params, {"T": 0.01005}, "T", "whole multiple of the macro step"),
    (controller_params, {"T0": 0.00505}, "T0", "whole multiple of the macro step"),
    (controller_params, {"Phi": -0.5}, "Phi", ">= 0"),
    (controller_params, {"p": 0}, "p", "integer"),
    (controller_params, {"p": 1.5}, "p", "integer"),
    (controller_params, {"p": 9}, "p", "[1, 5]"),
    (controller_params, {"p": 2, "K_0": 1e5, "K_1": -3.0, "K_2": 1.0}, "K_1", ">= 0"),
    (controller_params, {"K_0": -1e5}, "K_0", ">= 0"),
    (controller_params, {"K_1": -10.0}, "K_1", "m + K_p > 0"),
    (controller_params, {"M_min": 0.0}, "M_min", "> 0"),
    (controller_params, {"M_min": 60.0}, "M_max", ">= M_min"),
    (controller_params, {"l1": -0.6}, "l1", "> 0"),
    (controller_params, {"J2": 0.0}, "J2", "> 0"),
    (controller_params, {"mode": 2}, "mode", "0 (compensation only) or 1"),
    (controller_params, {"T": math.nan}, "T", "finite"),
    (controller_params, {"bogus": 1.0}, "Controller.bogus", "one of"),
    (make_plant, {"l2": 0.0}, "l2", "> 0"),
    (make_plant, {"m1": -2.0}, "m1", "> 0"),
    (make_plant, {"J1": -0.06}, "J1", "> 0"),
    (make_plant, {"m_final": 0.0}, "m_final", "> 0"),
    (make_plant, {"m_tau": 0.0}, "m_tau", "> 0"),
    (make_plant, {"m_delta": -20.0}, "m_delta", "> -m_final"),
    (make_plant, {"substeps": 0}, "substeps", "integer in [1, 1000]"),
    (make_plant, {"substeps": 3000000000}, "substeps", "integer in [1, 1000]"),
    (controller_params, {"delay_steps": -1}, "delay_steps", "integer in [0, 4]"),
    (controller_params, {"delay_steps": 5}, "delay_steps", "integer in [0, 4]"),
    (controller_params, {"delay_steps": 1.5}, "delay_steps", "integer in [0, 4]"),
    (controller_params, {"T": 0.0004, "T0": 0.0002, "delay_steps": 2}, "delay_steps", "< T0 / h = 2"),
    (controller_params, {"F_H_max": 0.0}, "F_H_max", "> 0"),
    (make_human, {"F_max": 0.0}, "F_max", "> 0"),
    (make_human, {"T_p": 0.0}, "T_p", "> 0"),
    (make_human, {"t_move": -1.0}, "t_move", ">= 0"),
]


@pytest.mark.parametrize("factory, values, name, allowed", CASES, ids=[f"{c[2]}-{i}" for i, c in enumerate(CASES)])
def test_bad_parameter_named_with_value_and_range(factory, values, name, allowed):
    with pytest.raises(ParameterError) as info:
        factory(values)
    msg = str(info.value)
    assert f"parameter {name} = " in msg
    bad = values.get(name.split(".")[-1], 50.0)  # M_max: its default is the value shown
    assert f"= {bad!r} " in msg
    assert allowed in msg


def test_macro_step_rule():
    with pytest.raises(ParameterError, match=r"parameter h = 0.0 .* > 0"):
        check_step(0.0)


def test_paper_parameters_accepted():
    p = controller_params()
    assert (p.n_T, p.n_T0, p.gains) == (100, 50, (1e5, -5.0))
    assert p.Psi == pytest.approx(7.0)


@pytest.mark.parametrize("th1, th2", [(0.3, 0.3), (0.3, 0.3 + math.pi), (1.0, 1.0 + 1e-9)])
def test_singular_jacobian_is_a_clear_error(th1, th2):
    with pytest.raises(SingularJacobianError, match="Jacobian J\\(q\\) is singular"):
        check_regular(PAPER_ARM, th1, th2)


def test_controller_step_at_singularity_raises_not_nan():
    from comanip.controller.parameters import make_controller

    c = make_controller()
    with pytest.raises(SingularJacobianError):
        c.step(0.0, 0.5, 0.5, 0.0, 0.0)
