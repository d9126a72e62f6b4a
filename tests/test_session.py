"""The run session (orchestrator/session/session.py): `comanip run` and `comanip.simulate` are one session."""

import json

import pytest
from comanip.orchestrator.cli import main
from comanip.orchestrator.cosim.metrics import json_text
from comanip.orchestrator.errors import SimulationError, UserError
from comanip.orchestrator.scenario import RunRequest
from comanip.orchestrator.scenario.plan import PYTHON_NAMES
from comanip.orchestrator.session import session as session_module

import comanip

STOP = 0.2  # [s]: two controller cycles of the paper scenario at h = 0.1 ms
SINGULAR = {"Plant.q2_0": 0.5235987755982988}  # an elbow angle where the arm's Jacobian is singular: es fails
TIMING = ("wall_time_s", "real_time_factor")  # this run's wall time: the one pair of numbers two runs differ in


@pytest.fixture
def modes_run(monkeypatch):
    """[(the session's report class, mode)] of every mode a session runs: which session ran it."""
    seen = []
    real = session_module.Session.run_mode

    def recording(self, mode):
        seen.append((type(self.report).__name__, mode))
        return real(self, mode)

    monkeypatch.setattr(session_module.Session, "run_mode", recording)
    return seen


def test_simulate_and_run_give_the_same_metrics_through_the_one_session(fmus, tmp_path, modes_run, capsys):
    out = tmp_path / "res"
    assert main(["run", "--mode", "es", "--stop-time", str(STOP), "--set", "Controller.Phi=2", "--no-plots",
                 "--out", str(out)]) == 0
    outcome = comanip.simulate(mode="es", stop_time=STOP, parameters={"Controller.Phi": 2.0})
    assert modes_run == [("Console", "es"), ("Report", "es")]  # the CLI's session printed, the API's is silent
    record = json.loads((out / "metrics.json").read_text())
    assert record["es"]["status"] == "complete" and record["es"]["file"] == "es.csv"
    numbers = {k: v for k, v in record["es"].items() if k not in ("status", "file", *TIMING)}
    simulated = json.loads(json_text(outcome.metrics["es"]))
    assert all(k in record["es"] and k in simulated for k in TIMING)
    assert numbers == {k: v for k, v in simulated.items() if k not in TIMING}
    assert numbers["amplification_commanded"] == pytest.approx([2.0, 2.0], abs=0.1)  # Phi = 2 was applied
    values = {k: a["value"] for k, a in record["provenance"]["parameters"]["es"].items()}
    assert values == json.loads(json_text({k: a["value"] for k, a in outcome.applied["es"].items()}))
    assert record["provenance"]["experiment"] == outcome.provenance["experiment"]
    assert outcome.status == "complete" and outcome.error is None


def test_a_session_without_a_folder_writes_nothing(fmus, tmp_path, monkeypatch, modes_run):
    monkeypatch.chdir(tmp_path)
    request = RunRequest(mode="both", stop_time=0.01, names=dict(PYTHON_NAMES))
    outcome = session_module.Session(request).run()
    assert outcome.status == "complete" and set(outcome.metrics) == {"es", "baseline"}
    assert modes_run == [("Report", "es"), ("Report", "baseline")]
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("runtime, message", [
    ({"cpu": 0}, "cpu: only with real_time"),
    ({"real_time": True, "late_budget": -1.0}, "late_budget -1.0: must be a finite number of seconds > 0"),
    ({"real_time": True, "rt_priority": 100}, "rt_priority 100: must be an integer in [1, 99]"),
])
def test_the_session_names_the_real_time_settings_as_its_caller_does(tmp_path, runtime, message, modes_run):
    request = RunRequest(mode="es", stop_time=0.01, names=dict(PYTHON_NAMES))
    with pytest.raises(UserError) as caught:
        session_module.Session(request, out=tmp_path / "res", runtime=runtime).run()
    assert str(caught.value).startswith(message)
    assert modes_run == [] and not (tmp_path / "res").exists()


def test_a_mode_that_fails_without_a_folder_is_its_error_with_the_partial_result(fmus, tmp_path, monkeypatch,
                                                                                   modes_run):
    monkeypatch.chdir(tmp_path)
    request = RunRequest(mode="both", stop_time=0.05, parameters=SINGULAR, names=dict(PYTHON_NAMES))
    outcome = session_module.Session(request).run()
    assert outcome.status == "failed" and outcome.results == {} and modes_run == [("Report", "es")]  # es stops it
    assert isinstance(outcome.error, SimulationError) and "singular" in str(outcome.error)
    partial = outcome.error.result
    assert partial is not None and len(partial) >= 1 and partial.time[-1] < 0.05
    with pytest.raises(SimulationError, match="singular") as caught:
        comanip.simulate(mode="es", stop_time=0.05, parameters=SINGULAR)
    assert caught.value.result is not None
    assert list(tmp_path.iterdir()) == []
