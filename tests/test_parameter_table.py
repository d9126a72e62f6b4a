"""The parameter table (plant/ranges.py) is the one source of the models' ranges (issue 31, item 4).

Every parameter of the three models has a row; the declared min/max of the FMUs are the table's
(tests/test_parameter_ranges.py reads them from the model descriptions); the C twins' generated header
is the table's; and for every row a value just beyond its rule is refused by the Python model, naming
the parameter, and by its C twin with the same fault and the same message.
"""

import math
from pathlib import Path

import comanip.plant
import pytest
from comanip.controller.controller import EstimateScaleController
from comanip.controller.parameters import CONTROLLER_PARAMETERS, CONTROLLER_RANGES, controller_params
from comanip.plant import ranges
from comanip.plant.parameters import (
    HUMAN_PARAMETERS,
    HUMAN_RANGES,
    PLANT_PARAMETERS,
    PLANT_RANGES,
    make_human,
    make_plant,
)
from comanip.plant.validation import ParameterError

from tests.native_models import NativeController, NativeFault, NativeHuman, NativePlant, load

TABLES = {"Plant": PLANT_PARAMETERS, "Human": HUMAN_PARAMETERS, "Controller": CONTROLLER_PARAMETERS}
PYTHON = {"Plant": make_plant, "Human": make_human,
          "Controller": lambda values: EstimateScaleController(controller_params(values))}
NATIVE = {"Plant": NativePlant, "Human": NativeHuman, "Controller": NativeController}


def beyond(r):
    """Values just outside the row's own rule (an integer's neighbours of its bounds; a float's just past 0)."""
    if r.rule == ranges.INTEGER:
        return [r.low - 1] + ([r.high + 1] if r.high is not None else [])
    if r.rule == ranges.POSITIVE:
        return [0.0, -1e-300, math.nan]
    if r.rule == ranges.NONNEGATIVE:
        return [-5e-324, -1.0, math.inf]
    return [math.nan, math.inf, -math.inf]


CASES = [(r, v) for r in ranges.RANGES for v in beyond(r)]


def context(r):
    """The other values a case needs: a gain K_i (i >= 1) is read only up to K_p, so its case sets p = i (and the
    gains below it 0, which check_gains allows)."""
    if r.component == "Controller" and r.name.startswith("K_") and r.name != "K_0":
        i = int(r.name[2:])
        return {"p": i, **{f"K_{j}": 0.0 for j in range(1, i)}}
    return {}


@pytest.fixture(scope="module")
def lib(request, tmp_path_factory):
    cache = getattr(request.config, "cache", None)
    return load(cache.mkdir("native-models") if cache is not None else tmp_path_factory.mktemp("native-models"))


@pytest.mark.parametrize("component", sorted(TABLES))
def test_every_parameter_of_a_model_has_one_row(component):
    names = [r.name for r in ranges.rows(component)]
    assert sorted(names) == sorted(TABLES[component]) and len(set(names)) == len(names)


def test_the_declared_ranges_are_the_tables():
    for component, declared in (("Plant", PLANT_RANGES), ("Human", HUMAN_RANGES), ("Controller", CONTROLLER_RANGES)):
        assert declared == ranges.fmi_bounds(component)
        for name, (low, high) in declared.items():
            r = ranges.row(component, name)
            assert (low, high) == ((r.low, r.high) if r.rule == ranges.INTEGER else (0.0, None)), name


def test_the_c_twins_header_is_generated_from_the_table():
    header = Path(comanip.plant.__file__).parent / "c" / "comanip_ranges.h"
    assert header.read_text() == ranges.c_header(), "write it again: see plant/ranges.py"


@pytest.mark.parametrize("r, value", CASES, ids=[f"{r.component}.{r.name}={v!r}" for r, v in CASES])
def test_a_value_beyond_its_row_is_refused_alike_by_python_and_the_c_twin(lib, r, value):
    if r.rule == ranges.INTEGER and not (-2**31 <= value < 2**31):
        pytest.skip("beyond a C int")
    with pytest.raises(ParameterError, match=f"^parameter {r.name} = ") as refused:
        PYTHON[r.component]({**context(r), r.name: value})
    with pytest.raises(NativeFault) as native:
        NATIVE[r.component](lib, {**context(r), r.name: value})
    assert native.value.fault == "parameter" and str(native.value) == str(refused.value)


@pytest.mark.parametrize("component", sorted(TABLES))
def test_the_defaults_are_inside_every_row(lib, component):
    PYTHON[component]({})
    NATIVE[component](lib, {})
    for r in ranges.rows(component):
        default = TABLES[component][r.name][0]
        if r.rule == ranges.INTEGER:
            assert isinstance(default, int) and r.low <= default <= (r.high if r.high is not None else default)
        else:
            assert math.isfinite(default) and (r.rule != ranges.POSITIVE or default > 0) \
                and (r.rule != ranges.NONNEGATIVE or default >= 0), r


def at_bound(r):
    """Values on the row's bounds, inside its own rule (another rule may still refuse them: K_0 = 0, T0 = 5e-324)."""
    if r.rule == ranges.INTEGER:
        return [r.low] + ([r.high] if r.high is not None else [])
    return {ranges.POSITIVE: [5e-324], ranges.NONNEGATIVE: [0.0], ranges.FINITE: [-1e300, 1e300]}[r.rule]


BOUNDS = [(r, v) for r in ranges.RANGES for v in at_bound(r)]


def _outcome(make, *args):
    try:
        make(*args)
        return "accepted"
    except (ParameterError, NativeFault) as exc:
        return str(exc)


@pytest.mark.parametrize("r, value", BOUNDS, ids=[f"{r.component}.{r.name}={v!r}" for r, v in BOUNDS])
def test_a_value_on_a_bound_has_one_outcome_in_python_and_the_c_twin(lib, r, value):
    """Accepted by both, or refused by both with the same message (a rule that ties it to another parameter):
    a C twin stricter than the table (a ">= 0" written "> 0") fails here."""
    values = {**context(r), r.name: value}
    python = _outcome(PYTHON[r.component], values)
    assert python == _outcome(NATIVE[r.component], lib, values)
    if python != "accepted":
        assert r.also, (r, python)  # only a rule beyond the row's own refuses a value inside it
