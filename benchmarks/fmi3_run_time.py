"""How long the paper scenario takes through comanip's master with the FMI 3.0 FMUs (pythonfmu3 behind comanip's
FMI 3.0 shim, which checks every call: fmus/native/fmi3_shim.c) and with the FMI 2.0 ones.

    python benchmarks/fmi3_run_time.py [--stop-time S] [--runs N]

Builds the FMUs if needed (the FMU cache, $COMANIP_FMU_DIR), copies comanip's SSD with the FMI 3.0 FMUs into a
temporary folder, and prints the wall time [s] of ``comanip.simulate`` (both modes, loading and metrics included)
per run and FMI version.
"""

import argparse
import shutil
import tempfile
import time
from pathlib import Path

from comanip.orchestrator.fmu_build import DEFAULT_FMU_DIR, build_fmus
from comanip.orchestrator.session import simulate

from comanip import ssp


def _system3(folder):
    for f in Path(ssp.__file__).parent.glob("*.ss[dv]"):
        shutil.copy(f, folder)
    (folder / "resources").mkdir()
    for path, _ in build_fmus(DEFAULT_FMU_DIR, fmi=3).values():
        shutil.copy(path, folder / "resources" / path.name)
    return folder / "comanip.ssd"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stop-time", type=float, default=10.0)
    parser.add_argument("--runs", type=int, default=2)
    args = parser.parse_args()
    build_fmus(DEFAULT_FMU_DIR, fmi=2)
    with tempfile.TemporaryDirectory() as tmp:
        ssd = _system3(Path(tmp))
        for fmi, system in ((2, None), (3, str(ssd))):
            for run in range(args.runs):
                start = time.perf_counter()
                simulate(system, mode="both", stop_time=args.stop_time)
                print(f"FMI {fmi}.0, run {run + 1}: {time.perf_counter() - start:.2f} s for {args.stop_time:g} s "
                      "of the paper scenario, both modes")


if __name__ == "__main__":
    main()
