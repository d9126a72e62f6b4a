"""In-process closed loop: plant + human + controller composed directly, sampled at h, no FMI.

The yardstick for the co-simulation: the same sampled-data system as the FMUs
under the master, with the same column names.  A row at t_k holds the plant's
outputs at t_k and the human's and controller's outputs that the plant holds over
[t_k, t_{k+1}) (Gauss-Seidel: computed from the samples at t_k; Jacobi: from the
samples at t_{k-1}, zero at k = 0).  The last row (t_N) repeats the held outputs.
"""

import gc

import numpy as np
from comanip.controller.interface import CONTROLLER_OUTPUTS
from comanip.controller.parameters import make_controller, split_parameters
from comanip.plant.interface import HUMAN_OUTPUTS, PLANT_OUTPUTS
from comanip.plant.parameters import make_human, make_plant
from comanip.plant.time_grid import MACRO_STEP

from .results import Result

__all__ = ["OUTPUTS", "column_names", "simulate_closed_loop", "split_parameters"]

# Each component's outputs in its interface table's order: the order in which the plant, the human model
# and the controller return them, and the FMUs' (so the master's) column order.
OUTPUTS = {"Plant": tuple(PLANT_OUTPUTS), "Human": tuple(HUMAN_OUTPUTS), "Controller": tuple(CONTROLLER_OUTPUTS)}


def column_names():
    return ["time"] + [f"{c}.{v}" for c, names in OUTPUTS.items() for v in names]


def simulate_closed_loop(
    parameters=None, stop_time=1.0, h=MACRO_STEP, scheme="gauss-seidel", mode=None, output_interval=1, plant=None,
    human=None,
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
    if scheme not in ("gauss-seidel", "jacobi"):
        raise ValueError(f"scheme must be 'gauss-seidel' or 'jacobi', not {scheme!r}")
    jacobi = scheme == "jacobi"
    po = plant.outputs(0.0)  # the plant's outputs at t_k; at t_0 its mass m(t_start) (then m(t_k-1 + h))
    # Jacobi's first step: the FMUs' outputs after initialisation (the human's target is the load)
    hum = (0.0, 0.0, po[4], po[5])
    con = (0.0,) * len(CONTROLLER_OUTPUTS)
    in_flight = [con] * extra_delay  # the controller's outputs not yet applied (oldest first)
    # the result, allocated once: t_k = k h for the recorded k (numpy's k * h is Python's, bit for bit), then t_N
    recorded = np.arange(0, n, output_interval)
    table = np.empty((len(recorded) + 1, 1 + WIDTH))
    table[:-1, 0] = recorded * h
    table[-1, 0] = n * h
    filled = 0  # rows of the table holding outputs
    rows = []  # per recorded step since: the plant's outputs, the human's and the controller's held ones (flat)
    record = rows.extend
    human_step, ctrl_step, plant_step = human.step, ctrl.step, plant.step
    t = 0.0
    gc_was_enabled = gc.isenabled()
    gc.disable()  # the loop makes no cycles (as the master's): no collection over the growing rows
    try:
        for k in range(n):
            t = k * h
            q1, q2, w1, w2, x, y, _, _, _ = po  # the plant's outputs at t_k (PLANT_OUTPUTS)
            new_hum = human_step(t, x, y)
            new_con = ctrl_step(t, q1, q2, w1, w2)
            if extra_delay:
                in_flight.append(new_con)
                new_con = in_flight.pop(0)
            if not jacobi:
                hum, con = new_hum, new_con
            if k % output_interval == 0:
                record(po)
                record(hum)
                record(con)
                if len(rows) >= CHUNK:  # into the table: the floats go back to the allocator, the process stays small
                    filled = move_rows(rows, table, filled)
            po = plant_step(t, h, con[0], con[1], hum[0], hum[1])
            if jacobi:
                hum, con = new_hum, new_con
    except ArithmeticError as exc:  # a fault of the loop (its ``fault``): when it happened [s], for the caller
        exc.time = t
        raise
    finally:
        if gc_was_enabled:
            gc.enable()
    record(po)
    record(hum)
    record(con)
    move_rows(rows, table, filled)
    return Result(column_names(), table, {"scheme": scheme, "steps": n, "h": h})


WIDTH = sum(len(v) for v in OUTPUTS.values())  # the outputs in a row, the time column aside
CHUNK = 1024 * WIDTH  # entries of ``rows`` moved into the table at a time


def move_rows(rows, table, start):
    """Move the flat ``rows`` (WIDTH values a row) into ``table``'s output columns from row ``start`` on, empty
    ``rows``; returns the next row to fill."""
    end = start + len(rows) // WIDTH
    table[start:end, 1:] = np.fromiter(rows, float, len(rows)).reshape(-1, WIDTH)
    rows.clear()
    return end
