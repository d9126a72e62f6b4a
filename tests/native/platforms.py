"""The native FMUs' binaries of other platforms: which is which, and running them under a cross-compiled host.

* ``binaries(fmu)``: every shared library under ``binaries/`` of an FMU, classified from its own header
  (ELF machine, PE machine, Mach-O CPU type; each slice of a universal Mach-O file):
  ``{(format, cpu): (path in the zip, bytes)}``.
* ``macho_exports(data)``: the external symbols a Mach-O library defines (LC_SYMTAB), for the Darwin binaries,
  which are only checked here (there is no macOS to run them on).
* ``SystemHost``: tests/native/fmi2_system_host.c (a Jacobi loop over the three FMUs, in C) cross-compiled with
  Zig's C compiler for a target and run on the FMUs' binaries of that target: natively on x86_64 Linux, under
  ``qemu-aarch64 -L /usr/aarch64-linux-gnu`` (Debian's qemu-user and libc6-arm64-cross) for aarch64 Linux, under
  Debian's ``wine64`` loader (in wine's library folder, not on PATH) for x86_64 Windows.  Its output is every
  row t_0 .. t_N of the paper scenario as raw doubles: comparing platforms compares bits.
"""

import os
import shutil
import struct
import subprocess
import sys
import zipfile
from dataclasses import dataclass
from pathlib import Path, PureWindowsPath

import numpy as np

from tests.native.hostrun import clean_env, run_host
from tests.optional import unavailable

__all__ = ["binaries", "macho_exports", "SystemHost", "TARGETS", "zig_cc", "system_plan"]

HERE = Path(__file__).parent
ELF_MACHINES = {62: "x86_64", 183: "aarch64"}
PE_MACHINES = {0x8664: "x86_64", 0xAA64: "aarch64"}
MACHO_CPUS = {0x01000007: "x86_64", 0x0100000C: "aarch64"}

# Zig target -> (the binary's (format, cpu), the runner's description)
TARGETS = {
    "x86_64-linux-gnu.2.17": ("ELF", "x86_64"),
    "aarch64-linux-gnu.2.17": ("ELF", "aarch64"),
    "x86_64-windows-gnu": ("PE", "x86_64"),
}


def classify(data):
    """(format, cpu) of a shared library's bytes, or None for anything else."""
    if data[:4] == b"\x7fELF" and len(data) > 20:
        return "ELF", ELF_MACHINES.get(struct.unpack_from("<H", data, 18)[0], "other")
    if data[:2] == b"MZ" and len(data) > 0x40:
        pe = struct.unpack_from("<I", data, 0x3C)[0]
        if data[pe:pe + 4] == b"PE\0\0":
            return "PE", PE_MACHINES.get(struct.unpack_from("<H", data, pe + 4)[0], "other")
    if data[:4] == b"\xcf\xfa\xed\xfe":  # MH_MAGIC_64, little-endian
        return "Mach-O", MACHO_CPUS.get(struct.unpack_from("<I", data, 4)[0], "other")
    return None


def binaries(fmu):
    """``{(format, cpu): (name in the zip, bytes)}`` of the shared libraries under the FMU's ``binaries/``."""
    found = {}
    with zipfile.ZipFile(fmu) as z:
        for name in z.namelist():
            if name.startswith("binaries/") and not name.endswith("/"):
                data = z.read(name)
                for piece in _fat_slices(data) or [data]:
                    kind = classify(piece)
                    if kind is not None:
                        found[kind] = (name, piece)
    return found


def _fat_slices(data):
    """The thin Mach-O files of a universal ("fat") Mach-O file (FMI 2.0's darwin64: x86_64 and arm64 in one), or
    [] for any other file."""
    if data[:4] != b"\xca\xfe\xba\xbe":
        return []
    (count,) = struct.unpack_from(">I", data, 4)
    slices = []
    for i in range(count):
        _cpu, _sub, offset, size, _align = struct.unpack_from(">iIIII", data, 8 + 20 * i)
        slices.append(data[offset:offset + size])
    return slices


def macho_exports(data):
    """The names of the external symbols a 64-bit little-endian Mach-O file defines (N_EXT, N_SECT), without
    the leading underscore of C names."""
    ncmds = struct.unpack_from("<I", data, 16)[0]
    offset = 32  # mach_header_64
    names = []
    for _ in range(ncmds):
        cmd, size = struct.unpack_from("<II", data, offset)
        if cmd == 0x2:  # LC_SYMTAB
            symoff, nsyms, stroff, _strsize = struct.unpack_from("<IIII", data, offset + 8)
            for i in range(nsyms):
                strx, n_type, _sect, _desc, _value = struct.unpack_from("<IBBHQ", data, symoff + 16 * i)
                if n_type & 0x01 and (n_type & 0x0E) == 0x0E:  # N_EXT, N_SECT: defined here and exported
                    end = data.index(b"\0", stroff + strx)
                    name = data[stroff + strx:end].decode()
                    names.append(name[1:] if name.startswith("_") else name)
        offset += size
    return names


def zig_cc():
    """Zig's C compiler (the ``ziglang`` package), or a skip/failure naming it."""
    import importlib.util

    if importlib.util.find_spec("ziglang") is None:
        unavailable("Zig's C compiler is not installed (pip install ziglang: the project's 'native' extra)")
    return [sys.executable, "-m", "ziglang", "cc"]


def _fmi_include():
    import fmpy

    return Path(fmpy.__file__).parent / "c-code"


