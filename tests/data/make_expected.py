"""Regenerate the expected-output CSVs of tests/test_expected_output.py (Reference-FMU style regression data).

    python tests/data/make_expected.py

Each case is the in-process closed loop (orchestrator/cosim/closed_loop.py, Gauss-Seidel, h = 0.1 ms, every
10th step recorded) over its first 0.2 s; ``expected.json`` beside the CSVs says what produced each file (the
case's parameters, this script, comanip's version and git commit) and the tolerance per column group that a
rerun must meet.  Regenerate only when the physics or the control law change on purpose, and say why in the
commit.
"""

import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]

# name: (description, parameters over the paper scenario, Controller.mode)
CASES = {
    "paper_es_0.2s": ("the paper scenario, estimate/scale", {}, 1),
    "paper_baseline_0.2s": ("the paper scenario, compensation only (H + LC)", {}, 0),
    "step_target_es_0.2s": ("estimate/scale with the operator's target as a step (t_move = 0): the human force "
                            "is at its +-100 N limit in most of the first 0.2 s", {"Human.t_move": 0.0}, 1),
}
STOP_TIME, EVERY = 0.2, 10

# what a rerun may differ by, per column (the last bits of a refactoring; not a change of behaviour)
TOLERANCES = {
    "time": 0.0,
    "Plant.q1": 1e-12, "Plant.q2": 1e-12, "Plant.x": 1e-12, "Plant.y": 1e-12,  # rad, m
    "Plant.dq1": 1e-10, "Plant.dq2": 1e-10,  # rad/s
    "Plant.m_load": 1e-12,  # kg
    "Plant.F_load_x": 1e-8, "Plant.F_load_y": 1e-8,  # N (a velocity difference over h: rounding amplified 1e4-fold)
    "Human.F_H_x": 1e-9, "Human.F_H_y": 1e-9, "Human.x_d": 1e-12, "Human.y_d": 1e-12,  # N, m
    "Controller.tau1": 1e-8, "Controller.tau2": 1e-8,  # N m (backward differences amplify rounding 1e4-fold)
    "Controller.F_hat_x": 1e-8, "Controller.F_hat_y": 1e-8, "Controller.F_R_x": 1e-8, "Controller.F_R_y": 1e-8,
    "Controller.phase": 0.0,
}


def main():
    sys.path.insert(0, str(ROOT))
    from comanip.orchestrator.cosim.closed_loop import simulate_closed_loop
    from comanip.orchestrator.session.provenance import comanip_version, git_commit

    index = {"generator": "python tests/data/make_expected.py", "comanip_commit": git_commit(),
             "comanip_version": comanip_version(), "stop_time_s": STOP_TIME,
             "output_every": EVERY, "scheme": "gauss-seidel", "h_s": 1e-4, "tolerances": TOLERANCES, "cases": {}}
    for name, (text, params, mode) in CASES.items():
        result = simulate_closed_loop(params, stop_time=STOP_TIME, output_interval=EVERY, mode=mode)
        assert set(result.names) == set(TOLERANCES), sorted(set(result.names) ^ set(TOLERANCES))
        result.to_csv(HERE / f"{name}.csv")
        index["cases"][name] = {"description": text, "parameters": params, "Controller.mode": mode,
                                "file": f"{name}.csv"}
        print(f"wrote {HERE / (name + '.csv')} ({len(result)} rows)")
    (HERE / "expected.json").write_text(json.dumps(index, indent=2) + "\n")
    print(f"wrote {HERE / 'expected.json'}")


if __name__ == "__main__":
    main()
