"""The time grid's rule (plant/time_grid.py), the one copy the FMUs' StepClock and the run's checks use."""

import pytest
from comanip.fmus import comanip_fmu_support as support
from comanip.orchestrator.scenario import plan
from comanip.plant import time_grid
from comanip.plant.time_grid import STEP_RTOL, TIME_RTOL, points_in, steps_in

H = 1e-4


@pytest.mark.parametrize("step, n", [
    (H, 1), (3 * H, 3), (0.0003, 3), (H * (1 + 0.9 * STEP_RTOL), 1), (H * (1 + 1.1 * STEP_RTOL), None),
    (1.5 * H, None), (0.4 * H, None), (1000 * H * (1 - 0.9 * STEP_RTOL), 1000),
])
def test_a_step_is_whole_steps_within_step_rtol(step, n):
    assert steps_in(step, H) == n


@pytest.mark.parametrize("span, n", [
    (10.0, 100_000), (10.0 + 0.9 * TIME_RTOL * H, 100_000), (10.0 + 1.1 * TIME_RTOL * H, None), (0.5 * H, None),
])
def test_a_span_ends_on_a_point_within_time_rtol_h(span, n):
    assert points_in(span, H) == n


def test_the_fmus_and_the_run_checks_use_this_rule():
    assert support.time_grid.steps_in(3 * H, H) == 3  # the FMU support's copy (a checkout: the installed module)
    assert (support.STEP_RTOL, support.TIME_RTOL, support.MAX_STEPS_PER_CALL) == \
           (STEP_RTOL, TIME_RTOL, time_grid.MAX_STEPS_PER_CALL)
    assert plan.whole_steps(10.0 + 1.1 * TIME_RTOL * H, H) is None and plan.whole_steps(10.0, H) == 100_000
    clock = support.StepClock(0.0, H)
    assert clock.check(0.0, H * (1 + 0.9 * STEP_RTOL))[0] == 1
