"""Write the 10 s trajectories that tests/test_expected_output.py holds the in-process loop to (within 1e-12 m).

    python tests/data/make_trajectory_10s.py

with the comanip to pin importable (e.g. a venv with ``pip install -e`` of a checkout of that commit).
Writes, beside this file, ``trajectory_10s_<case>.csv``: the load's position (x, y) [m] and the joint
angles [rad] every 100th macro step (h = 0.1 ms, Gauss-Seidel) of the paper scenario in both modes over
10 s, and ``trajectory_10s.json``: which commit made them and the tolerance.  The files in the repository
were made by commit 286659f, the implementation before the models' rewrite for speed (issue 26):
a rewrite may change the last bits, not the trajectory.
"""

import json
import subprocess
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
CASES = {"paper_es": 1, "paper_baseline": 0}
COLUMNS = ["time", "Plant.x", "Plant.y", "Plant.q1", "Plant.q2"]
STOP_TIME, EVERY, TOLERANCE_M = 10.0, 100, 1e-12


def _commit(path):
    proc = subprocess.run(["git", "-C", str(path), "rev-parse", "HEAD"], capture_output=True, text=True)
    return proc.stdout.strip() or None


def main():
    import comanip.plant
    from comanip.orchestrator.cosim.closed_loop import simulate_closed_loop

    index = {"generator": "python tests/data/make_trajectory_10s.py",
             "comanip_commit": _commit(Path(comanip.plant.__file__).resolve().parent), "stop_time_s": STOP_TIME,
             "h_s": 1e-4, "output_every": EVERY, "scheme": "gauss-seidel", "columns": COLUMNS,
             "tolerance_m": TOLERANCE_M, "tolerance_rad": TOLERANCE_M, "cases": {}}
    for name, mode in CASES.items():
        r = simulate_closed_loop(stop_time=STOP_TIME, output_interval=EVERY, mode=mode)
        data = np.column_stack([r[c] for c in COLUMNS])
        path = HERE / f"trajectory_10s_{name}.csv"
        np.savetxt(path, data, fmt="%.17g", delimiter=",", header=",".join(COLUMNS), comments="")
        index["cases"][name] = {"Controller.mode": mode, "file": path.name}
        print(f"wrote {path} ({len(data)} rows)")
    (HERE / "trajectory_10s.json").write_text(json.dumps(index, indent=2) + "\n")


if __name__ == "__main__":
    main()
