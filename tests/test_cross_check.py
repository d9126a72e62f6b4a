"""The FMI cross-check package of the native FMUs (orchestrator/cross_check.py, ``comanip build --native
--cross-check DIR``): its layout, and the FMU Compliance Checker run on it as the cross-check rules run an
importer -- each FMU alone, fed its ``_in.csv``, StepSize and StopTime from ``_ref.opt`` -- reproduces its
``_ref.csv`` within ``_ref.opt``'s RelTol.

fmuCheck adds the step up in floating point (t_{k+1} = t_k + h: t_100000 = 9.99999999999 s) and interpolates
the inputs linearly at its times; the package's rows are at t_k = k h.  So its outputs differ from the
reference in the last bits (measured and printed), far inside RelTol = 1e-6.
"""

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
    out = tmp_path_factory.mktemp("cross-check")
    return out, write_cross_check(out, fmus_of("native", 2))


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
