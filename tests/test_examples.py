"""examples/: the notebook runs (nbclient) and is committed without outputs; the fmpy system script runs the
packed system as our Jacobi master does, bit for bit, where fmpy's simulate_ssp fails at t = 0 as documented
(docs/importing-the-controller-fmu.md, section 0)."""

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.native.hosts_common import make_archive
from tests.optional import import_optional

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK = ROOT / "examples" / "paper_scenario.ipynb"


def test_the_committed_notebook_has_no_outputs():
    cells = [c for c in json.loads(NOTEBOOK.read_text())["cells"] if c["cell_type"] == "code"]
    assert cells
    for cell in cells:
        assert cell["outputs"] == [] and cell["execution_count"] is None, "".join(cell["source"])[:80]


@pytest.mark.slow
def test_the_notebook_runs(fmus, tmp_path):
    nbformat = import_optional("nbformat", "the test extra (nbformat, nbclient, ipykernel)")
    nbclient = import_optional("nbclient", "the test extra (nbformat, nbclient, ipykernel)")
    import_optional("ipykernel", "the test extra (nbformat, nbclient, ipykernel)")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}}).execute()
    text = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.outputs)
    assert "es       felt amplification x/y 2.99" in text, text
    assert "boundary: stable from 6.35" in text, text  # the lightest stable load, docs/stability.md: 6.35 kg
    # 4 kg lies below the lightest stable load: its 2 s run ends quiet, its radius says it is not stable
    assert text.count(" kg: stable ") == 2 and "4.0 kg: unstable-predicted" in text, text
    assert any(o.output_type == "display_data" for c in nb.cells if c.cell_type == "code" for o in c.outputs)


def _script():
    spec = importlib.util.spec_from_file_location("fmpy_system", ROOT / "examples" / "fmpy_system.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_fmpy_system_script_is_our_jacobi_master_bit_for_bit(fmus, tmp_path):
    import comanip

    archive = make_archive(tmp_path / "comanip.ssp", fmus)
    rows = np.array(_script().simulate_system(str(archive), stop_time=0.05))
    ours = comanip.simulate(archive, mode="es", stop_time=0.05, scheme="jacobi").results["es"]
    assert len(rows) == 500 and ours["time"][-1] == pytest.approx(0.05)
    assert rows[:, 1].tolist() == ours["Plant.x"][1:].tolist()
    assert rows[:, 2].tolist() == ours["Plant.y"][1:].tolist()


def test_fmpy_simulate_ssp_zeroes_the_connectors_and_fails_at_t0(fmus, tmp_path):
    """In a fresh process (after another fmpy run in this one, the FMU's log message did not reach its stdout)."""
    archive = make_archive(tmp_path / "comanip.ssp", fmus)
    code = ("import sys; from fmpy.ssp.simulation import simulate_ssp; "
            "simulate_ssp(sys.argv[1], stop_time=0.01, step_size=1e-4)")
    proc = subprocess.run([sys.executable, "-c", code, str(archive)], capture_output=True, text=True, timeout=300)
    assert proc.returncode != 0 and "fmi2DoStep failed" in proc.stderr, proc.stderr[-2000:]
    logged = proc.stdout + proc.stderr
    assert "step at t = 0.0 s failed: Jacobian J(q) is singular at theta1 = 0.0 rad" in logged, logged[-2000:]
