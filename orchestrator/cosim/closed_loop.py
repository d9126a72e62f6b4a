"""In-process closed loop: plant + human + controller composed directly, sampled at h, no FMI.

The yardstick for the co-simulation: the same sampled-data system as the FMUs
under the master, with the same column names.  A row at t_k holds the plant's
outputs at t_k and the human's and controller's outputs that the plant holds over
[t_k, t_{k+1}) (Gauss-Seidel: computed from the samples at t_k; Jacobi: from the
samples at t_{k-1}, zero at k = 0).  The last row (t_N) repeats the held outputs.
"""

import numpy as np
from comanip.controller.interface import CONTROLLER_OUTPUTS
from comanip.controller.parameters import make_controller, split_parameters
from comanip.plant.arm import forward_kinematics
from comanip.plant.interface import HUMAN_OUTPUTS, PLANT_OUTPUTS
from comanip.plant.parameters import make_human, make_plant

from .results import Result

__all__ = ["OUTPUTS", "column_names", "simulate_closed_loop", "split_parameters"]

# Each component's outputs in its interface table's order: the order in which the plant, the human model
# and the controller return them, and the FMUs' (so the master's) column order.
OUTPUTS = {"Plant": tuple(PLANT_OUTPUTS), "Human": tuple(HUMAN_OUTPUTS), "Controller": tuple(CONTROLLER_OUTPUTS)}


def column_names():
    return ["time"] + [f"{c}.{v}" for c, names in OUTPUTS.items() for v in names]


def simulate_closed_loop(
    parameters=None, stop_time=1.0, h=1e-4, scheme="gauss-seidel", mode=None, output_interval=1, plant=None, human=None,
    extra_delay=0,
):
    """Run the sampled-data closed loop for ``round(stop_time / h)`` steps.

    parameters: flat {'Component.name': value}; mode overrides Controller.mode.
    plant, human: optional replacements (an ArmPlant, e.g. with another mass
    law; an object whose ``step(t, x, y)`` returns (F_H_x, F_H_y, x_d, y_d)).
    extra_delay: steps by which the plant applies the controller's outputs later
    than the scheme does (a host with more delay; docs/design.md, "Host delay").
    Controller.delay_steps defaults to the loop's delay: 0 (Gauss-Seidel) or 1
    (Jacobi), plus extra_delay.
    Returns a Result with a row every ``output_interval`` steps and the last one.  A fault of the loop
    (an ArithmeticError: ControllerFault, PlantDiverged, SingularJacobianError, each with its ``fault``)
    is raised with ``time`` [s] set to the step's time.
    """
    p = split_parameters(parameters)
    if mode is not None:
        p["Controller"]["mode"] = mode
    p["Controller"].setdefault("h", h)
    extra_delay = int(extra_delay)
    if extra_delay < 0:
        raise ValueError(f"extra_delay must be >= 0, not {extra_delay}")
    p["Controller"].setdefault("delay_steps", (1 if scheme == "jacobi" else 0) + extra_delay)
    plant = plant if plant is not None else make_plant(p["Plant"])
    human = human if human is not None else make_human(p["Human"], h=h)
    ctrl = make_controller(p["Controller"])
    n = int(round(stop_time / h))
    arm, mass = plant.arm, plant.mass_law
    rows = []

    def plant_out(t):
        q1, q2, w1, w2 = plant.state
        x, y = forward_kinematics(arm, q1, q2)
        return (q1, q2, w1, w2, x, y, mass(t), *plant.exerted)

    # Jacobi's first step: the FMUs' outputs after initialisation (the human's target is the load)
    x0, y0 = forward_kinematics(arm, *plant.state[:2])
    hum = (0.0, 0.0, x0, y0)
    con = (0.0,) * len(CONTROLLER_OUTPUTS)
    t_mass = 0.0  # the plant FMU reports m at t_k as m(t_{k-1} + h)
    jacobi = scheme == "jacobi"
    if scheme not in ("gauss-seidel", "jacobi"):
        raise ValueError(f"scheme must be 'gauss-seidel' or 'jacobi', not {scheme!r}")
    in_flight = [con] * extra_delay  # the controller's outputs not yet applied (oldest first)
    t = 0.0
    try:
        for k in range(n):
            t = k * h
            po = plant_out(t_mass)
            new_hum = human.step(t, po[4], po[5])
            new_con = ctrl.step(t, po[0], po[1], po[2], po[3])
            if extra_delay:
                in_flight.append(new_con)
                new_con = in_flight.pop(0)
            if not jacobi:
                hum, con = new_hum, new_con
            if k % output_interval == 0:
                rows.append((t,) + po + hum + con)
            plant.step(t, h, con[0], con[1], hum[0], hum[1])
            t_mass = t + h
            if jacobi:
                hum, con = new_hum, new_con
    except ArithmeticError as exc:  # a fault of the loop (its ``fault``): when it happened [s], for the caller
        exc.time = t
        raise
    rows.append((n * h,) + plant_out(t_mass) + hum + con)
    return Result(column_names(), np.array(rows, dtype=float), {"scheme": scheme, "steps": n, "h": h})
