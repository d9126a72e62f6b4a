"""The comanip system as SSP: components, connectors, connections, parameter sets.

``python -m comanip.orchestrator.system`` (``__main__.py``) regenerates ``ssp/comanip.ssd`` and the
parameter sets from the FMUs' model descriptions and the parameter tables; the
test suite checks that the committed files equal what this writes, so the SSD
(the single source of truth the master reads) never drifts from the FMUs.
"""

from pathlib import Path

from .. import SSP_DIR
from .ssd import Component, Connection, Connector, System, write_ssd
from .ssv import write_ssv

__all__ = ["CONNECTIONS", "GS_ORDER", "PARAMETER_SETS", "comanip_system", "paper_parameters", "write_ssp_folder",
           "FMU_SOURCES_IN_SSP"]

FMU_SOURCES_IN_SSP = {"Plant": "ComanipPlant", "Human": "ComanipHuman", "Controller": "ComanipController"}

# (from component, connector) -> (to component, connector)
CONNECTIONS = [
    ("Plant", "x", "Human", "x"),
    ("Plant", "y", "Human", "y"),
    ("Plant", "q1", "Controller", "q1"),
    ("Plant", "q2", "Controller", "q2"),
    ("Plant", "dq1", "Controller", "dq1"),
    ("Plant", "dq2", "Controller", "dq2"),
    ("Human", "F_H_x", "Plant", "F_H_x"),
    ("Human", "F_H_y", "Plant", "F_H_y"),
    ("Controller", "tau1", "Plant", "tau1"),
    ("Controller", "tau2", "Plant", "tau2"),
]

GS_ORDER = ["Human", "Controller", "Plant"]  # docs/design.md: the samplers, then the plant


def paper_parameters():
    """Every scenario parameter of every component at its paper-scenario value: {'Component.name': value}.

    The host's parameters (Controller.delay_steps) are not the scenario's: the master that runs
    it sets them (docs/design.md, "Host delay").
    """
    from comanip.controller.parameters import CONTROLLER_PARAMETERS, HOST_PARAMETERS
    from comanip.plant.parameters import HUMAN_PARAMETERS, PLANT_PARAMETERS

    out = {}
    tables = (("Plant", PLANT_PARAMETERS), ("Human", HUMAN_PARAMETERS), ("Controller", CONTROLLER_PARAMETERS))
    for comp, table in tables:
        out.update({f"{comp}.{name}": spec[0] for name, spec in table.items()
                    if not (comp == "Controller" and name in HOST_PARAMETERS)})
    return out


# Shipped parameter sets: file name -> (description, changes from the paper scenario)
PARAMETER_SETS = {
    "paper.ssv": ("The paper scenario (Section V): estimate/scale, Phi = 3, T = 10 ms, T0 = 5 ms", {}),
    "baseline.ssv": ("The paper's 'H + LC' baseline: compensation of the arm only", {"Controller.mode": 0}),
    "constant-mass.ssv": ("E/S with a constant 50 kg load (m_delta = 0)",
                          {"Plant.m_final": 50.0, "Plant.m_delta": 0.0}),
    "step-target.ssv": ("E/S with the operator's target as a step (t_move = 0): saturates the human force",
                        {"Human.t_move": 0.0}),
}


def comanip_system(fmu_paths, source_dir="resources"):
    """The System from the built FMUs' model descriptions; sources are ``source_dir/<id>.fmu``."""
    from fmpy import read_model_description

    from .ssd import BASE_UNITS_OF

    system = System(name="comanip", order=list(GS_ORDER), scheme="gauss-seidel")
    units = {}
    for comp, ident in FMU_SOURCES_IN_SSP.items():
        md = read_model_description(str(fmu_paths[ident]))
        c = Component(comp, f"{source_dir}/{ident}.fmu")
        for v in md.modelVariables:
            if v.causality in ("input", "output", "parameter"):
                c.connectors[v.name] = Connector(v.name, v.causality, v.type, v.unit)
        for u in md.unitDefinitions:
            units[u.name] = BASE_UNITS_OF(u)
        system.components[comp] = c
        if md.defaultExperiment is not None:
            system.stop_time = md.defaultExperiment.stopTime and float(md.defaultExperiment.stopTime)
            system.step_size = md.defaultExperiment.stepSize and float(md.defaultExperiment.stepSize)
    system.connections = [Connection(*c) for c in CONNECTIONS]
    system.units = dict(sorted(units.items()))
    return system


def write_ssp_folder(folder=SSP_DIR, fmu_paths=None, source_dir="resources"):
    """Write comanip.ssd and the shipped SSV parameter sets into ``folder``; returns the paths."""
    from ..fmu_build import fmu_paths as built

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    system = comanip_system(fmu_paths or built(), source_dir)
    paths = [write_ssd(folder / "comanip.ssd", system, parameter_sources=["paper.ssv"],
                       description="Human-robot co-manipulation of an uncertain, time-varying load")]
    base = paper_parameters()
    for name, (text, changes) in PARAMETER_SETS.items():
        values = base if name == "paper.ssv" else changes
        paths.append(write_ssv(folder / name, values, name=Path(name).stem, description=text))
    return paths
