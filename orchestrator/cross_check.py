"""The FMI cross-check package of the native FMUs: ``comanip build --native --cross-check DIR`` (issue 30, item 5).

Per FMU, the layout of the FMI cross-check repository (modelica/fmi-cross-check, "fmus/<FMI version>/<kind>/
<platform>/<tool>/<tool version>/<model>/")::

    DIR/fmus/2.0/cs/linux64/comanip/<comanip version>/ComanipController/
        ComanipController.fmu
        ComanipController_in.csv    its inputs over time: what our master gave it in the paper scenario
        ComanipController_ref.csv   its outputs over time in that run
        ComanipController_ref.opt   StartTime, StopTime, StepSize, RelTol
        ReadMe.txt

The run is our master's Jacobi run of ssp/comanip.ssd (paper.ssv) over the paper's 10 s with these FMUs: a row at
t_k of ``_in.csv`` holds the inputs the FMU steps from t_k with (its sources' outputs at t_k), the row at t_k of
``_ref.csv`` its outputs at t_k (after the step that ends there; t_0: after initialisation).  An importer that
sets the inputs of t_k and steps from t_k over StepSize (fmuCheck: ``-i _in.csv -h StepSize -s StopTime -n 0``)
reproduces ``_ref.csv``: within RelTol relative to each signal's largest magnitude (at least 1).

The platform folder is linux64: the reference results are computed on x86_64 Linux (the FMUs also carry their
other platforms' binaries and their C sources).
"""

import shutil
from pathlib import Path

__all__ = ["write_cross_check", "cross_check_folder", "PLATFORM", "TOOL", "STOP_TIME", "REL_TOL",
           "add_arguments", "check_arguments", "run_from_cli", "read_opt"]

PLATFORM = "linux64"
TOOL = "comanip"
STOP_TIME = 10.0  # [s] the paper scenario
REL_TOL = 1e-6  # the comparison's relative tolerance (of each signal's largest magnitude, at least 1)


def _version():
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("comanip")
    except PackageNotFoundError:
        return "0.0.0"


def cross_check_folder(out_dir, model):
    """``out_dir/fmus/2.0/cs/linux64/comanip/<version>/<model>``."""
    return Path(out_dir) / "fmus" / "2.0" / "cs" / PLATFORM / TOOL / _version() / model


def _paper_run(fmu_paths, stop_time):
    """Our master, Jacobi, ssp/comanip.ssd with paper.ssv, each component's FMU from ``fmu_paths``: (system, Result)."""
    from . import SSP_DIR
    from .cosim.master import CoSimulation, MasterOptions
    from .system.ssd import read_ssd

    system = read_ssd(SSP_DIR / "comanip.ssd")
    for comp in system.components.values():
        comp.source = str(Path(fmu_paths[Path(comp.source).stem]).resolve())
    with CoSimulation(system, MasterOptions(scheme="jacobi", stop_time=stop_time)) as sim:
        return system, sim.run()


def _csv(names, columns):
    """CSV text: a header of names, then one row per time point, every value round-trip exact (repr)."""
    rows = [",".join(names)]
    rows += [",".join(repr(float(v)) for v in row) for row in zip(*columns)]
    return "\n".join(rows) + "\n"


def _readme(model, fmu_name, inputs, outputs, step, stop_time, rows):
    return f"""{model} (comanip {_version()}), FMI 2.0 co-simulation, native (C99) twin of comanip's pythonfmu FMU.

Tool: comanip (co-simulation of human-robot co-manipulation), its command `comanip build --native`.
The FMU carries binaries for x86_64 and aarch64 Linux, x86_64 Windows, x86_64 and aarch64 macOS, and its C
sources (sources/, a source-code FMU).  No other requirement: no Python, no library but the C library.

The run: comanip's master, Jacobi scheme, the paper scenario (ssp/comanip.ssd with paper.ssv) from 0 to
{stop_time!r} s at a macro step of {step!r} s ({rows} rows, t_0 .. t_N).
{fmu_name}_in.csv: its inputs ({", ".join(inputs) or "none"}): the row at t_k holds what it steps from t_k with.
{fmu_name}_ref.csv: its outputs ({", ".join(outputs)}): the row at t_k holds them after the step that ends at
t_k (t_0: after initialisation).
{fmu_name}_ref.opt: StartTime, StopTime, StepSize, RelTol.  Set the inputs of t_k, step from t_k over StepSize
(fmuCheck.linux64 -i {fmu_name}_in.csv -h {step!r} -s {stop_time!r} -n 0 {fmu_name}.fmu) and compare every output
with {fmu_name}_ref.csv to RelTol times the signal's largest magnitude (at least 1).
"""


