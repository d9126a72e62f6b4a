"""The design tools' Python API (controller/design/loop_matrices.py, docs/design-api.md): the matrices are the
ones ``design floquet`` analyses, the StateSpace objects carry them, and the docs' python-control example holds."""

import re
from pathlib import Path

import numpy as np
import pytest
from comanip.controller.design import (
    cycle_matrices,
    loop_spec,
    spectral_radius_of,
    step_matrices,
)
from comanip.controller.design.floquet import CycleLoop, LoopSpec, mass_boundary, monodromy

from tests.optional import import_optional

DOCS = Path(__file__).resolve().parents[1] / "docs"


def _control():
    return import_optional("control", "python-control: pip install 'comanip[control]'")


@pytest.mark.parametrize("D, D_hat", [(0, 0), (1, 0), (2, 1)])
def test_the_step_matrices_multiply_to_the_monodromy_floquet_analyses(D, D_hat):
    spec = loop_spec(14.0, D=D, D_hat=D_hat)
    lm = step_matrices(spec)
    mono = monodromy(spec)
    n_T = round(spec.parameters.get("Controller.T", 0.01) / spec.h)
    assert lm.A.shape == (n_T, len(lm.names), len(lm.names)) and lm.B.shape == (n_T, len(lm.names), 2)
    product = np.eye(len(lm.names))
    for A in lm.A:
        product = A @ product
    assert np.abs(product - lm.monodromy).max() <= 1e-12 * np.abs(product).max()
    assert lm.radius == pytest.approx(mono.spectral_radius, rel=1e-6)
    assert cycle_matrices(spec).radius == pytest.approx(mono.spectral_radius, rel=1e-12)
    assert "ctrl.sent_x[0]" not in lm.names if D_hat == 0 else "ctrl.sent_x[0]" in lm.names


def test_the_parameters_given_are_the_ones_analysed():
    """h, T0, the human's K: each changes the loop the API builds, as the same names in a LoopSpec do."""
    base = spectral_radius_of(20.0, D=1, D_hat=0)
    at_2e4 = spectral_radius_of(20.0, h=2e-4, D=1, D_hat=0)
    assert base < 1.0 < at_2e4  # issue 33: 0.990 at 0.1 ms, 7.97 at 0.2 ms
    same = LoopSpec(m=20.0, D=1, D_hat=0, h=2e-4, parameters={"Controller.h": 2e-4})
    assert at_2e4 == monodromy(same).spectral_radius
    assert spectral_radius_of(20.0, h=2e-4, D=1, D_hat=0, T0=0.004) != at_2e4
    stiff = spectral_radius_of(6.5, K=2000.0)
    assert stiff == monodromy(LoopSpec(m=6.5, parameters={"Human.K": 2000.0})).spectral_radius
    assert spectral_radius_of(6.5) < 1.0 < stiff  # issue 33: 0.994 at K = 500, 1.094 at 2000
    with pytest.raises(ValueError, match="Controller.h"):
        LoopSpec(m=10.0, h=1e-4, parameters={"Controller.h": 2e-4})


def test_the_lifted_system_predicts_the_nonlinear_loop_over_three_cycles():
    spec = loop_spec(15.0, D=1, D_hat=0)
    lm = cycle_matrices(spec)
    u = np.array([2e-6, -1e-6])  # [m] the human's target moved off the pose
    loop = CycleLoop(spec)
    x_star = loop.get_state()
    keep = [i for i, (n, *_) in enumerate(loop.layout()) if n in lm.names]
    loop.human.origin = (loop.human.origin[0] + u[0], loop.human.origin[1] + u[1])
    x, lin = x_star, np.zeros(len(lm.names))
    for c in range(3):
        x = loop.run_cycle(x, c)
        lin = lm.monodromy @ lin + lm.B_cycle @ u
        loop.set_state(x)
        y = np.array(loop.plant_out()[4:6]) - np.array(CycleLoop(spec).plant_out()[4:6])
        assert np.abs(y - lm.C @ lin).max() <= 1e-3 * np.abs(y).max()
    dx = (x - x_star)[keep]
    assert np.abs(dx - lin).max() <= 1e-3 * np.abs(dx).max()


def test_the_state_spaces_carry_the_matrices():
    control = _control()
    from comanip.controller.design import cycle_state_space, step_state_spaces

    spec = loop_spec(12.0, D=1, D_hat=1)
    systems = step_state_spaces(spec)
    lm = step_matrices(spec)
    assert len(systems) == lm.A.shape[0] and all(s.dt == spec.h for s in systems)
    assert all(np.array_equal(s.A, A) and np.array_equal(s.B, B) for s, A, B in zip(systems, lm.A, lm.B))
    lifted = cycle_state_space(spec)
    assert lifted.dt == pytest.approx(0.01) and lifted.ninputs == 2 and lifted.noutputs == 2
    poles = np.sort(np.abs(control.poles(lifted)))[::-1]
    assert poles[0] == pytest.approx(monodromy(spec).spectral_radius, rel=1e-9)


def test_the_docs_python_control_example_reproduces_the_jacobi_boundary(capsys):
    _control()
    text = (DOCS / "design-api.md").read_text(encoding="utf-8")
    section = text[text.index("## The D = 1 boundary with python-control alone"):]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    exec(compile(code, "docs/design-api.md", "exec"), {})
    printed = capsys.readouterr().out
    found = float(re.search(r"lightest stable load: ([0-9.]+) kg", printed).group(1))
    table = (DOCS / "stability.md").read_text(encoding="utf-8")
    row = re.search(r"^\| 1 \| 0 \| 1 \| [0-9.]+ \| \*\*([0-9.]+)\*\*", table, re.M)
    assert found == float(row.group(1))  # the table's D = 1, D^ = 0, s = 1 cell (checked by simulation there)
    assert f"# lightest stable load: {found:.2f} kg" in code
    ours = mass_boundary(lambda m: monodromy(LoopSpec(m=m, D=1, D_hat=0)).spectral_radius, 10.0, 20.0, 3, 1e-3)
    assert abs(ours.boundary - found) <= 0.006  # the 2-decimal rounding and the two tolerances
