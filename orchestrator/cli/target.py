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

from .errors import UserError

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
    from comanip.hil_link.comanip_v1 import SPIN_S

    if not 0 <= args.port <= 65535:
        raise UserError(f"--port {args.port}: must be an integer in [0, 65535] (0: a free port)")
    if args.spin_us is not None and not 0 <= args.spin_us <= 1e6:
        raise UserError(f"--spin-us {args.spin_us:g}: must be in [0, 1000000]")
    if not args.dcp and args.write_dcpx is not None:
        raise UserError("--write-dcpx: only with --dcp (a DCP slave has a slave description; v1 has none)")
    if args.dcp and args.chaos is not None:
        raise UserError("--chaos: only for the v1 target (not with --dcp)")
    if args.master_timeout is not None:
        from ..hil.dcp_target import MAX_MASTER_TIMEOUT_S

        if not args.dcp:
            raise UserError("--master-timeout: only with --dcp (the v1 target's START takes a session over)")
        if not 0 < args.master_timeout <= MAX_MASTER_TIMEOUT_S:
            raise UserError(f"--master-timeout {args.master_timeout:g}: must be in (0, {MAX_MASTER_TIMEOUT_S:g}] s")
    values, note = {}, "paper scenario"
    if args.ssv is not None:  # (the SSP readers are imported only then)
        from ..hil.target import values_from_ssv
        from ..system.ssv import SSVError
        from ..system.xmlsafe import UnsafeXML

        try:
            values, ignored = values_from_ssv(args.ssv)
        except (OSError, SSVError, UnsafeXML) as exc:
            raise UserError(f"--ssv {args.ssv}: {exc}") from None
        note = f"paper scenario + {len(values)} Controller.* values from {args.ssv}"
        if ignored:
            note += f" ({ignored} other entries ignored)"
    if args.dcp:
        from ..hil.dcp_target import DEFAULT_MASTER_TIMEOUT_S, DcpxWriteError, run_dcp_target

        spin_s = 0.0005 if args.spin_us is None else args.spin_us * 1e-6
        timeout = DEFAULT_MASTER_TIMEOUT_S if args.master_timeout is None else args.master_timeout
        try:
            return run_dcp_target(args.host, args.port, values, note, write_dcpx=args.write_dcpx, spin_s=spin_s,
                                  master_timeout_s=timeout)
        except ValueError as exc:  # the controller's h is no DCP time resolution
            raise UserError(f"Controller.h: {exc}") from None
        except DcpxWriteError as exc:
            raise UserError(f"--write-dcpx {args.write_dcpx}: cannot write: {exc.strerror or exc}") from None
        except OSError as exc:
            raise UserError(f"cannot serve on udp {args.host}:{args.port}: {exc.strerror or exc}") from None
    from ..hil.target import run_target

    spin_s = SPIN_S if args.spin_us is None else args.spin_us * 1e-6
    try:
        return run_target(args.host, args.port, values, note, chaos_seed=args.chaos, spin_s=spin_s)
    except OSError as exc:
        raise UserError(f"cannot serve on udp {args.host}:{args.port}: {exc.strerror or exc}") from None
