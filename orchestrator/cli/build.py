"""comanip build: build the FMUs from comanip's FMU sources with pythonfmu (only what changed).

  comanip build                 into the FMU cache folder: $COMANIP_FMU_DIR, else ~/.cache/comanip/fmus
  comanip build --out DIR --force

Writes ComanipPlant.fmu, ComanipHuman.fmu, ComanipController.fmu and the HIL bridge
ComanipBridge.fmu; an FMU whose sources have not changed is kept (a content hash is stored
inside it).  `comanip run` builds what it needs by itself.
"""

from pathlib import Path

from .errors import HelpFormatter, UserError, busy

__all__ = ["add_parser"]


def add_parser(sub, name, help_text):
    p = sub.add_parser(name, help=help_text, description=__doc__, formatter_class=HelpFormatter)
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="output folder (default: $COMANIP_FMU_DIR, else $XDG_CACHE_HOME/comanip/fmus, "
                        "~/.cache/comanip/fmus)")
    p.add_argument("--force", action="store_true", help="rebuild even if up to date")
    p.set_defaults(func=run)


def run(args):
    from ..fmu_build import DEFAULT_FMU_DIR, FMU_SPECS, BuildError, build_fmu

    out = args.out or DEFAULT_FMU_DIR
    if Path(out).exists() and not Path(out).is_dir():
        raise UserError(f"--out {out}: is a file, not a folder")
    for name, spec in FMU_SPECS.items():
        busy(f"building {name} ...")
        try:
            path, rebuilt = build_fmu(spec, out, force=args.force)
        except BuildError as exc:
            raise UserError(str(exc)) from None
        except OSError as exc:
            raise UserError(f"--out {out}: cannot write {name}.fmu: {exc.strerror or exc}") from None
        print(f"{'built   ' if rebuilt else 'current '} {path}")
    return 0
