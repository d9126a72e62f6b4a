"""Run comanip's packed system in fmpy, at the paper's step, with the FMUs' own initial outputs.

fmpy's ``fmpy.ssp.simulate_ssp`` sets every connector to 0 before the first step, so the controller's first
inputs are theta1 = theta2 = 0 and its Jacobian J(q) is singular ("Jacobian J(q) is singular at theta1 = 0.0
rad"); its default step is stop_time / 100.  This script is the same Jacobi loop (every FMU steps with the
others' outputs of the step before; the controller's default ``delay_steps`` = 1 is made for it), but each
connection starts from its source FMU's output after initialisation, and the step is h = 1e-4 s::

    comanip ssp pack --out comanip.ssp
    python examples/fmpy_system.py comanip.ssp --stop-time 1 --out fmpy-run.csv

It uses fmpy's FMI 2.0 API only (``FMU2Slave``); docs/importing-the-controller-fmu.md, section 0.
"""

import argparse
import csv
import os

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.ssp.ssd import read_ssd

__all__ = ["simulate_system", "main"]


def _instantiate(folder, name, stop_time):
    """An FMI 2.0 co-simulation FMU unpacked in ``folder``, initialised with its start values, and its value
    references by variable name."""
    md = read_model_description(folder)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName=name)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0, stopTime=stop_time)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu, {v.name: v.valueReference for v in md.modelVariables}


def simulate_system(ssp, stop_time=1.0, step=1e-4, record=("Plant.x", "Plant.y")):
    """Co-simulate the packed system ``ssp`` (``comanip ssp pack``) for ``stop_time`` [s] at macro step ``step``
    [s]; return the rows (t [s], then the ``record`` outputs 'Component.variable') at every step's end."""
    ssd = read_ssd(ssp)
    unpacked = extract(ssp)
    fmus = {c.name: _instantiate(extract(os.path.join(unpacked, c.source)), c.name, stop_time)
            for c in ssd.system.elements}
    links = [(c.startElement, c.startConnector, c.endElement, c.endConnector) for c in ssd.system.connections]
    watched = sorted({(a, o) for a, o, _, _ in links} | {tuple(r.split(".", 1)) for r in record})

    def outputs():
        return {(c, v): fmus[c][0].getReal([fmus[c][1][v]])[0] for c, v in watched}

    out, rows = outputs(), []  # the outputs after initialisation (simulate_ssp: 0 for every connector)
    try:
        for k in range(round(stop_time / step)):
            for a, o, b, i in links:
                fmus[b][0].setReal([fmus[b][1][i]], [out[(a, o)]])
            for fmu, _ in fmus.values():
                fmu.doStep(currentCommunicationPoint=k * step, communicationStepSize=step)
            out = outputs()
            rows.append([(k + 1) * step] + [out[tuple(r.split(".", 1))] for r in record])
    finally:
        for fmu, _ in fmus.values():
            fmu.terminate()
            fmu.freeInstance()
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("ssp", help="the packed system (comanip ssp pack --out comanip.ssp)")
    parser.add_argument("--stop-time", type=float, default=1.0, help="seconds simulated (default 1)")
    parser.add_argument("--step", type=float, default=1e-4, help="the macro step [s] (default the paper's 1e-4)")
    parser.add_argument("--out", default=None, help="write the rows to this CSV (default: print the last one)")
    args = parser.parse_args(argv)
    rows = simulate_system(args.ssp, args.stop_time, args.step)
    if args.out:
        with open(args.out, "w", newline="") as fh:
            csv.writer(fh).writerows([["time", "Plant.x", "Plant.y"], *rows])
    t, x, y = rows[-1]
    print(f"t = {t:.4f} s: Plant.x = {x:.9f} m, Plant.y = {y:.9f} m")


if __name__ == "__main__":
    main()
