"""What a shared library says about itself, read from its bytes: ELF (through binutils' readelf), PE32+ and Mach-O
(parsed here, no tool needed).  For the native twins' binaries (tests/test_native_build.py).

* ELF: the header's class and machine; readelf's dynamic symbols, NEEDED entries and symbol versions.
* PE32+: the COFF header's machine and DLL flag, the export directory's names, the import directory's DLLs.
* Mach-O: the universal (fat) header's slices; per thin slice its cpu type, file type and the symbols of its
  export trie (LC_DYLD_INFO_ONLY or LC_DYLD_EXPORTS_TRIE): what dyld resolves, not only what the symbol table
  lists.
"""

import re
import shutil
import struct
import subprocess

from tests.optional import unavailable

__all__ = ["ELF_MACHINES", "elf_header", "elf_dynamic", "pe_header", "pe_exports", "pe_imports", "macho_slices",
           "macho_header", "macho_exports", "MACHO_CPU"]

ELF_MACHINES = {62: "x86_64", 183: "aarch64"}  # e_machine: EM_X86_64, EM_AARCH64
MACHO_CPU = {0x01000007: "x86_64", 0x0100000C: "arm64"}  # CPU_TYPE_X86_64, CPU_TYPE_ARM64


# ------------------------------------------------------------------ ELF

def elf_header(data):
    """(64-bit, little-endian, machine name, e_type) of an ELF file's bytes; None if not ELF."""
    if data[:4] != b"\x7fELF":
        return None
    e_type, e_machine = struct.unpack_from("<HH", data, 16)
    return data[4] == 2, data[5] == 1, ELF_MACHINES.get(e_machine, str(e_machine)), e_type


