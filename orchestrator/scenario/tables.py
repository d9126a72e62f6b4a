"""comanip's three models as their parameter tables say them, for commands that run no FMU (``design floquet``).

The FMUs' model descriptions are made from these same tables (``fmus/comanip_fmu_support.py``: a
parameter's type is its default's, Integer for an ``int``; its min/max the model's ``*_RANGES``), so a
``--set`` checked here against them is checked by the one rule of every other command
(``values.parse_assignment`` for names and types, ``values.check_value`` for the 32-bit range and
min/max), with the same messages, without building an FMU.
"""

from dataclasses import dataclass, field

from ..system.ssd import Connector

__all__ = ["ModelTables", "model_tables"]


@dataclass
class _Variable:  # the fields of an fmpy ScalarVariable that values.check_value reads
    name: str
    type: str
    start: str
    unit: str
    min: str = None
    max: str = None
    causality: str = "parameter"
    variability: str = "fixed"
    declaredType: object = None


@dataclass
class _Description:
    modelVariables: list


@dataclass
class _Component:
    """One model: ``connectors`` as a system's component has them, ``variables``/``md``/``shown`` as a system.Fmu."""

    shown: str
    variables: dict
    connectors: dict = field(default_factory=dict)

    @property
    def md(self):
        return _Description(list(self.variables.values()))


@dataclass
class ModelTables:
    """The models' parameters: ``components`` for ``values.parse_assignment``, ``fmus`` for ``values.check_value``."""

    components: dict

    @property
    def fmus(self):
        return self.components


def _component(name, parameters, ranges):
    variables, connectors = {}, {}
    for par, (default, unit, _text) in parameters.items():
        kind = "Integer" if isinstance(default, int) and not isinstance(default, bool) else "Real"
        lo, hi = ranges.get(par, (None, None))
        variables[par] = _Variable(par, kind, repr(default), unit, None if lo is None else repr(lo),
                                   None if hi is None else repr(hi))
        connectors[par] = Connector(par, "parameter", kind, unit)
    return _Component(f"comanip's {name} model", variables, connectors)


def model_tables():
    """The Plant, Human and Controller parameter tables (``plant.parameters``, ``controller.parameters``)."""
    from comanip.controller.parameters import CONTROLLER_PARAMETERS, CONTROLLER_RANGES
    from comanip.plant.parameters import HUMAN_PARAMETERS, HUMAN_RANGES, PLANT_PARAMETERS, PLANT_RANGES

    return ModelTables({"Plant": _component("Plant", PLANT_PARAMETERS, PLANT_RANGES),
                        "Human": _component("Human", HUMAN_PARAMETERS, HUMAN_RANGES),
                        "Controller": _component("Controller", CONTROLLER_PARAMETERS, CONTROLLER_RANGES)})
