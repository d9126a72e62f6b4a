"""``comanip target``: serve the controller to a hardware-in-the-loop bridge (the stand-in for a real-time board).

Runs the controller's numerical core with the controller FMU's parameters (by
default the paper scenario; ``--ssv`` applies the Controller.* entries of an
SSP parameter set) and answers the ComanipBridge FMU over UDP until SIGINT or
SIGTERM; then prints its counters.  Two protocols (docs/hil-protocol.md says
which to pick):

* the comanip HIL protocol v1 (default; docs/hil-protocol.md);
* ``--dcp``: a DCP 1.0 slave (docs/dcp-profile.md, section 12), non-real-time
  and soft real-time; ``--write-dcpx FILE`` writes its slave description (with
  the port bound) before it serves.

    comanip target                      # v1 on udp 127.0.0.1:47100
    comanip target --port 0             # a free port, printed on the first line
    comanip run --hil --set Controller.port=N
    comanip target --dcp --write-dcpx controller.dcpx
    comanip run --hil --set Controller.protocol=2
"""

import argparse
from pathlib import Path

__all__ = ["add_parser"]


def add_parser(sub, name, help_text):
    from comanip.hil_link.comanip_v1 import DEFAULT_PORT, SPIN_S

    p = sub.add_parser(name, help=help_text, description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--port", type=int, default=DEFAULT_PORT,
                   help=f"UDP port (default {DEFAULT_PORT}; 0: a free port, printed)")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to bind (default 127.0.0.1, loopback; neither protocol has authentication)")
    p.add_argument("--ssv", type=Path, default=None, metavar="FILE",
                   help="apply the Controller.* parameters of this SSP parameter set (SSV)")
    p.add_argument("--dcp", action="store_true",
                   help="be a DCP 1.0 slave (docs/dcp-profile.md) instead of a comanip v1 target")
    p.add_argument("--write-dcpx", type=Path, default=None, metavar="FILE",
                   help="with --dcp: write the slave description (dcpx, with the port bound) to FILE, then serve")
    p.add_argument("--master-timeout", type=float, default=None, metavar="S",
                   help="with --dcp: a master that sends nothing for S seconds is gone: its session ends, the slave is "
                        "back in ALIVE for any master (default 10; docs/dcp-profile.md, section 5)")
    p.add_argument("--spin-us", type=float, default=None, metavar="US",
                   help=f"after each datagram, poll without sleeping for this long (default {SPIN_S * 1e6:g} us; "
                        "with --dcp 500 us, also before each soft-real-time step; 0: sleep, lowest CPU use)")
    p.add_argument("--chaos", type=int, default=None, metavar="SEED", help=argparse.SUPPRESS)  # fault injection
    p.set_defaults(func=run)


def run(args):
    from ..hil.serve import CLI_NAMES, serve

    return serve(args.host, args.port, args.ssv, args.dcp, args.write_dcpx, args.master_timeout, args.spin_us,
                 args.chaos, names=CLI_NAMES)
