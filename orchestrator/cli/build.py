"""comanip build: build the FMUs from comanip's FMU sources with pythonfmu (only what changed).

  comanip build                 into the FMU cache folder: $COMANIP_FMU_DIR, else ~/.cache/comanip/fmus
  comanip build --out DIR --force
  comanip build --fmi 3         the FMI 3.0 co-simulation FMUs, into the fmi3 folder of the same place
  comanip build --native [--fmi 3]   the native twins (C99), into the native folder of the same place

Writes ComanipPlant.fmu, ComanipHuman.fmu, ComanipController.fmu and the HIL bridge
ComanipBridge.fmu (FMI 2.0, pythonfmu); with --fmi 3 ComanipPlant, ComanipHuman and
ComanipController as FMI 3.0 co-simulation FMUs (pythonfmu3), from the same model code,
into <folder>/fmi3/.  An FMU whose sources have not changed is kept (a content hash is stored
inside it).  `comanip run` builds what it needs by itself (an SSD names the FMI 3.0 ones
as resources/fmi3/<name>.fmu).

With --native: the native twins of ComanipPlant, ComanipHuman and ComanipController
(docs/native-twins.md): the same models in C99, with their C sources and binaries for
x86_64/aarch64 Linux, x86_64 Windows and x86_64/aarch64 macOS (Zig's C compiler: pip install
ziglang; without it only this machine's platform, with its cc), into <folder>/native/ (FMI 3.0:
<folder>/native/fmi3/; with --out, into DIR and DIR/fmi3).  One line per FMU, then one per
platform built or skipped (and why).  An SSD names them as resources/native/<name>.fmu.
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
    p.add_argument("--fmi", type=int, choices=(2, 3), default=2,
                   help="FMI version: 2 (default; all four FMUs) or 3 (FMI 3.0 co-simulation: plant, human, "
                        "controller, into the fmi3 folder)")
    p.add_argument("--native", action="store_true",
                   help="the native twins (C99: plant, human, controller) with binaries for every platform, into "
                        "the native folder (docs/native-twins.md)")
    from ..cross_check import add_arguments as add_cross_check_arguments

    add_cross_check_arguments(p)  # --cross-check DIR (orchestrator/cross_check.py)
    p.set_defaults(func=run)


def run(args):
    from ..fmu_build import DEFAULT_FMU_DIR, FMI3_MODELS, FMU_SPECS, BuildError, build_fmu, check_kind, fmi_dir

    if getattr(args, "cross_check", None) is not None:  # --native --cross-check DIR (orchestrator/cross_check.py)
        from ..cross_check import check_arguments

        check_arguments(args)
    out = args.out or DEFAULT_FMU_DIR
    if Path(out).exists() and not Path(out).is_dir():
        raise UserError(f"--out {out}: is a file, not a folder")
    fmi = getattr(args, "fmi", 2)
    if getattr(args, "native", False):
        status = run_native(args.out, fmi, args.force)
        if status == 0 and getattr(args, "cross_check", None) is not None:
            from ..cross_check import run_from_cli

            return run_from_cli(args)
        return status
    names = list(FMU_SPECS) if fmi == 2 else list(FMI3_MODELS)
    check_kind(fmi_dir(out, fmi), names, native=False, option="--out")
    for name in names:
        spec = FMU_SPECS[name]
        busy(f"building {name} (FMI {fmi}.0) ..." if fmi != 2 else f"building {name} ...")
        try:
            path, rebuilt = build_fmu(spec, fmi_dir(out, fmi), force=args.force, fmi=fmi)
        except BuildError as exc:
            raise UserError(str(exc)) from None
        except OSError as exc:
            raise UserError(f"--out {out}: cannot write {name}.fmu: {exc.strerror or exc}") from None
        print(f"{'built   ' if rebuilt else 'current '} {path}")
    return 0


def run_native(out, fmi, force):
    """comanip build --native: the native twins into ``out`` (default <FMU folder>/native; FMI 3.0: its fmi3)."""
    from ..fmu_build import BuildError, check_kind
    from ..native_build import NATIVE_MODELS, PLATFORMS, build_native_fmu, build_report, native_dir

    folder = native_dir(out, fmi)
    check_kind(folder, NATIVE_MODELS, native=True, option="--out")
    for name in NATIVE_MODELS:
        busy(f"building the native {name} (FMI {fmi}.0) ...")
        try:
            path, rebuilt = build_native_fmu(name, folder, fmi=fmi, force=force)
        except BuildError as exc:
            raise UserError(str(exc)) from None
        except OSError as exc:
            raise UserError(f"--out {out}: cannot write {name}.fmu: {exc.strerror or exc}") from None
        print(f"{'built   ' if rebuilt else 'current '} {path}")
        report = build_report(path)
        built, skipped = report.get("platforms", {}), report.get("skipped", {})
        for platform in PLATFORMS:  # in PLATFORMS' order
            if platform in built:
                print(f"  {platform:<15} {built[platform]}")
            elif platform in skipped:
                print(f"  {platform:<15} skipped: {skipped[platform]}")
    return 0