def write_cross_check(out_dir, fmu_paths, stop_time=STOP_TIME, rel_tol=REL_TOL):
    """Write the cross-check package of the three FMUs ``fmu_paths`` ({model identifier: .fmu}) into ``out_dir``
    from our paper-scenario run with them; returns {model identifier: its folder}."""
    from fmpy import read_model_description

    system, result = _paper_run(fmu_paths, stop_time)
    step = float(system.step_size)
    time = result.time
    folders = {}
    for name, comp in system.components.items():
        ident = Path(comp.source).stem
        md = read_model_description(comp.source)
        inputs = [v.name for v in md.modelVariables if v.causality == "input"]
        outputs = [v.name for v in md.modelVariables if v.causality == "output"]
        source_of = {(c.end_element, c.end_connector): f"{c.start_element}.{c.start_connector}"
                     for c in system.connections}
        folder = cross_check_folder(out_dir, ident)
        folder.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(comp.source, folder / f"{ident}.fmu")
        (folder / f"{ident}_in.csv").write_text(
            _csv(["time", *inputs], [time] + [result[source_of[(name, i)]] for i in inputs]))
        (folder / f"{ident}_ref.csv").write_text(
            _csv(["time", *outputs], [time] + [result[f"{name}.{o}"] for o in outputs]))
        (folder / f"{ident}_ref.opt").write_text(
            f"StartTime, {float(time[0])!r}\nStopTime, {float(stop_time)!r}\nStepSize, {step!r}\n"
            f"RelTol, {float(rel_tol)!r}\n")
        (folder / "ReadMe.txt").write_text(_readme(ident, ident, inputs, outputs, step, stop_time, len(time)))
        folders[ident] = folder
    return folders


def read_opt(path):
    """``{'StartTime': 0.0, 'StopTime': 10.0, 'StepSize': 0.0001, 'RelTol': 1e-06}`` of a ``_ref.opt`` file."""
    out = {}
    for line in Path(path).read_text().splitlines():
        if "," in line:
            key, value = line.split(",", 1)
            out[key.strip()] = float(value)
    return out


# ------------------------------------------------------------------ the hook in `comanip build`


def add_arguments(parser):
    """``--cross-check DIR`` of ``comanip build`` (orchestrator/cli/build.py)."""
    parser.add_argument("--cross-check", type=Path, default=None, metavar="DIR",
                        help="with --native: also write the FMI cross-check package of the native FMI 2.0 FMUs "
                             "(fmus/2.0/cs/linux64/comanip/<version>/<model>/: the FMU, <model>_in.csv, "
                             "<model>_ref.csv and _ref.opt from the paper scenario's 10 s, a ReadMe) into DIR")


def check_arguments(args):
    """UserError unless ``--cross-check DIR`` comes with ``--native`` (FMI 2.0) and DIR can be a folder."""
    from .cli.errors import UserError

    if not getattr(args, "native", False):
        raise UserError("--cross-check DIR needs --native (the package is of the native FMUs)")
    if getattr(args, "fmi", 2) != 2:
        raise UserError("--cross-check DIR: the cross-check package is of the FMI 2.0 FMUs (no --fmi 3)")
    out = Path(args.cross_check)
    if out.exists() and not out.is_dir():
        raise UserError(f"--cross-check {out}: is a file, not a folder")


def run_from_cli(args):
    """``comanip build --native --cross-check DIR``, after the native FMI 2.0 FMUs were built (into --out, else
    the native folder of the FMU cache): the package written into DIR; returns the exit status."""
    from .cli.errors import UserError, busy
    from .native_build import NATIVE_MODELS, native_dir

    check_arguments(args)
    out = Path(args.cross_check)
    folder = native_dir(getattr(args, "out", None), 2)
    paths = {name: folder / f"{name}.fmu" for name in NATIVE_MODELS}
    busy(f"running the paper scenario ({STOP_TIME:g} s) for the cross-check references ...")
    try:
        folders = write_cross_check(out, paths)
    except OSError as exc:
        raise UserError(f"--cross-check {out}: cannot write: {exc.strerror or exc}") from None
    for folder in folders.values():
        print(f"cross-check {folder}")
    return 0
