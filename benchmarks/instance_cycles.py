"""Instantiate/free cycles: how much a host process grows per FMU instance it creates and frees.

Not part of the test suite (tests/test_fmu_robustness.py checks 200 cycles).  Written for issue 23:
pythonfmu 0.7.0's fmi2Instantiate runs the slave script twice and never releases what the second
run defines, so every instance used to keep its own copy of the FMU's modules alive (~0.3-0.5 MiB
an instance); comanip_fmu_support.model_class and friends share one copy per FMU copy.

    python benchmarks/instance_cycles.py                      # 1,000 cycles of each FMU in the FMU cache
    python benchmarks/instance_cycles.py --cycles 200 --fmus DIR --names ComanipPlant

Per FMU, in a fresh fmpy process each (tests/fmu_cycles.py): instantiate, setup, initialise, 5 steps,
terminate, free (the bridge, which needs a HIL target to initialise: instantiate, setup, enter
initialisation, free), after 10 warm-up cycles; it prints the RSS growth over the cycles [MiB],
per cycle [kB], the growth of sys.path and the time taken.  Exit status 0 if every FMU stayed below
``--limit`` MiB (default 20, the issue's bound for 1,000 cycles), else 1.
"""

import argparse
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from tests.fmu_cycles import instance_cycles  # noqa: E402

NAMES = ("ComanipPlant", "ComanipHuman", "ComanipController", "ComanipBridge")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=1000)
    parser.add_argument("--fmus", type=Path, help="folder of the FMUs (default: the FMU cache, built if needed)")
    parser.add_argument("--names", default=",".join(NAMES), help="comma-separated model identifiers")
    parser.add_argument("--limit", type=float, default=20.0, help="largest growth allowed [MiB]")
    args = parser.parse_args(argv)
    if args.fmus is None:
        from comanip.orchestrator.fmu_build import fmu_paths

        paths = fmu_paths()
    else:
        paths = {n: args.fmus / f"{n}.fmu" for n in NAMES}
    worst = 0.0
    print(f"{args.cycles} instantiate/free cycles per FMU, one fresh process each (after 10 warm-up cycles)")
    for name in args.names.split(","):
        r = instance_cycles(paths[name], args.cycles)
        worst = max(worst, r["rss_mib"])
        print(f"{name:18} RSS {r['rss_before_mib']:6.1f} MiB {r['rss_mib']:+8.2f} MiB "
              f"({r['rss_mib'] * 1024 / args.cycles:7.2f} kB/cycle), sys.path {r['sys_path']:+d}, "
              f"{r['seconds']:6.1f} s", flush=True)
    return 0 if worst < args.limit else 1


if __name__ == "__main__":
    sys.exit(main())
