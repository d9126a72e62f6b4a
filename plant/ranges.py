"""The ranges of the models' parameters: one table, read by everything that checks or declares a range.

One row per parameter of the Plant, the Human and the Controller (``RANGES``): its single-value rule
(``rule``: ``> 0``, ``>= 0``, ``finite`` or ``integer`` in [low, high]) and, where a rule ties it to another
parameter (T0 < T, M_max >= M_min, ...), that rule's name in ``plant/validation.py`` (``also``).  From it:

* the Python validation (``validation.require(component, name, value)``, and the ``check_*`` functions that
  go through a group of rows: ``check_arm``, ``check_human``, ...) refuses a value with the table's rule;
* the FMUs' declared min/max (the modelDescription: ``fmi_bounds``, through ``plant.parameters.PLANT_RANGES``,
  ``HUMAN_RANGES`` and ``controller.parameters.CONTROLLER_RANGES``); a strict ``> 0`` is declared min 0;
* ``--set``, ``comanip.simulate``'s parameters, a sweep's values and ``design ... --set`` check a value against
  those declared min/max (``orchestrator/scenario/values.py``, ``scenario/tables.py``);
* the C twins' integer limits: ``plant/c/comanip_ranges.h`` is ``c_header()``'s text (write it again with
  ``python -c "from comanip.plant.ranges import c_header; print(c_header(), end='')" >
  plant/c/comanip_ranges.h``); tests/test_parameter_table.py holds that file to this table, and the C
  twins' refusals to the Python ones, row by row.

Adding a parameter: add its row here (and its default to the component's ``*_PARAMETERS`` table), call
``require(component, name, value)`` where the model reads it, and, for a C twin, check it there with the
``cm_require_*`` of its rule (docs/design.md, "Limits, arguments and rules in one place").
Standard library only (runs inside FMUs).
"""

from collections import namedtuple

__all__ = ["Range", "RANGES", "POSITIVE", "NONNEGATIVE", "FINITE", "INTEGER", "MAX_SUBSTEPS", "MAX_P",
           "MAX_DELAY_STEPS", "MAX_MASS_POINTS", "ARM_NAMES", "row", "rows", "fmi_bounds", "c_header"]

POSITIVE, NONNEGATIVE, FINITE, INTEGER = "> 0", ">= 0", "finite", "integer"

MAX_SUBSTEPS = 1000  # Runge-Kutta steps per macro step: more only costs time (1 -> 2 moves the paper run 2.6e-14 m)
MAX_P = 5  # integrators per axis the controller's estimator supports (K_0..K_5)
MAX_DELAY_STEPS = 4  # the largest host delay the controller can be told (the design tools judge stability)
MAX_MASS_POINTS = 8  # breakpoints of the Plant's table mass law (m_t0..m_t7, m_m0..m_m7)

# component, name, rule, low and high (an INTEGER's bounds; None: unbounded), also: the rule in
# plant/validation.py that ties it to other parameters ("" if the single-value rule is all)
Range = namedtuple("Range", "component name rule low high also", defaults=(None, None, ""))

ARM_NAMES = ("l1", "l2", "m1", "m2", "J1", "J2")  # link lengths [m], masses [kg], inertias [kg m^2]


def _arm(component):
    return [Range(component, name, POSITIVE) for name in ARM_NAMES]


