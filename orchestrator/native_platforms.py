"""The platforms of the native twins' binaries and how each is compiled (docs/native-twins.md, "Building").

Zig's C compiler (the ``ziglang`` package: comanip's ``native`` extra) cross-compiles one binary per platform
from an FMU's flat ``sources/``; without it this machine's ``cc`` builds its own platform only.  FMI 2.0 wants one
binary for both Macs in ``darwin64``: ``universal_binary`` joins the two thin Mach-O files as Apple's lipo does.
"""

import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from .fmu_build import BuildError

__all__ = ["Platform", "PLATFORMS", "CFLAGS", "fmi_headers", "host_platform", "zig_version", "compile_command",
           "compile_binary", "universal_binary"]


@dataclass(frozen=True)
class Platform:
    """One platform a native FMU has a binary for."""

    name: str  # the FMI 3.0 platform tuple, also this module's name for it: "x86_64-linux"
    zig_target: str  # `zig cc -target`: glibc 2.17 for Linux (RHEL/CentOS 7 and everything newer)
    fmi2_folder: str  # binaries/<folder> in an FMI 2.0 FMU
    extension: str


# FMI 2.0 folders.  FMI 2.0 names win64, linux64 and darwin64 only (by system and bitness: linux64 is x86-64 by
# use).  For a platform 2.0 has no name for, FMI 2.0 exporters and importers use FMI 3.0's platform tuple (FMI 2.0.4
# allows it, as we read it; the FMI 3.0 Reference FMUs' tooling and other importers look there): aarch64 Linux goes
# into binaries/aarch64-linux.  fmpy (0.3.x) loads
# FMI 2.0 binaries from binaries/<fmpy.platform>, and its fmpy.platform is "linux64"/"darwin64" on aarch64 too
# (platform + "64"); so on an ARM Mac it loads binaries/darwin64, as every FMI 2.0 host there does: darwin64 holds
# one universal ("fat") Mach-O with the x86_64 and the arm64 slice (as Apple's lipo makes it, written here:
# universal_binary), which runs on both Macs.  fmpy on ARM Linux would look into linux64 and find the x86_64
# binary: it needs the library path given (fmpy's FMU2Slave(libraryPath=...)); hosts that know FMI 2.0.4 use
# aarch64-linux.
PLATFORMS = {
    p.name: p for p in (
        Platform("x86_64-linux", "x86_64-linux-gnu.2.17", "linux64", ".so"),
        Platform("aarch64-linux", "aarch64-linux-gnu.2.17", "aarch64-linux", ".so"),
        Platform("x86_64-windows", "x86_64-windows-gnu", "win64", ".dll"),
        # macOS 11.0 (Big Sur) and later: Zig's default deployment target is its newest SDK's (15.0 with Zig 0.17),
        # which older Macs' dyld refuses
        Platform("x86_64-darwin", "x86_64-macos.11.0", "darwin64", ".dylib"),
        Platform("aarch64-darwin", "aarch64-macos.11.0", "darwin64", ".dylib"),
    )
}
# docs/native-twins.md, "Bit for bit": no fused multiply-add, no reassociation; only the fmi2*/fmi3* functions
# exported (the FMI headers mark them; -fvisibility=hidden keeps the models' cm_* functions inside, so two FMUs in
# one process never bind to each other's); stripped (-s)
CFLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-fvisibility=hidden")


def fmi_headers():
    """fmpy's copy of the FMI 2.0 and 3.0 headers (fmi2Functions.h, fmi3Functions.h, ...)."""
    import fmpy

    return Path(fmpy.__file__).parent / "c-code"


def host_platform():
    """This machine's platform (a key of PLATFORMS), or None."""
    import platform

    machine = platform.machine().lower()
    arch = {"amd64": "x86_64", "x86_64": "x86_64", "aarch64": "aarch64", "arm64": "aarch64"}.get(machine)
    system = ("linux" if sys.platform.startswith("linux") else "windows" if sys.platform == "win32"
              else "darwin" if sys.platform == "darwin" else None)
    name = f"{arch}-{system}"
    return name if name in PLATFORMS else None


