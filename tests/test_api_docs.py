"""The API reference (docs/build_api.py, pdoc) builds without a warning and documents comanip's public names."""

import importlib.util
import sys
from pathlib import Path

import pytest

from tests.optional import import_optional

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def build_api():
    import_optional("pdoc", "pdoc, which builds the API reference (pip install -e '.[docs]', or the test extra)")
    spec = importlib.util.spec_from_file_location("build_api", ROOT / "docs" / "build_api.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_reference_builds_without_warnings(build_api, tmp_path):
    out = build_api.build(tmp_path / "api")
    top = (out / "comanip.html").read_text()
    for name in ("simulate", "Outcome", "UserError", "SimulationError"):
        assert f'id="{name}"' in top, name
    for page in ("controller/design/floquet.html", "controller/design/lmi.html", "orchestrator/scenario/run.html",
                 "orchestrator/sweep/runner.html", "orchestrator/cosim/master.html"):
        assert (out / "comanip" / page).is_file(), page
    assert not (out / "comanip" / "orchestrator" / "cli").exists()
    assert not list(out.rglob("bench.html"))


def test_a_warning_fails_the_build(build_api, tmp_path, monkeypatch):
    (tmp_path / "halfdone.py").write_text('"""A module whose __all__ names what it lacks."""\n__all__ = ["missing"]\n')
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(build_api.DocWarnings, match="'missing' in halfdone.__all__"):
        build_api.build(tmp_path / "api", specs=["halfdone"])
    sys.modules.pop("halfdone", None)
