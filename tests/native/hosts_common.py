"""Shared pieces of the host tests: the packed SSP archive and the reference run of our master."""

import zipfile
from pathlib import Path

from comanip.orchestrator import SSP_DIR

__all__ = ["make_archive", "bind_component_parameters", "jacobi_reference", "fmpy_jacobi", "host_metrics", "H",
           "STEPS"]

H = 1e-4  # the system's macro step [s]
STEPS = 100_000  # the paper scenario's 10 s: what the host runs are compared over


def make_archive(out_path, fmu_paths):
    """The packed .ssp (SystemStructure.ssd, resources/*.fmu, resources/*.ssv, binding -> resources/paper.ssv)."""
    from comanip.orchestrator.system.archive import pack

    return Path(pack(out_path, fmu_paths=fmu_paths))


def bind_component_parameters(archive, out_path, values):
    """A copy of ``archive`` whose components bind parameter sets of their own ({component: {name: value}}).

    libcosim reads bindings per component (not the system-level one): this is how it gets parameters.
    """
    from comanip.orchestrator.system.ssv import ssv_text

    with zipfile.ZipFile(archive) as src, zipfile.ZipFile(out_path, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == "SystemStructure.ssd":
                text = data.decode()
                for comp in values:
                    start = text.index(f'<ssd:Component name="{comp}"')
                    end = text.index("</ssd:Connectors>", start) + len("</ssd:Connectors>")
                    binding = (f'<ssd:ParameterBindings><ssd:ParameterBinding source="resources/{comp}.ssv" />'
                               "</ssd:ParameterBindings>")
                    text = text[:end] + binding + text[end:]
                data = text.encode()
            dst.writestr(item, data)
        for comp, params in values.items():
            dst.writestr(f"resources/{comp}.ssv", ssv_text(params, name=comp))
    return Path(out_path)


def host_metrics(result, reference):
    """metrics.json's figures of a host's run whose rows are t_1 .. t_N: row t_0 (the FMUs' outputs after
    initialisation, the same in every host) is taken from ``reference``."""
    import numpy as np
    from comanip.orchestrator.cosim.metrics import mode_metrics
    from comanip.orchestrator.cosim.results import Result

    rows = np.vstack([[reference.data[0, reference.names.index(n)] for n in result.names], result.data])
    full = Result(result.names, rows)
    return mode_metrics(full, 0.01, 0.005, 100.0), full


def jacobi_reference(steps=STEPS):
    """Our fmpy master on ssp/comanip.ssd in Jacobi mode over ``steps`` macro steps (a Result, rows t_0..t_N)."""
    from comanip.orchestrator.cosim.master import CoSimulation, MasterOptions
    from comanip.orchestrator.system.ssd import read_ssd

    system = read_ssd(SSP_DIR / "comanip.ssd")
    with CoSimulation(system, MasterOptions(scheme="jacobi", stop_time=steps * H)) as sim:
        return sim.run()


def fmpy_jacobi(fmu_paths, steps, time_of, unzip_root):
    """A bare Jacobi loop over the three FMUs with fmpy, with the time rule ``time_of(k) -> (t_k, h_k)``.

    The same exchange as our master and libcosim: after initialisation every
    input gets its source's output; each step every FMU steps from t_k on the
    inputs exchanged at t_k, then all outputs are read and transferred.  No
    parameters are set (the FMUs' defaults).  Returns a Result with rows
    t_0 .. t_N and columns ``time``, ``Component.output`` in SSD order.
    """
    import numpy as np
    from comanip.orchestrator.cosim.results import Result
    from comanip.orchestrator.system.ssd import read_ssd
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    system = read_ssd(SSP_DIR / "comanip.ssd")
    insts = {}
    try:
        for name, comp in system.components.items():
            path = fmu_paths[Path(comp.source).stem]
            md = read_model_description(str(path))
            fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path), unzipdir=str(Path(unzip_root) / name)),
                            modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
            fmu.instantiate()
            vr = {v.name: v.valueReference for v in md.modelVariables}
            outs = [v.name for v in md.modelVariables if v.causality == "output"]
            insts[name] = (fmu, vr, outs)

        def get_all():
            return {n: dict(zip(o, f.getReal([vr[x] for x in o]))) for n, (f, vr, o) in insts.items()}

        def transfer(values):
            for c in system.connections:
                fmu, vr, _ = insts[c.end_element]
                fmu.setReal([vr[c.end_connector]], [values[c.start_element][c.start_connector]])

        def row(t, values):
            return [t] + [values[n][o] for n, (_, _, outs) in insts.items() for o in outs]

        for fmu, _, _ in insts.values():
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
        transfer(get_all())
        for fmu, _, _ in insts.values():
            fmu.exitInitializationMode()
        values = get_all()
        rows = [row(time_of(0)[0], values)]
        for k in range(steps):
            transfer(values)
            t, h = time_of(k)
            for fmu, _, _ in insts.values():
                fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            values = get_all()
            rows.append(row(time_of(k + 1)[0], values))
    finally:
        for fmu, _, _ in insts.values():
            fmu.terminate()
            fmu.freeInstance()
    names = ["time"] + [f"{n}.{o}" for n, (_, _, outs) in insts.items() for o in outs]
    return Result(names, np.array(rows, dtype=float))
