"""comanip ssp: SSP 1.0 archives of the system.

  comanip ssp pack [--out comanip.ssp] [--ssd FILE] [--native]
                                                      the system, its FMUs and parameter sets in one archive
  comanip ssp validate FILE                           an .ssp or .ssd against the SSP 1.0 XSDs and our rules
  comanip ssp unpack FILE FOLDER                      extract an archive safely into a new or empty folder
  comanip ssp repack FOLDER --out FILE                zip an unpacked (edited) archive folder back

Archives from elsewhere are opened defensively (no paths outside the folder, no links, size
and depth limits, no XML entities).  `comanip run --ssp FILE` runs an archive.
"""

from pathlib import Path

from .errors import HelpFormatter, UserError, busy

__all__ = ["add_parser"]


def add_parser(sub, name, help_text):
    p = sub.add_parser(name, help=help_text, description=__doc__, formatter_class=HelpFormatter)
    ssp = p.add_subparsers(dest="ssp_command", metavar="SUBCOMMAND")
    pk = ssp.add_parser("pack", help="write an .ssp archive of the system (SSD + FMUs + parameter sets)",
                        description="Write an .ssp archive: SystemStructure.ssd at its root, the FMUs (built if "
                                    "needed) and every parameter set beside the SSD under resources/; then "
                                    "validate it.",)
    pk.add_argument("--out", type=Path, default=Path("comanip.ssp"), metavar="FILE",
                    help="the archive to write (default: %(default)s)")
    pk.add_argument("--ssd", type=Path, default=None, metavar="FILE",
                    help="the system description to pack (default: ssp/comanip.ssd)")
    pk.add_argument("--native", action="store_true",
                    help="pack the native C twins of comanip's FMUs (docs/native-twins.md) instead of the pythonfmu "
                         "ones (the HIL bridge has none)")
    pk.set_defaults(func=run_pack)
    va = ssp.add_parser("validate", help="check an .ssp or .ssd against the SSP 1.0 XSDs and semantic rules",
                        description="Check an .ssp archive or .ssd file: the SSP 1.0 XSDs shipped with fmpy, then "
                                    "comanip's rules (components' FMUs present and readable, connectors and "
                                    "connections matching the FMUs' variables, parameter bindings). Prints every "
                                    "problem; exit status 0 valid, 1 problems.")
    va.add_argument("file", type=Path, metavar="FILE", help="the .ssp archive or .ssd file to check")
    va.set_defaults(func=run_validate)
    up = ssp.add_parser("unpack", help="extract an .ssp archive safely into a folder",
                        description="Extract an .ssp archive into FOLDER (created; if it exists it must be an "
                                    "empty folder). Entries that would land outside it, links, devices and "
                                    "oversized entries are refused.")
    up.add_argument("file", type=Path, metavar="FILE", help="the .ssp archive")
    up.add_argument("folder", type=Path, metavar="FOLDER", help="where to extract it (new, or an empty folder)")
    up.set_defaults(func=run_unpack)
    rp = ssp.add_parser("repack", help="zip an unpacked archive folder back into an .ssp",
                        description="Zip FOLDER (an unpacked archive, its SSD at the root) into an .ssp archive.")
    rp.add_argument("folder", type=Path, metavar="FOLDER", help="the unpacked archive folder")
    rp.add_argument("--out", type=Path, required=True, metavar="FILE", help="the archive to write")
    rp.set_defaults(func=run_repack)
    p.set_defaults(func=lambda args: p.print_help() or 2)
    return p


def _cannot(what, path, exc):
    return UserError(f"{path}: cannot {what}: {exc.strerror or exc}")


def run_pack(args):
    from .. import SSP_DIR
    from ..fmu_build import BuildError
    from ..native_build import native_fmus_for
    from ..system.archive import check_output_file, pack, validate
    from ..system.ssd import SSPError

    check_output_file(args.out, "--out")
    busy(f"packing {args.out} (the FMUs are built first if they are missing or stale) ...")
    try:
        ssd = args.ssd or SSP_DIR / "comanip.ssd"
        out = pack(args.out, ssd=ssd, fmu_paths=native_fmus_for(ssd) if args.native else None)
    except (SSPError, BuildError) as exc:
        raise UserError(str(exc)) from None
    except OSError as exc:
        raise _cannot("write the archive", args.out, exc) from None
    problems = validate(out)
    print(f"wrote {out} ({out.stat().st_size} bytes); validation: {'ok' if not problems else problems}")
    return 0 if not problems else 1


def run_validate(args):
    from ..system.archive import validate
    from ..system.names import escaped
    from ..system.ssd import SSPError

    try:
        problems = validate(args.file)
    except SSPError as exc:  # nothing to validate: missing, a FIFO, a device, a folder
        raise UserError(str(exc)) from None
    for p in problems:
        print(escaped(p))  # a name with a bidirectional override or a control shows as \uXXXX, as in the file
    print(escaped(f"{args.file}: {'valid' if not problems else f'{len(problems)} problem(s)'}"))
    return 0 if not problems else 1


def _as_user_error(action, what, path):
    from ..system.ssd import SSPError

    try:
        print(action())
    except SSPError as exc:
        raise UserError(str(exc)) from None
    except OSError as exc:
        raise _cannot(what, path, exc) from None
    return 0


def run_unpack(args):
    from ..system.archive import check_unpack_target, unpack

    folder = check_unpack_target(args.file, args.folder)
    return _as_user_error(lambda: unpack(args.file, args.folder), "unpack there", folder)


def run_repack(args):
    from ..system.archive import check_output_file, repack

    check_output_file(args.out, "--out")
    return _as_user_error(lambda: repack(args.folder, args.out), "write the archive", args.out)