def wine64():
    """Debian's wine64 loader (/usr/lib/wine/wine64; wine64 on PATH elsewhere), or a skip/failure naming it."""
    for path in ("/usr/lib/wine/wine64", shutil.which("wine64") or ""):
        if path and os.access(path, os.X_OK):
            return path
    unavailable("no wine64 loader (Debian: apt-get install --no-install-recommends wine64; it installs "
                "/usr/lib/wine/wine64)")


def qemu_aarch64():
    """qemu-aarch64 and the aarch64 glibc for it, or a skip/failure naming the Debian packages."""
    qemu = shutil.which("qemu-aarch64")
    if qemu is None:
        unavailable("no qemu-aarch64 (Debian: apt-get install --no-install-recommends qemu-user)")
    if not Path("/usr/aarch64-linux-gnu/lib/ld-linux-aarch64.so.1").exists():
        unavailable("no aarch64 glibc at /usr/aarch64-linux-gnu (Debian: apt-get install libc6-arm64-cross)")
    return qemu


@dataclass
class SystemHost:
    """fmi2_system_host built for ``target`` into ``folder``; ``wineprefix``: where wine keeps its state."""

    target: str
    folder: Path
    wineprefix: Path | None = None

    @property
    def windows(self):
        return "windows" in self.target

    @property
    def exe(self):
        return self.folder / ("fmi2_system_host.exe" if self.windows else "fmi2_system_host")

    def build(self):
        self.folder.mkdir(parents=True, exist_ok=True)
        cmd = [*zig_cc(), "-target", self.target, "-std=c99", "-O2", "-Wall", "-Werror", f"-I{_fmi_include()}",
               "-o", str(self.exe), str(HERE / "fmi2_system_host.c")]
        if not self.windows:
            cmd.append("-ldl")
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, f"building the host for {self.target} failed:\n{proc.stderr[-3000:]}"
        return self

    def command(self):
        """The command prefix that runs the host on this machine, and its environment."""
        if self.target.startswith("aarch64-linux"):
            return [qemu_aarch64(), "-L", "/usr/aarch64-linux-gnu", self.exe], clean_env()
        if self.windows:
            assert self.wineprefix is not None
            return [wine64(), self.exe], clean_env(WINEPREFIX=str(self.wineprefix), WINEDEBUG="-all",
                                                   HOME=str(self.wineprefix.parent))
        return [self.exe], clean_env()

    def path(self, path):
        """``path`` as the host sees it (wine maps the Unix root to drive Z:)."""
        return str(PureWindowsPath("Z:" + str(Path(path).resolve()).replace("/", "\\"))) if self.windows \
            else str(Path(path).resolve())

    def uri(self, path):
        """``path`` as a file URI as the host sees it."""
        return "file:///" + self.path(path).replace("\\", "/") if self.windows else Path(path).resolve().as_uri()

    def run(self, fmus, work, steps, h):
        """The paper scenario over ``steps`` macro steps of ``h`` [s] with each FMU's binary of this target:
        (names of the columns, rows t_0 .. t_N as float64)."""
        work = Path(work)
        work.mkdir(parents=True, exist_ok=True)
        plan, names = system_plan(fmus, work, self, steps, h)
        plan_path, out = work / "plan.txt", work / "rows.f64"
        plan_path.write_text(plan)
        prefix, env = self.command()
        expected = (steps + 1) * len(names) * 8

        def complete():
            return out.exists() and out.stat().st_size == expected

        run = run_host([*prefix, self.path(plan_path), self.path(out)], [out], complete, cwd=work, env=env,
                       timeout=1200)
        assert run.returncode == 0 and complete(), (self.target, run.returncode, run.stderr[-3000:])
        return names, np.fromfile(out, dtype="<f8").reshape(steps + 1, len(names))


def system_plan(fmus, work, host, steps, h):
    """fmi2_system_host's PLAN for ssp/comanip.ssd's components and connections, each FMU extracted into
    ``work`` and its binary for ``host.target`` named: (plan text, the output columns' names)."""
    from comanip.orchestrator import SSP_DIR
    from comanip.orchestrator.system.ssd import read_ssd
    from fmpy import read_model_description

    want = TARGETS[host.target]
    system = read_ssd(SSP_DIR / "comanip.ssd")
    lines = [f"step {h!r}", f"steps {steps}"]
    outputs, vrs, names = {}, {}, ["time"]
    for name, comp in system.components.items():
        fmu = fmus[Path(comp.source).stem]
        folder = work / name
        with zipfile.ZipFile(fmu) as z:
            z.extractall(folder)
        found = binaries(fmu)
        if want not in found:
            raise AssertionError(f"{Path(fmu).name} has no {want[0]} {want[1]} binary: {sorted(found)}")
        md = read_model_description(str(fmu))
        vrs[name] = {v.name: v.valueReference for v in md.modelVariables}
        outputs[name] = [v.name for v in md.modelVariables if v.causality == "output"]
        names += [f"{name}.{o}" for o in outputs[name]]
        lines.append(" ".join(["fmu", name, host.path(folder / found[want][0]), host.uri(folder / "resources"),
                               md.guid, str(len(outputs[name]))] + [str(vrs[name][o]) for o in outputs[name]]))
    index = {name: i for i, name in enumerate(system.components)}
    for c in system.connections:
        lines.append(f"connect {index[c.start_element]} {outputs[c.start_element].index(c.start_connector)} "
                     f"{index[c.end_element]} {vrs[c.end_element][c.end_connector]}")
    return "\n".join(lines) + "\n", names