def _readelf(*args):
    tool = shutil.which("readelf")
    if tool is None:
        unavailable("no readelf on PATH (Debian: binutils)")
    proc = subprocess.run([tool, "-W", *args], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def elf_dynamic(path):
    """{"exported": defined global/weak dynamic symbols, "needed": NEEDED entries, "versions": GLIBC_x.y needed}."""
    symbols = _readelf("--dyn-syms", str(path))
    exported = set()
    for line in symbols.splitlines():
        # Num: Value Size Type Bind Vis Ndx Name
        parts = line.split()
        if len(parts) >= 8 and parts[0].endswith(":") and parts[4] in ("GLOBAL", "WEAK") and parts[6] != "UND":
            exported.add(parts[7].split("@")[0])
    needed = re.findall(r"\(NEEDED\)\s+Shared library: \[([^\]]+)\]", _readelf("-d", str(path)))
    versions = set(re.findall(r"GLIBC_[0-9.]+", _readelf("-V", str(path))))
    return {"exported": exported, "needed": needed, "versions": versions}


def glibc_version(name):
    """(2, 17) of "GLIBC_2.17"."""
    return tuple(int(x) for x in name.split("_", 1)[1].split("."))


# ------------------------------------------------------------------ PE32+

def _pe(data):
    if data[:2] != b"MZ":
        return None
    pe = struct.unpack_from("<I", data, 0x3C)[0]
    if data[pe:pe + 4] != b"PE\0\0":
        return None
    machine, n_sections = struct.unpack_from("<HH", data, pe + 4)
    size_optional, characteristics = struct.unpack_from("<HH", data, pe + 20)
    optional = pe + 24
    magic = struct.unpack_from("<H", data, optional)[0]
    sections = []
    for i in range(n_sections):
        at = optional + size_optional + 40 * i
        vsize, vaddr, raw_size, raw_ptr = struct.unpack_from("<IIII", data, at + 8)
        sections.append((vaddr, max(vsize, raw_size), raw_ptr))
    return {"machine": machine, "characteristics": characteristics, "magic": magic, "optional": optional,
            "sections": sections}


def pe_header(data):
    """(PE32+, machine is x86-64, is a DLL) of a PE file's bytes; None if not PE."""
    pe = _pe(data)
    if pe is None:
        return None
    return pe["magic"] == 0x20B, pe["machine"] == 0x8664, bool(pe["characteristics"] & 0x2000)


def _rva(pe, rva):
    for vaddr, size, raw_ptr in pe["sections"]:
        if vaddr <= rva < vaddr + size:
            return raw_ptr + rva - vaddr
    raise ValueError(f"RVA {rva:#x} is in no section")


def _cstring(data, offset):
    return data[offset:data.index(b"\0", offset)].decode()


def _directory(pe, data, index):
    """(RVA, size) of data directory ``index`` of a PE32+ optional header (they start at byte 112)."""
    return struct.unpack_from("<II", data, pe["optional"] + 112 + 8 * index)


def pe_exports(data):
    """The names in a PE32+ DLL's export directory (what GetProcAddress finds by name)."""
    pe = _pe(data)
    rva, size = _directory(pe, data, 0)
    if size == 0:
        return set()
    at = _rva(pe, rva)
    n_names, _, names_rva = struct.unpack_from("<III", data, at + 24)
    names = _rva(pe, names_rva)
    return {_cstring(data, _rva(pe, struct.unpack_from("<I", data, names + 4 * i)[0])) for i in range(n_names)}


def pe_imports(data):
    """The DLLs a PE32+ file imports from (its import directory)."""
    pe = _pe(data)
    rva, size = _directory(pe, data, 1)
    out, at = [], _rva(pe, rva) if size else None
    while at is not None:
        name_rva = struct.unpack_from("<I", data, at + 12)[0]
        if name_rva == 0:
            break
        out.append(_cstring(data, _rva(pe, name_rva)))
        at += 20
    return out


# ------------------------------------------------------------------ Mach-O

_FAT_MAGIC, _MH_MAGIC_64 = 0xCAFEBABE, 0xFEEDFACF
_LC_DYLD_INFO, _LC_DYLD_INFO_ONLY, _LC_DYLD_EXPORTS_TRIE = 0x22, 0x80000022, 0x80000033


def macho_slices(data):
    """[(cpu name, bytes of the thin Mach-O)] of a universal file, or [(cpu, data)] of a thin one; [] if neither."""
    if struct.unpack_from(">I", data)[0] == _FAT_MAGIC:
        n = struct.unpack_from(">I", data, 4)[0]
        out = []
        for i in range(n):
            cputype, _, offset, size, _ = struct.unpack_from(">iIIII", data, 8 + 20 * i)
            out.append((MACHO_CPU.get(cputype, hex(cputype)), data[offset:offset + size]))
        return out
    header = macho_header(data)
    return [(header[0], data)] if header else []


def macho_header(data):
    """(cpu name, file type) of a thin 64-bit Mach-O (file type 6: MH_DYLIB); None if not one."""
    magic, cputype, _, filetype = struct.unpack_from("<IiII", data)
    if magic != _MH_MAGIC_64:
        return None
    return MACHO_CPU.get(cputype, hex(cputype)), filetype


def _uleb(data, at):
    value = shift = 0
    while True:
        byte = data[at]
        at += 1
        value |= (byte & 0x7F) << shift
        shift += 7
        if byte < 0x80:
            return value, at


def macho_exports(data):
    """The symbols of a thin Mach-O's export trie ("_fmi2GetVersion": C names with their leading underscore)."""
    n_commands = struct.unpack_from("<I", data, 16)[0]
    at, trie = 32, None
    for _ in range(n_commands):
        command, size = struct.unpack_from("<II", data, at)
        if command in (_LC_DYLD_INFO, _LC_DYLD_INFO_ONLY):
            trie = struct.unpack_from("<II", data, at + 40)  # export_off, export_size
        elif command == _LC_DYLD_EXPORTS_TRIE:
            trie = struct.unpack_from("<II", data, at + 8)  # dataoff, datasize
        at += size
    if trie is None or trie[1] == 0:
        return set()
    blob = data[trie[0]:trie[0] + trie[1]]
    out, todo = set(), [(0, "")]
    while todo:
        node, prefix = todo.pop()
        terminal, at = _uleb(blob, node)
        if terminal:
            out.add(prefix)
        at += terminal  # the terminal's flags and address, not needed here
        count, at = blob[at], at + 1
        for _ in range(count):  # each edge: its label (a C string), then the child node's offset
            end = blob.index(b"\0", at)
            edge = blob[at:end].decode()
            child, at = _uleb(blob, end + 1)
            todo.append((child, prefix + edge))
    return out
