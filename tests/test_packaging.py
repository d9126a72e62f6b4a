"""comanip as a Python package: one import name, package data, a wheel that works outside the source tree.

The wheel test builds an sdist and a wheel with ``python -m build`` (``twine check`` must
accept both), installs the wheel (not editable) with its ``sweep`` extra into a fresh virtual
environment, and runs the commands a user runs first from a folder outside the source tree, with
the FMU cache in a folder of its own: nothing may come from the checkout.
"""

import os
import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import pytest

from tests.optional import import_optional

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10: tomli (the sweep extra)
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
SETUPTOOLS = PYPROJECT["tool"]["setuptools"]


def test_every_package_folder_is_in_the_distribution_under_comanip():
    """pyproject lists the packages by hand (package-dir maps the top-level folders under comanip): none missing."""
    listed = set(SETUPTOOLS["packages"])
    found = set()
    for name, folder in SETUPTOOLS["package-dir"].items():
        base = ROOT / folder
        for init in base.rglob("__init__.py"):
            rel = init.parent.relative_to(base).parts
            found.add(".".join((name, *rel)))
    assert found == listed, (sorted(found - listed), sorted(listed - found))
    assert all(name == "comanip" or name.startswith("comanip.") for name in listed)


def test_the_run_path_imports_no_design_or_plotting_library(fmus, tmp_path):
    """comanip run (no figures) and a sweep point need numpy and fmpy, never scipy, cvxpy or matplotlib."""
    code = f"""
import sys
from comanip.orchestrator.cli import main
status = main(["run", "--mode", "es", "--stop-time", "0.02", "--no-plots", "--out", {str(tmp_path / 'run')!r}])
from comanip.orchestrator.sweep.worker import run_point
row = run_point({{"point": 0, "params": {{}}, "scheme": "gauss-seidel", "stop_time": 0.02, "step": 1e-4,
                 "in_process": True, "digest": None}})
heavy = sorted({{m.split(".")[0] for m in sys.modules}} & {{"scipy", "cvxpy", "matplotlib"}})
print("RESULT", status, row["status"], heavy)
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert "RESULT 0 ok []" in r.stdout, r.stdout + r.stderr


@pytest.fixture(scope="module")
def dists(tmp_path_factory):
    """(sdist, wheel) built from the checkout with python -m build."""
    import_optional("build", "the test extras (build)")
    out = tmp_path_factory.mktemp("dist")
    r = subprocess.run([sys.executable, "-m", "build", "--outdir", str(out), str(ROOT)], capture_output=True,
                       text=True, timeout=900)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    (sdist,), (wheel,) = sorted(out.glob("*.tar.gz")), sorted(out.glob("*.whl"))
    return sdist, wheel


def test_the_wheel_adds_one_import_name_and_carries_the_package_data(dists):
    _, wheel = dists
    with zipfile.ZipFile(wheel) as z:
        names = z.namelist()
    tops = {n.split("/")[0] for n in names}
    assert {t for t in tops if not t.endswith(".dist-info")} == {"comanip"}, sorted(tops)
    for data in ("comanip/fmus/comanip_controller.py", "comanip/fmus/comanip_fmu_support.py",
                 "comanip/fmus/native/fmi2_api.c", "comanip/fmus/native/fmi2_shim.h", "comanip/ssp/comanip.ssd",
                 "comanip/ssp/paper.ssv", "comanip/plant/faults.py", "comanip/orchestrator/scenario/plan.py",
                 "comanip/orchestrator/sweep/sweep-model-error.toml",
                 "comanip/orchestrator/cosim/c/stepping_loop.c", "comanip/orchestrator/cosim/c/stepping_loop.h"):
        assert data in names, data


def test_twine_accepts_the_sdist_and_the_wheel(dists):
    import_optional("twine", "the test extras (twine)")
    r = subprocess.run([sys.executable, "-m", "twine", "check", "--strict", *map(str, dists)], capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0 and r.stdout.count("PASSED") == 2, r.stdout + r.stderr


@pytest.mark.slow
def test_the_wheel_runs_outside_the_source_tree_in_a_fresh_virtual_environment(dists, tmp_path):
    _, wheel = dists
    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=True).create(env_dir)
    py = env_dir / "bin" / "python"
    r = subprocess.run([str(py), "-m", "pip", "install", "-q", f"{wheel}[sweep]"], capture_output=True, text=True,
                       timeout=1200)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    work = tmp_path / "elsewhere"
    work.mkdir()
    cache = tmp_path / "fmu-cache"
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env.update(COMANIP_FMU_DIR=str(cache), PATH=f"{env_dir / 'bin'}{os.pathsep}{env.get('PATH', '')}")
    comanip = env_dir / "bin" / "comanip"

    def run(*args, timeout=600):
        return subprocess.run([str(comanip), *map(str, args)], cwd=work, env=env, capture_output=True, text=True,
                              timeout=timeout)

    where = subprocess.run([str(py), "-c", "import comanip, comanip.orchestrator as o; print(comanip.__file__); "
                            "print(o.FMU_SOURCES); print(o.SSP_DIR); print(o.SOURCE_CHECKOUT)"], cwd=work, env=env,
                           capture_output=True, text=True, timeout=120)
    lines = where.stdout.split()
    assert len(lines) == 4 and all(str(env_dir) in p for p in lines[:3]) and lines[3] == "None", where
    short = run("run", "--stop-time", "0.1", "--out", "res")
    assert short.returncode == 0, short.stderr[-3000:]
    assert (work / "res" / "es.csv").is_file() and (work / "res" / "metrics.json").is_file()
    assert sorted(p.name for p in cache.glob("*.fmu")) == ["ComanipBridge.fmu", "ComanipController.fmu",
                                                           "ComanipHuman.fmu", "ComanipPlant.fmu"]
    assert not [p for p in env_dir.rglob("*.fmu")], "an FMU was built into the installation"
    built = run("build")
    assert built.returncode == 0 and built.stdout.count(str(cache)) == 4, built.stdout + built.stderr
    packed = run("ssp", "pack", "--out", "paper.ssp")
    assert packed.returncode == 0 and (work / "paper.ssp").is_file(), packed.stderr
    assert run("ssp", "validate", "paper.ssp").returncode == 0
    # the worked example of docs/results.md (installed: comanip sweep --example; 49 points), 20 ms of each
    example = run("sweep", "--example")
    assert example.returncode == 0 and "[[axis]]" in example.stdout, example.stderr
    spec = work / "model-error.toml"
    spec.write_text("stop_time = 0.02\n" + example.stdout)
    swept = run("sweep", spec, "--workers", "2", "--no-progress", timeout=900)
    assert swept.returncode == 0, swept.stdout[-2000:] + swept.stderr[-3000:]
    # 20 ms is too short to see an unstable loop grow: the 22 points whose radius is above 1 are unstable-predicted
    assert ("sweep: 49 points: 27 stable, 22 unstable-predicted, 0 saturated, 0 growing, 0 diverged, 0 failed"
            in swept.stdout)
    assert (work / "results" / "model-error.parquet").is_file()
    api = subprocess.run([str(py), "-c", "import comanip; o = comanip.simulate(stop_time=0.05, "
                          "parameters={'Controller.Phi': 2.0}); print('RESULT', o.plan.modes, "
                          "o.applied['es']['Controller.Phi'])"], cwd=work, env=env, capture_output=True, text=True,
                         timeout=300)
    assert "RESULT ['es'] {'value': 2.0, 'source': \"parameters['Controller.Phi']\"}" in api.stdout, api.stderr


def test_the_readme_python_example_runs(fmus):
    """README, "From Python": the block as it stands (2 s of the paper scenario with Phi = 2)."""
    import re

    text = (ROOT / "README.md").read_text()
    (block,) = re.findall(r"^```python\n(.*?)^```", text, re.S | re.M)
    scope = {}
    exec(compile(block, "README.md", "exec"), scope)  # noqa: S102 - the README's own example
    outcome = scope["outcome"]
    assert outcome.plan.modes == ["es"] and outcome.applied["es"]["Controller.Phi"]["value"] == 2.0
    assert outcome.metrics["es"]["amplification_felt"] == pytest.approx([2.0, 2.0], abs=0.1)
    assert len(outcome.results["es"]["Plant.x"]) == 20001
