"""The Plant and Human components' FMI interfaces: inputs and outputs, name -> (unit, description).

One table per component and direction, in the FMUs' order: the slave scripts
declare their variables from them, and the in-process closed loop names its
result columns after them (the same columns as the master's).  The
Controller's table is ``controller.interface``.  Standard library only (runs
inside the FMUs).
"""

__all__ = ["PLANT_INPUTS", "PLANT_OUTPUTS", "HUMAN_INPUTS", "HUMAN_OUTPUTS"]

PLANT_INPUTS = {
    "tau1": ("N.m", "generalised torque on the absolute angle theta1"),
    "tau2": ("N.m", "generalised torque on the absolute angle theta2"),
    "F_H_x": ("N", "human force on the load, x component"),
    "F_H_y": ("N", "human force on the load, y component"),
}

PLANT_OUTPUTS = {
    "q1": ("rad", "absolute angle theta1 of link 1"),
    "q2": ("rad", "absolute angle theta2 of link 2 from the x-axis"),
    "dq1": ("rad/s", "angular velocity of link 1"),
    "dq2": ("rad/s", "angular velocity of link 2"),
    "x": ("m", "load position, x"),
    "y": ("m", "load position, y"),
    "m_load": ("kg", "true load mass m(t) (ground truth for logging only; no controller may read it)"),
    "F_load_x": ("N", "force the arm exerted on the load over the last step, x: m(t) x'' - F_H_x from the plant's "
                      "true dynamics (the force the person feels helped by; ground truth, no controller may read it)"),
    "F_load_y": ("N", "force the arm exerted on the load over the last step, y: m(t) y'' - F_H_y from the plant's "
                      "true dynamics (ground truth, no controller may read it)"),
}

HUMAN_INPUTS = {
    "x": ("m", "load position seen by the operator, x"),
    "y": ("m", "load position seen by the operator, y"),
}

HUMAN_OUTPUTS = {
    "F_H_x": ("N", "human force on the load, x (held over the step)"),
    "F_H_y": ("N", "human force on the load, y (held over the step)"),
    "x_d": ("m", "operator's desired load position, x"),
    "y_d": ("m", "operator's desired load position, y"),
}
