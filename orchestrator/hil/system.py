"""The hardware-in-the-loop system: comanip with the Controller component's source swapped for the bridge.

``python -m comanip.orchestrator.hil.system`` writes ``ssp/comanip-hil.ssd`` and
``ssp/hil.ssv``.  The SSD is ``orchestrator.system.comanip.comanip_system`` with the
component ``Controller`` taken from ``resources/ComanipBridge.fmu`` (its
connectors from the bridge's model description); the connections, the
Gauss-Seidel order and the step size are unchanged.  The bridge has other
parameters than the controller (host, port, timeout_s, mode; the controller's
own live on the target, see ``comanip target``), so the SSD binds ``hil.ssv``:
the Plant and Human entries of ``paper.ssv`` only.
"""

import sys
from pathlib import Path

from .. import SSP_DIR
from ..system.comanip import comanip_system
from ..system.ssd import Component, Connector, write_ssd
from ..system.ssv import read_ssv, write_ssv

__all__ = ["HIL_SSD", "HIL_SSV", "BRIDGE", "hil_system", "hil_parameters", "write_hil_ssp"]

HIL_SSD = "comanip-hil.ssd"
HIL_SSV = "hil.ssv"
BRIDGE = "ComanipBridge"
_SSD_TYPES = ("Real", "Integer", "Boolean", "String")


def hil_system(fmu_paths, source_dir="resources"):
    """The comanip System with the Controller component taken from the bridge FMU."""
    from fmpy import read_model_description

    from ..system.ssd import BASE_UNITS_OF

    system = comanip_system(fmu_paths, source_dir)
    system.name = "comanip-hil"
    md = read_model_description(str(fmu_paths[BRIDGE]))
    comp = Component("Controller", f"{source_dir}/{BRIDGE}.fmu")
    for v in md.modelVariables:
        if v.causality in ("input", "output", "parameter") and v.type in _SSD_TYPES:
            comp.connectors[v.name] = Connector(v.name, v.causality, v.type, v.unit)
    system.components["Controller"] = comp  # same key: the component keeps its place
    units = dict(system.units)
    units.update({u.name: BASE_UNITS_OF(u) for u in md.unitDefinitions})
    used = {con.unit for c in system.components.values() for con in c.connectors.values() if con.unit}
    system.units = {name: base for name, base in sorted(units.items()) if name in used}
    return system


def hil_parameters(paper_ssv=SSP_DIR / "paper.ssv"):
    """The Plant.* and Human.* entries of the paper parameter set."""
    return {k: v for k, v in read_ssv(paper_ssv).items() if k.partition(".")[0] in ("Plant", "Human")}


def write_hil_ssp(folder=SSP_DIR, fmu_paths=None, source_dir="resources", paper_ssv=SSP_DIR / "paper.ssv"):
    """Write comanip-hil.ssd and hil.ssv into ``folder``; returns their paths."""
    from ..fmu_build import fmu_paths as built

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    system = hil_system(fmu_paths or built(), source_dir)
    ssv = write_ssv(folder / HIL_SSV, hil_parameters(paper_ssv), name="hil",
                    description="The paper scenario's Plant and Human parameters (the controller's are on the target)")
    ssd = write_ssd(folder / HIL_SSD, system, parameter_sources=[HIL_SSV],
                    description="Human-robot co-manipulation, the controller on a hardware-in-the-loop target "
                                "(ComanipBridge, comanip target)")
    return [ssd, ssv]


if __name__ == "__main__":
    for p in write_hil_ssp(Path(sys.argv[1]) if len(sys.argv) > 1 else SSP_DIR):
        print(p)