RANGES = (
    *_arm("Plant"),
    Range("Plant", "q1_0", FINITE),
    Range("Plant", "q2_0", FINITE),
    Range("Plant", "m_final", POSITIVE),
    Range("Plant", "m_delta", FINITE, also="> -m_final (ExponentialMass: the mass stays positive)"),
    Range("Plant", "m_tau", POSITIVE),
    Range("Plant", "m_law", INTEGER, 0, 2, also="0 exponential, 1 square wave, 2 table (parameters.MASS_LAWS)"),
    Range("Plant", "m_a", POSITIVE),
    Range("Plant", "m_b", POSITIVE),
    Range("Plant", "m_period", POSITIVE),
    Range("Plant", "m_start", FINITE),
    Range("Plant", "m_points", INTEGER, 1, MAX_MASS_POINTS),
    *[Range("Plant", f"m_t{k}", NONNEGATIVE, also="mass_law_of: the m_points times strictly increasing")
      for k in range(MAX_MASS_POINTS)],
    *[Range("Plant", f"m_m{k}", POSITIVE) for k in range(MAX_MASS_POINTS)],
    Range("Plant", "substeps", INTEGER, 1, MAX_SUBSTEPS),
    Range("Human", "K", POSITIVE),
    Range("Human", "T_z", NONNEGATIVE),
    Range("Human", "T_p", POSITIVE),
    Range("Human", "F_max", POSITIVE),
    Range("Human", "dx_d", FINITE),
    Range("Human", "dy_d", FINITE),
    Range("Human", "t_move", NONNEGATIVE),
    *_arm("Controller"),
    Range("Controller", "p", INTEGER, 1, MAX_P, also="check_gains: K_i >= 0 for i < p"),
    # K_0..K_p: check_gains (K_i >= 0 for i < p, K_0 > 0, K_p > -M_min); K_0 is declared min 0
    Range("Controller", "K_0", NONNEGATIVE, also="check_gains: K_0 > 0"),
    *[Range("Controller", f"K_{i}", FINITE, also="check_gains: K_i >= 0 for i < p, K_p > -M_min")
      for i in range(1, MAX_P + 1)],
    Range("Controller", "T", POSITIVE, also="check_schedule: a whole number of macro steps h"),
    Range("Controller", "T0", POSITIVE, also="check_cycle: T0 < T; check_schedule: a whole number of steps"),
    Range("Controller", "Phi", NONNEGATIVE),
    Range("Controller", "M_min", POSITIVE, also="check_gains: K_p > -M_min"),
    Range("Controller", "M_max", POSITIVE, also="check_mass_range: M_max >= M_min"),
    Range("Controller", "h", POSITIVE, also="check_schedule: T and T0 whole multiples of h"),
    Range("Controller", "mode", INTEGER, 0, 1, also="0 (compensation only) or 1 (estimate/scale)"),
    Range("Controller", "delay_steps", INTEGER, 0, MAX_DELAY_STEPS, also="< T0 / h (the window keeps samples)"),
    Range("Controller", "F_H_max", POSITIVE),
    Range("Controller", "first_sample", INTEGER, 0, 1, also="0 skip (-K_0 eta only), 1 stale (also -K_1 x'')"),
)

_BY_NAME = {(r.component, r.name): r for r in RANGES}


def row(component, name):
    """The Range of ``component``'s parameter ``name``; KeyError if the table has none."""
    return _BY_NAME[(component, name)]


def rows(component):
    """The rows of ``component``, in the table's order."""
    return [r for r in RANGES if r.component == component]


def fmi_bounds(component):
    """{name: (min, max)} that the component's FMU declares (None: unbounded); a parameter whose rule bounds
    nothing (``finite``) is left out.  ``> 0`` and ``>= 0`` are declared min 0.0 (FMI's min is inclusive)."""
    out = {}
    for r in rows(component):
        if r.rule in (POSITIVE, NONNEGATIVE):
            out[r.name] = (0.0, None)
        elif r.rule == INTEGER:
            out[r.name] = (r.low, r.high)
    return out


def c_header():
    """The text of plant/c/comanip_ranges.h: the integer limits of the table for the C twins."""
    lines = ["/* Generated from plant/ranges.py (c_header) into plant/c/comanip_ranges.h: do not edit;",
             " * tests/test_parameter_table.py checks that it is the table's. */",
             "#ifndef COMANIP_RANGES_H", "#define COMANIP_RANGES_H", ""]
    for r in RANGES:
        if r.rule == INTEGER:
            macro = f"CM_{r.component.upper()}_{r.name.upper()}"
            lines.append(f"#define {macro}_MIN {r.low}")
            lines.append(f"#define {macro}_MAX {r.high}")
    lines += ["", f"#define CM_MAX_SUBSTEPS {MAX_SUBSTEPS}", f"#define CM_MAX_P {MAX_P}",
              f"#define CM_MAX_DELAY_STEPS {MAX_DELAY_STEPS}", f"#define CM_MAX_MASS_POINTS {MAX_MASS_POINTS}", "",
              "#endif", ""]
    return "\n".join(lines)
