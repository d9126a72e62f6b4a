"""Drive one FMU alone with fmpy, step by step, from recorded inputs (test helper)."""

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


class Driven:
    """An instantiated, initialised FMU with name-based set/get."""

    def __init__(self, path, instance_name="instance", parameters=None, inputs_at_init=None, unzipdir=None):
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.types = {v.name: v.type for v in self.md.modelVariables}
        self.unzipdir = unzipdir or extract(str(path))
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzipdir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=instance_name)
        # fmpy's native logger proxy keeps one process-wide Python logger: use the master's, kept alive
        from comanip.orchestrator.cosim.master import fmi2_callbacks

        self.messages = []
        self.callbacks = fmi2_callbacks(instance_name, self.messages)
        self.fmu.instantiate(callbacks=self.callbacks)
        self.initialise(parameters, inputs_at_init)

    def initialise(self, parameters=None, inputs_at_init=None):
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        for name, value in {**(parameters or {}), **(inputs_at_init or {})}.items():
            self.set(name, value)
        self.fmu.exitInitializationMode()

    def set(self, name, value):
        if self.types[name] == "Integer":
            self.fmu.setInteger([self.vr[name]], [int(value)])
        else:
            self.fmu.setReal([self.vr[name]], [float(value)])

    def get(self, names):
        return self.fmu.getReal([self.vr[n] for n in names])

    def run(self, inputs, outputs, h=1e-4, first_step=0):
        """inputs: {name: array over steps}; returns array (steps, outputs) of the outputs after each step.

        Steps are k = first_step, first_step + 1, ... at t = k h (the FMUs refuse time that jumps).
        """
        names = list(inputs)
        vrs = [self.vr[n] for n in names]
        table = np.column_stack([inputs[n] for n in names])
        out_vrs = [self.vr[n] for n in outputs]
        rows = []
        for k, row in enumerate(table, start=first_step):
            self.fmu.setReal(vrs, list(row))
            self.fmu.doStep(currentCommunicationPoint=k * h, communicationStepSize=h)
            rows.append(self.fmu.getReal(out_vrs))
        return np.array(rows)

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()
