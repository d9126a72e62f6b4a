"""The FMUs' declared [min, max] agree with the parameter rules that refuse values (plant/validation.py).

The rules are the authority; the declared ranges are what a host's parameter dialog shows.  For
every declared bound: a value beyond it is refused by the rule, the default lies inside, and the
modelDescription carries exactly the table's bound.
"""

import math

import pytest
from comanip.controller.parameters import CONTROLLER_PARAMETERS, CONTROLLER_RANGES, controller_params
from comanip.plant.parameters import (
    HUMAN_PARAMETERS,
    HUMAN_RANGES,
    PLANT_PARAMETERS,
    PLANT_RANGES,
    make_human,
    make_plant,
)
from comanip.plant.validation import ParameterError
from fmpy import read_model_description

TABLES = [
    ("ComanipPlant", PLANT_PARAMETERS, PLANT_RANGES, make_plant),
    ("ComanipHuman", HUMAN_PARAMETERS, HUMAN_RANGES, make_human),
    ("ComanipController", CONTROLLER_PARAMETERS, CONTROLLER_RANGES, controller_params),
]
CASES = [(fmu, name, table, bounds, factory) for fmu, table, ranges, factory in TABLES
         for name, bounds in ranges.items()]


def _beyond(bound, default, direction):
    if isinstance(default, int):
        return bound + direction
    return bound + direction * max(1e-9, abs(bound) * 1e-9)


@pytest.mark.parametrize("fmu, name, table, bounds, factory", CASES, ids=[f"{c[0]}.{c[1]}" for c in CASES])
def test_a_value_beyond_a_declared_bound_is_refused(fmu, name, table, bounds, factory):
    default = table[name][0]
    low, high = bounds
    assert (low is None or default >= low) and (high is None or default <= high)
    factory({})  # the defaults pass
    for bound, direction in ((low, -1), (high, 1)):
        if bound is None:
            continue
        with pytest.raises(ParameterError, match=f"parameter {name} = "):
            factory({name: _beyond(bound, default, direction)})


@pytest.mark.parametrize("fmu, table, ranges", [(f, t, r) for f, t, r, _ in TABLES])
def test_the_model_description_declares_the_table_ranges(fmus, fmu, table, ranges):
    variables = {v.name: v for v in read_model_description(str(fmus[fmu])).modelVariables}
    for name in table:
        v = variables[name]
        low, high = ranges.get(name, (None, None))
        for declared, want in ((v.min, low), (v.max, high)):
            if want is None:
                assert declared is None, (name, declared)
            else:
                assert float(declared) == want and math.isfinite(float(declared)), name