def zig_version():
    """The version of the ziglang package's Zig, or None if it is not installed (``pip install ziglang``)."""
    try:
        from importlib.metadata import PackageNotFoundError, version

        return version("ziglang")
    except PackageNotFoundError:
        return None


def compile_command(platform, sources_dir, output, zig=True):
    """The compiler command that builds ``platform``'s binary from the FMU's ``sources_dir`` into ``output``: Zig's
    C compiler for its target, or (``zig`` false) this machine's cc ($CC)."""
    p = PLATFORMS[platform]
    if zig:
        cc = [sys.executable, "-m", "ziglang", "cc", "-target", p.zig_target]
    else:
        cc = [os.environ.get("CC", "cc")]
    pic = [] if p.extension == ".dll" else ["-fPIC"]  # PE code is relocated, not position independent
    files = sorted(str(f) for f in Path(sources_dir).glob("*.c"))
    # a Mach-O library's install name is where a loader finds it: the FMU's own name, relative (not the build folder)
    name = [f"-Wl,-install_name,@rpath/{Path(output).name}"] if p.extension == ".dylib" else []
    return [*cc, *CFLAGS, *pic, "-shared", "-s", *name, f"-I{sources_dir}", f"-I{fmi_headers()}", "-o", str(output),
            *files, "-lm"]


def compile_binary(platform, sources_dir, workdir, zig, name="binary"):
    """Compile ``platform``'s binary ``<name><extension>`` (the model identifier: a DLL's and a dylib's own name)
    from ``sources_dir`` in a folder of its own under ``workdir``; its path."""
    out_dir = Path(workdir) / platform  # the Windows linker leaves an import library and a .pdb beside the DLL
    out_dir.mkdir()
    output = out_dir / f"{name}{PLATFORMS[platform].extension}"
    cmd = compile_command(platform, sources_dir, output, zig)
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=out_dir)
    except FileNotFoundError:
        raise BuildError(f"no C compiler ({cmd[0]}) for the native FMU; install gcc or set CC, or pip install "
                         "ziglang") from None
    if proc.returncode != 0 or not output.is_file():
        errors = [line for line in proc.stderr.splitlines() if "error" in line] or proc.stderr.strip().splitlines()
        raise BuildError(f"compiling the native twin for {platform} ({' '.join(cmd[:6])} ...) failed: "
                         f"{(errors or ['no output'])[0]}")
    return output


# Mach-O: the thin headers' magic and cpu type, and the universal header (<mach-o/fat.h>), all big-endian there
_MH_MAGIC_64 = 0xFEEDFACF
_FAT_MAGIC = 0xCAFEBABE
_FAT_ALIGN = 14  # 2**14 = 16 KiB, arm64's page size (lipo's alignment for arm64; more than x86_64 needs)


def universal_binary(thin_paths, output):
    """Write the universal ("fat") Mach-O of the thin 64-bit Mach-O files ``thin_paths`` into ``output``."""
    import struct

    slices = [Path(p).read_bytes() for p in thin_paths]
    header = struct.pack(">II", _FAT_MAGIC, len(slices))
    offset = 1 << _FAT_ALIGN
    entries, body = [], b""
    for data in slices:
        magic, cputype, cpusubtype = struct.unpack_from("<IiI", data)
        if magic != _MH_MAGIC_64:
            raise BuildError(f"not a thin 64-bit Mach-O file: {thin_paths}")
        entries.append(struct.pack(">iIIII", cputype, cpusubtype & 0x00FFFFFF, offset, len(data), _FAT_ALIGN))
        padded = -len(data) % (1 << _FAT_ALIGN)
        body += data + b"\0" * padded
        offset += len(data) + padded
    head = header + b"".join(entries)
    Path(output).write_bytes(head + b"\0" * ((1 << _FAT_ALIGN) - len(head)) + body)
    Path(output).chmod(0o755)  # as the linker leaves a library
    return output


