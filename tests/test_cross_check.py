"""The FMI cross-check package of the native FMUs (orchestrator/cross_check.py, ``comanip build --native
--cross-check DIR``): its layout, and the FMU Compliance Checker run on it as the cross-check rules run an
importer -- each FMU alone, fed its ``_in.csv``, StepSize and StopTime from ``_ref.opt`` -- reproduces its
``_ref.csv`` within ``_ref.opt``'s RelTol.

fmuCheck adds the step up in floating point (t_{k+1} = t_k + h: t_100000 = 9.99999999999 s) and interpolates
the inputs linearly at its times; the package's rows are at t_k = k h.  So its outputs differ from the
reference in the last bits (measured and printed), far inside RelTol = 1e-6.
"""

import subprocess
import sys

import numpy as np
import pytest
from comanip.orchestrator.cross_check import PLATFORM, cross_check_folder, read_opt, write_cross_check

from tests.native.fmucheck_support import check, fmucheck
from tests.native.kinds import MODELS, fmus_of

pytestmark = pytest.mark.slow  # the paper's 10 s, once in our master, once per FMU in fmuCheck


@pytest.fixture(scope="module")
def fmucheck_exe(request):
    return fmucheck(request.config.cache)


@pytest.fixture(scope="module")
def package(tmp_path_factory):
    """``comanip build --native --cross-check DIR`` (the native FMUs in the FMU cache, built there if needed)."""
    fmus_of("native", 2)  # built (or found current) here first: a missing prerequisite skips with its reason
    out = tmp_path_factory.mktemp("cross-check")
    run = subprocess.run([sys.executable, "-m", "comanip", "build", "--native", "--cross-check", str(out)],
                         capture_output=True, text=True, timeout=1800)
    assert run.returncode == 0, run.stderr[-3000:]
    folders = {model: cross_check_folder(out, model) for model in MODELS}
    assert run.stdout.splitlines()[-3:] == [f"cross-check {folders[m]}" for m in MODELS], run.stdout
    return out, folders


def test_cross_check_needs_native_and_fmi_2(tmp_path):
    for options, message in ((["--cross-check", str(tmp_path)], "--cross-check DIR needs --native"),
                             (["--native", "--fmi", "3", "--cross-check", str(tmp_path)], "FMI 2.0 FMUs")):
        run = subprocess.run([sys.executable, "-m", "comanip", "build", *options], capture_output=True, text=True,
                             timeout=300)
        assert run.returncode != 0 and message in run.stderr, (options, run.returncode, run.stderr[-2000:])
    assert list(tmp_path.iterdir()) == []  # nothing built, nothing written


def test_write_cross_check_writes_what_the_command_writes(package, tmp_path):
    """The function behind the command, on the same FMUs: the same files (the FMU copied as it is)."""
    out, folders = package
    again = write_cross_check(tmp_path, {m: folders[m] / f"{m}.fmu" for m in MODELS}, stop_time=0.01)
    for model, folder in again.items():
        assert (folder / f"{model}.fmu").read_bytes() == (folders[model] / f"{model}.fmu").read_bytes()
        ref = (folder / f"{model}_ref.csv").read_text().splitlines()
        assert ref == (folders[model] / f"{model}_ref.csv").read_text().splitlines()[:len(ref)]
        assert len(ref) == 102  # header, t_0 .. t_100


def test_the_package_has_the_cross_check_layout(package):
    out, folders = package
    assert sorted(folders) == sorted(MODELS)
    for model, folder in folders.items():
        assert folder == cross_check_folder(out, model)
        rel = folder.relative_to(out).parts
        assert rel[:5] == ("fmus", "2.0", "cs", PLATFORM, "comanip") and rel[-1] == model
        assert sorted(p.name for p in folder.iterdir()) == sorted(
            [f"{model}.fmu", f"{model}_in.csv", f"{model}_ref.csv", f"{model}_ref.opt", "ReadMe.txt"])
        opt = read_opt(folder / f"{model}_ref.opt")
        assert opt == {"StartTime": 0.0, "StopTime": 10.0, "StepSize": 1e-4, "RelTol": 1e-6}
        ref = np.genfromtxt(folder / f"{model}_ref.csv", delimiter=",", names=True)
        assert len(ref) == 100_001 and ref["time"][-1] == pytest.approx(10.0, abs=1e-12)
        inputs = np.genfromtxt(folder / f"{model}_in.csv", delimiter=",", names=True)
        assert np.array_equal(inputs["time"], ref["time"])


def test_the_package_references_are_the_pythonfmu_fmus_jacobi_run(package, host_runs):
    """Our master with the native FMUs wrote them: the same numbers as with the pythonfmu FMUs, bit for bit."""
    reference = host_runs.reference()
    _, folders = package
    for model, folder in folders.items():
        component = model.removeprefix("Comanip")
        ref = np.genfromtxt(folder / f"{model}_ref.csv", delimiter=",", names=True)
        for name in ref.dtype.names[1:]:
            assert np.array_equal(ref[name], reference[f"{component}.{name}"]), (model, name)


@pytest.mark.parametrize("model", MODELS)
def test_fmucheck_fed_the_inputs_reproduces_the_reference(fmucheck_exe, package, model, tmp_path):
    folder = package[1][model]
    opt = read_opt(folder / f"{model}_ref.opt")
    run = check(fmucheck_exe, folder / f"{model}.fmu", tmp_path, "-k", "cs", "-i", folder / f"{model}_in.csv",
                "-h", repr(opt["StepSize"]), "-s", repr(opt["StopTime"]), "-n", "0")
    assert run.returncode == 0 and run.errors == 0, run.log[-3000:]
    got = np.genfromtxt(run.output, delimiter=",", names=True)
    ref = np.genfromtxt(folder / f"{model}_ref.csv", delimiter=",", names=True)
    n = len(ref)
    # fmuCheck's own times t_k (added up) against k h; a fixed-step FMU (the controller) takes one step past
    # StopTime, which fmuCheck's added-up time has not reached (its warning, docs/importing-the-controller-fmu.md)
    assert len(got) in (n, n + 1), len(got)
    assert np.abs(got["time"][:n] - ref["time"]).max() < 1e-9
    worst = 0.0
    for name in ref.dtype.names[1:]:
        scale = max(1.0, np.abs(ref[name]).max())
        diff = np.abs(got[name][:n] - ref[name]).max()
        worst = max(worst, diff / scale)
        assert diff <= opt["RelTol"] * scale, (name, diff, scale)
    print(f"fmuCheck on {model}'s cross-check package: worst difference {worst:.2g} of the signal's scale "
          f"(RelTol {opt['RelTol']:g})")
