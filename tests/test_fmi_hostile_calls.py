"""No host can break the FMUs (issue 32): every function of the FMI 3.0 and 2.0 co-simulation APIs, in every state
of the standard's state machine, with NULL pointers, wrong lengths and value references of the wrong type.

For each FMU (ComanipPlant, ComanipHuman, ComanipController) of both kinds (pythonfmu/pythonfmu3 behind comanip's
shim, and the native C twins) and both FMI versions, a child process (tests/fmi_calls.py) calls the C functions
through ctypes, so that an abort or a crash is seen here as the child's exit and the call it was making, never as
pytest's death.  Checked:

- the child finishes: no abort, no crash, whatever was called;
- every call returns what the standard allows in that state (``fmi_calls.ALLOWED``, ``fmi_calls.expected``):
  fmi*Error for a call the state does not allow, for every misuse and for what the FMU declares it does not
  support; fmi*OK for a valid call where the state allows it; never fmi*Fatal;
- every fmi*Error of an instance came with a logged error message;
- fmi*FreeFMUState sets the caller's pointer to NULL;
- the instance is still usable after every fmi*Error: the rest of its run (inputs, steps, outputs read) equals a
  clean instance's run bit for bit, in every state the cases were made in (after Terminated: fmi*Reset and a
  whole run);
- instantiation: a wrong token or GUID, a NULL token, a ``file://`` URI, a folder that does not exist or is not
  the FMU's own (pythonfmu3) are refused with NULL and a message; Model Exchange is refused;
- an instance of NULL: every function fmi*Error, fmi*FreeInstance(NULL) harmless.
"""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests import fmi_calls
from tests.fmi_calls import ERROR, NOT_APPLICABLE, NOT_NULLED, STATES, STATUS_NAMES, case_id, cases, expected

REPO = Path(__file__).resolve().parents[1]
MODELS = ("ComanipPlant", "ComanipHuman", "ComanipController")
JOBS = [(fmi, kind, model) for fmi in (3, 2) for kind in fmi_calls.KINDS for model in MODELS]
_results = {}


def _fmu_path(fmi, kind, model):
    if kind == "native":
        from comanip.orchestrator.native_build import native_fmu_paths

        return native_fmu_paths(fmi=fmi)[model]
    from comanip.orchestrator.fmu_build import DEFAULT_FMU_DIR, build_fmus

    if fmi == 3:
        pytest.importorskip("pythonfmu3", reason="the FMI 3.0 FMUs are built with pythonfmu3 (pip install pythonfmu3)")
    return build_fmus(DEFAULT_FMU_DIR, fmi=fmi)[model][0]


def result(fmi, kind, model, tmp_path_factory):
    """The child's records for one FMU, run once per session: {"lines": [...], "rc": int, "stderr": str}."""
    key = (fmi, kind, model)
    if key not in _results:
        job = {"fmi": fmi, "kind": kind, "path": str(_fmu_path(fmi, kind, model)),
               "states": ["instantiate", "clean", "null", *STATES]}
        job_file = tmp_path_factory.mktemp("hostile") / "job.json"
        job_file.write_text(json.dumps(job))
        proc = subprocess.run([sys.executable, "-m", "tests.fmi_calls", str(job_file)], cwd=REPO, capture_output=True,
                              text=True, timeout=600)
        lines = [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]
        _results[key] = {"lines": lines, "rc": proc.returncode, "stderr": proc.stderr}
    return _results[key]


def _by_state(lines):
    """{state: [records]} of the child's output."""
    out, state = {}, None
    for record in lines:
        if "begin" in record:
            state = record["begin"]
            out[state] = []
        elif state is not None:
            out[state].append(record)
    return out


def _ran(res):
    last = [r["calling"] for r in res["lines"] if "calling" in r][-1:] or ["(nothing)"]
    assert res["rc"] == 0 and res["lines"] and res["lines"][-1] == {"done": True}, (
        f"the host process ended with {res['rc']} while calling {last[0]}: {res['stderr'][-2000:]}")


@pytest.fixture(params=JOBS, ids=[f"fmi{f}-{k}-{m}" for f, k, m in JOBS])
def job(request, tmp_path_factory):
    fmi, kind, model = request.param
    res = result(fmi, kind, model, tmp_path_factory)
    _ran(res)
    return fmi, kind, _by_state(res["lines"])


def test_every_call_returns_what_the_standard_allows(job):
    fmi, kind, states = job
    wrong, count = [], 0
    for state in STATES:
        made = {r["case"]: r for r in states[state] if "case" in r}
        for case in cases(fmi):
            if (case.only is not None and kind not in case.only) or (
                    case.transition and state in fmi_calls.ALLOWED[fmi][case.function]):
                continue
            record = made.get(case_id(case))
            assert record is not None, f"{case_id(case)} was not called in {state}"
            if record["status"] == NOT_APPLICABLE:
                continue
            allowed = expected(fmi, case, state)
            count += 1
            if record["status"] not in allowed:
                got = "the caller's pointer left non-NULL" if record["status"] == NOT_NULLED else \
                    STATUS_NAMES[record["status"]]
                wrong.append(f"{state}: {case_id(case)} -> {got}, allowed {[STATUS_NAMES[s] for s in allowed]}")
            elif record["status"] == ERROR and record["logged"] < 1:
                wrong.append(f"{state}: {case_id(case)} -> Error without a logged message")
    assert count > 150
    assert wrong == [], "\n".join(wrong)


def test_the_instance_is_still_usable_after_every_error(job):
    fmi, kind, states = job
    clean = [r for r in states["clean"] if "outputs" in r][0]["outputs"]
    assert len(clean) == fmi_calls.STEPS and any(float.fromhex(v) != 0.0 for row in clean for v in row)
    for state in STATES:
        outputs = [r for r in states[state] if "outputs" in r]
        assert outputs, f"no run after the cases in {state}"
        assert outputs[0]["outputs"] == clean, f"the run after the cases in {state} differs from a clean one"


def test_instantiation_refuses_what_is_not_this_fmu(job):
    fmi, kind, states = job
    records = [r for r in states["instantiate"] if "case" in r]
    assert len(records) >= 4
    for r in records:
        assert r["instance"] == r["wanted"], r["case"]
        if not r["wanted"]:
            assert r["logged"] >= 1, f"{r['case']}: refused without a message"


def test_a_null_instance_is_refused_everywhere(job):
    fmi, kind, states = job
    records = [r for r in states["null"] if "case" in r and r["case"] != "NULL instance: FreeInstance"]
    assert len(records) == len(cases(fmi))
    assert [r["case"] for r in records if r["status"] not in (ERROR, NOT_APPLICABLE)] == []
