"""How fast ``comanip target --dcp`` notices a DCP master that vanished, and serves the next one.

Each round starts a DCP master (the bridge's ``DcpLink``) in a child process on one fixed port, lets it
step, kills it (SIGKILL) and measures the time from the kill to the target's line "ended: master
vanished"; then a new master from the same port makes 200 steps and deregisters.  A last round kills a
master and starts the next one from its port at once (served before the timeout: it registers again).

    python benchmarks/dcp_master_vanish.py [--rounds N] [--master-timeout S]

Prints each round and the detection time's minimum, median and maximum (seconds); exit 1 if a round failed.
"""

import argparse
import os
import statistics
import sys
import time

from comanip.orchestrator.hil.process import DcpMasterProcess, TargetProcess, free_udp_port

VANISHED = r"ended: master vanished"


def _round(target, port, timeout_s):
    """(detection time [s], the next master served?) of one kill."""
    first = DcpMasterProcess(target, port)
    second = None
    try:
        if not first.wait_stepping():
            raise RuntimeError(f"the first master did not step: {first.finish()[2]}")
        mark = target.mark()
        killed = first.kill()
        target.wait_for(VANISHED, timeout_s + 10.0, since=mark)
        detected = time.monotonic() - killed
        second = DcpMasterProcess(target, port, 200)
        status, out, _ = second.finish()
        return detected, status == 0 and out.split() == ["stepping", "stopped"]
    finally:
        first.kill()
        if second is not None:
            second.kill()


def _restart_at_once(target, port):
    """Seconds from killing a master to a new one from its port having deregistered after 200 steps."""
    first = DcpMasterProcess(target, port)
    second = None
    try:
        first.wait_stepping()
        killed = first.kill()
        second = DcpMasterProcess(target, port, 200)
        status, out, _ = second.finish()
        return time.monotonic() - killed, status == 0 and out.split() == ["stepping", "stopped"]
    finally:
        first.kill()
        if second is not None:
            second.kill()


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rounds", type=int, default=10)
    p.add_argument("--master-timeout", type=float, default=1.0, metavar="S")
    args = p.parse_args(argv)
    print(f"load average {os.getloadavg()[0]:.2f}; comanip target --dcp --master-timeout {args.master_timeout:g}")
    target = TargetProcess("--dcp", "--master-timeout", str(args.master_timeout))
    times, failed = [], 0
    try:
        port = free_udp_port()
        for i in range(args.rounds):
            detected, served = _round(target, port, args.master_timeout)
            times.append(detected)
            failed += not served
            print(f"round {i + 1}: noticed {detected:.3f} s after the kill; the next master from port {port}: "
                  f"{'served' if served else 'NOT served'}")
        elapsed, served = _restart_at_once(target, port)
        failed += not served
        print(f"started again at once on port {port}: {'served' if served else 'NOT served'}, "
              f"{elapsed:.3f} s from the kill to its 200 steps and deregistration")
    finally:
        target.stop()
    print(f"detection [s]: min {min(times):.3f}, median {statistics.median(times):.3f}, max {max(times):.3f} "
          f"({len(times)} kills, --master-timeout {args.master_timeout:g} s); {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
