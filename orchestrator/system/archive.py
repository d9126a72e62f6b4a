"""SSP archives (.ssp): pack, unpack and open safely; validate any .ssp or .ssd.

An archive holds ``SystemStructure.ssd`` at its root and the FMUs and parameter
sets under ``resources/``.  Archives from elsewhere are read defensively: only a
regular file is opened; entries that would land outside the extraction folder,
absolute paths, links, device files, too many, too large or too deeply nested
entries are refused with a message naming the entry; XML with DTDs or entities
is refused (xmlsafe).  An archive is self-contained: every FMU and parameter set
its SSD names must lie inside it (no ``../``, no fallback to the repository's
FMUs).  Only a temporary folder is written, and it is removed afterwards.
Packing a folder (``repack``) takes its regular files only: a symbolic link, a
FIFO or a device in it is refused, and so is an output inside it.
"""

import contextlib
import os
import shutil
import stat
import struct
import tempfile
import zipfile
import zlib
from pathlib import Path, PurePosixPath

from .. import SSP_DIR, files
from ..files import write_atomic
from .names import escaped, normalisation_note, quoted
from .parameters import check_types
from .rules import arrow, connection_problems
from .ssd import Connector, SSPError, read_ssd, ssd_text
from .xmlsafe import MAX_XML_BYTES, UnsafeXML, file_kind, parse_xml_bytes, read_regular

__all__ = ["UnsafeArchive", "pack", "unpack", "repack", "check_output_file", "check_unpack_target", "open_ssp",
           "check_zip", "validate", "DEFAULT_SSD", "MAX_ENTRIES", "MAX_ENTRY_BYTES", "MAX_TOTAL_BYTES", "MAX_DEPTH",
           "TEMP_PREFIX"]

DEFAULT_SSD = "SystemStructure.ssd"
MAX_ENTRIES = 10_000
MAX_ENTRY_BYTES = 512 * 1024 * 1024
MAX_TOTAL_BYTES = 2 * 1024 * 1024 * 1024
MAX_DEPTH = 32
TEMP_PREFIX = "comanip_ssp_"


class UnsafeArchive(SSPError):
    """An archive entry that must not be extracted; the message names it."""


# what reading a zip file from elsewhere may raise besides BadZipFile (a truncated or corrupt stream,
# a compression method this Python lacks, a bad header field); all of them are "unreadable"
ZIP_ERRORS = (zipfile.BadZipFile, zlib.error, NotImplementedError, EOFError, RuntimeError, ValueError, OSError,
              struct.error, OverflowError, IndexError, KeyError)


def _regular(path, what="file"):
    """SSPError unless ``path`` is a regular file (followed if a link): no FIFO, device or folder is opened."""
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        raise SSPError(f"{path}: no such file") from None
    except (OSError, ValueError) as exc:  # ValueError: a NUL byte in the path
        raise SSPError(f"{path}: cannot read the {what}: {getattr(exc, 'strerror', None) or exc}") from None
    if not stat.S_ISREG(mode):
        raise SSPError(f"{path}: {file_kind(mode)}, not a regular file")


# ------------------------------------------------------------------ safety


def _entry_problem(info):
    name = info.filename
    if not name:
        return "has an empty name"
    if "\0" in name:
        return "has a NUL byte in its name"
    if name.startswith(("/", "\\")) or (len(name) > 1 and name[1] == ":"):
        return "is an absolute path"
    parts = PurePosixPath(name.replace("\\", "/")).parts
    if ".." in parts:
        return "would land outside the extraction folder (..)"
    if len(parts) > MAX_DEPTH:
        return f"is nested deeper than {MAX_DEPTH} folders"
    kind = stat.S_IFMT(info.external_attr >> 16) if info.create_system == 3 else 0  # Unix mode bits
    if kind == stat.S_IFLNK:
        return "is a symbolic link"
    if kind not in (0, stat.S_IFREG, stat.S_IFDIR):
        return "is not a regular file or folder"
    if info.flag_bits & 0x1:
        return "is encrypted"
    if info.file_size > MAX_ENTRY_BYTES:
        return f"is larger than {MAX_ENTRY_BYTES} bytes uncompressed"
    return None


def check_zip(path, what="archive"):
    """Raise UnsafeArchive for the first entry of zip ``path`` that must not be extracted (or if it is no zip)."""
    try:
        _regular(path, what)
    except SSPError as exc:
        raise UnsafeArchive(str(exc)) from None
    try:
        with zipfile.ZipFile(path) as z:
            infos = z.infolist()
    except ZIP_ERRORS as exc:
        raise UnsafeArchive(f"{path}: not a readable zip {what}: {exc}") from None
    if len(infos) > MAX_ENTRIES:
        raise UnsafeArchive(f"{path}: {len(infos)} entries, more than {MAX_ENTRIES}")
    total = 0
    for info in infos:
        problem = _entry_problem(info)
        if problem:
            raise UnsafeArchive(f"{path}: entry {info.filename!r} {problem}")
        total += info.file_size
    if total > MAX_TOTAL_BYTES:
        raise UnsafeArchive(f"{path}: {total} bytes uncompressed, more than {MAX_TOTAL_BYTES}")
    return infos


def _extract(path, dest):
    """Extract a checked archive into ``dest``, counting real bytes (declared sizes may lie)."""
    dest = Path(dest).resolve()
    infos = check_zip(path)
    total = 0
    try:
        z = zipfile.ZipFile(path)
    except ZIP_ERRORS as exc:
        raise UnsafeArchive(f"{path}: not a readable zip archive: {exc}") from None
    with z:
        for info in infos:
            try:
                total = _extract_entry(z, info, dest, path, total)
            except SSPError:
                raise
            except OSError as exc:  # writing: a full disk, a name too long, a read-only folder
                raise UnsafeArchive(f"{path}: entry {info.filename!r} cannot be written: "
                                    f"{exc.strerror or exc}") from None
            except ZIP_ERRORS as exc:  # reading: a corrupt or truncated stream, an unknown compression method
                raise UnsafeArchive(f"{path}: entry {info.filename!r} cannot be read: {exc}") from None
    for fmu in sorted(dest.rglob("*.fmu")):  # the FMUs are archives too: fmpy will extract them
        if fmu.is_file():
            check_zip(fmu, what="FMU")


def _extract_entry(z, info, dest, path, total):
    target = (dest / info.filename.replace("\\", "/")).resolve()
    if dest != target and dest not in target.parents:
        raise UnsafeArchive(f"{path}: entry {info.filename!r} would land outside the extraction folder")
    if info.is_dir():
        target.mkdir(parents=True, exist_ok=True)
        return total
    target.parent.mkdir(parents=True, exist_ok=True)
    if target.exists():
        raise UnsafeArchive(f"{path}: entry {info.filename!r} is in the archive twice (or collides with a folder)")
    written = 0
    with z.open(info) as src, open(target, "xb") as out:
        while True:
            chunk = src.read(1 << 20)
            if not chunk:
                break
            written += len(chunk)
            total += len(chunk)
            if written > MAX_ENTRY_BYTES or total > MAX_TOTAL_BYTES:
                raise UnsafeArchive(f"{path}: entry {info.filename!r} expands beyond the size limits")
            out.write(chunk)
    return total


def _find_ssd(folder, where):
    default = Path(folder) / DEFAULT_SSD
    if default.is_file():
        return default
    found = sorted(p for p in Path(folder).glob("*.ssd") if p.is_file())
    if len(found) == 1:
        return found[0]
    raise SSPError(f"{where}: no {DEFAULT_SSD} at the archive root" + (f" (found {len(found)} .ssd files)"
                                                                       if found else ""))


def _named_inside(text, tmp, archive):
    """``text`` with the temporary extraction folder written as the archive ("archive.ssp!/entry")."""
    return text.replace(str(Path(tmp).resolve()), f"{archive}!").replace(str(tmp), f"{archive}!")


@contextlib.contextmanager
def open_ssp(path):
    """Extract ``path`` safely into a temporary folder and yield its System; the folder is removed after.

    SSPError for an archive that is unsafe, malformed or not self-contained (an FMU or a
    parameter set it names is missing or lies outside it), naming the archive and the entry.
    """
    _regular(path, "archive")
    tmp = tempfile.mkdtemp(prefix=TEMP_PREFIX)
    try:
        try:
            _extract(path, tmp)
            system = read_ssd(_find_ssd(tmp, path), archive_root=tmp)
            for comp in system.components.values():
                if not (Path(system.base_dir) / comp.source).is_file():
                    raise SSPError(f"{path}: Component {comp.name!r}: FMU {comp.source!r} not found in the archive "
                                   "(an archive must be self-contained)")
        except SSPError as exc:
            raise type(exc)(_named_inside(str(exc), tmp, path)) from None
        yield system
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _file_above(path):
    """The nearest existing parent of ``path`` if it is not a folder, else None."""
    parent = next((p for p in path.parents if p.exists()), None)
    return None if parent is None or parent.is_dir() else parent


def check_output_file(path, option="out_path"):
    """UserError (naming ``option``, as the caller spells it) unless ``path`` can be an archive's file: not a
    folder, and its nearest existing parent a folder."""
    from ..errors import UserError

    path = Path(path)
    if path.is_dir():
        raise UserError(f"{option} {path}: is a folder, not a file")
    parent = _file_above(path)
    if parent is not None:
        raise UserError(f"{option} {path}: {parent} is a file, not a folder")


def check_unpack_target(path, dest):
    """UserError unless the archive ``path`` is a regular file and ``dest`` can be a new or empty folder; returns
    ``dest`` as a Path."""
    from ..errors import UserError

    folder = Path(dest)
    if folder.exists() and not folder.is_dir():
        raise UserError(f"{folder}: exists and is not a folder (unpack into a new or empty folder)")
    parent = _file_above(folder)
    if parent is not None:
        raise UserError(f"{folder}: {parent} is a file, not a folder")
    if not Path(path).is_file():
        what = "no such file" if not Path(path).exists() else \
            f"{file_kind(Path(path).stat().st_mode)}, not a regular file"
        raise UserError(f"{path}: {what}")
    return folder


def unpack(path, dest):
    """Extract an archive safely into the folder ``dest`` (created if missing; must be empty).

    SSPError naming the path for an unsafe or unreadable archive and for a ``dest`` that
    cannot be written (a file, below a file, read-only, a full disk); what was extracted
    is then removed again (and ``dest`` too if it was created here).
    """
    dest = Path(dest)
    _regular(path, "archive")
    if dest.exists() and not dest.is_dir():
        raise SSPError(f"{dest}: exists and is not a folder")
    if dest.is_dir() and any(dest.iterdir()):
        raise SSPError(f"{dest}: not empty")
    check_zip(path)  # before anything is created
    created = not dest.exists()
    try:
        dest.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SSPError(f"{dest}: cannot create the folder: {exc.strerror}") from None
    try:
        _extract(path, dest)
    except BaseException as exc:
        if created:
            shutil.rmtree(dest, ignore_errors=True)
        else:
            for child in list(dest.iterdir()):
                shutil.rmtree(child, ignore_errors=True) if child.is_dir() and not child.is_symlink() \
                    else child.unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise SSPError(f"{dest}: cannot write the extracted files: {exc.strerror or exc}") from None
        raise
    return dest


# ------------------------------------------------------------------ packing


ARCHIVE_MARK = b"comanip ssp archive"  # the zip comment of every archive comanip packs: how it proves one is its


def is_comanip_archive(path):
    """True if ``path`` is a regular file holding an archive comanip packed (its zip comment, at the end)."""
    return files.has_marker(path, ARCHIVE_MARK, where="tail", size=1024)


def _zip_folder(folder, out, members=None):
    """Zip ``members`` (default: every file below ``folder``) into ``out`` through ``orchestrator.files``.

    ``out`` must be absent or an archive comanip packed (``is_comanip_archive``): never a device, a FIFO, a link
    or a file of the user's.  SSPError names ``out`` if it cannot be written.
    """
    out = Path(out)
    if members is None:
        members = [p for p in sorted(Path(folder).rglob("*")) if p.is_file()]

    def zipped(f):
        with zipfile.ZipFile(f, "w", zipfile.ZIP_DEFLATED) as z:
            for path in members:
                z.write(path, path.relative_to(folder).as_posix())
            z.comment = ARCHIVE_MARK

    files.check_target(out, provable=is_comanip_archive, why="an archive comanip packed")
    try:
        files.write_atomic(out, zipped, replace=False, provable=is_comanip_archive, why="an archive comanip packed")
    except OSError as exc:
        raise SSPError(f"{out}: cannot write the archive: {files.describe(exc)}") from None
    return out


def _folder_files(folder):
    """The regular files below ``folder`` to pack, sorted; SSPError naming the first entry that is not one.

    Links are not followed (a link to /etc/passwd would pack that file), and a link, FIFO,
    device or socket anywhere below the folder is refused; so are more entries or bytes
    than an archive may hold when it is read back.
    """
    files, total = [], 0
    for here, dirs, names in os.walk(folder, followlinks=False):
        for name in sorted(dirs) + sorted(names):
            path = Path(here) / name
            mode = path.lstat().st_mode
            if stat.S_ISDIR(mode):
                continue
            if not stat.S_ISREG(mode):
                raise SSPError(f"{path}: {file_kind(mode)}: an archive holds regular files only (not packed)")
            files.append(path)
            total += path.lstat().st_size
            if len(files) > MAX_ENTRIES or total > MAX_TOTAL_BYTES:
                raise SSPError(f"{folder}: more than {MAX_ENTRIES} files or {MAX_TOTAL_BYTES} bytes: "
                               "larger than an archive may be")
        for name in list(dirs):
            if (Path(here) / name).is_symlink():
                raise SSPError(f"{Path(here) / name}: a symbolic link: an archive holds regular files only "
                               "(not packed)")
    return sorted(files)


def pack(out_path="comanip.ssp", ssd=SSP_DIR / "comanip.ssd", fmu_paths=None):
    """Write an .ssp archive of ``ssd`` (default: the repository's system) with its FMUs and parameter sets.

    The FMUs are built if needed; every SSV file beside the SSD goes into resources/,
    and the SSD's parameter bindings are pointed there.
    """
    from ..fmu_build import find_fmu
    from ..fmu_build import fmu_paths as built

    ssd = Path(ssd)
    system = read_ssd(ssd)
    fmus = fmu_paths or built()
    with tempfile.TemporaryDirectory(prefix=TEMP_PREFIX) as tmp:
        res = Path(tmp) / "resources"
        res.mkdir()
        for comp in system.components.values():
            name = Path(comp.source).name
            src = fmus.get(Path(name).stem) if fmu_paths else find_fmu(system.base_dir, comp.source)
            if src is None:
                raise SSPError(f"{ssd}: component {comp.name}: FMU {comp.source!r} not found")
            shutil.copy2(src, res / name)
            comp.source = f"resources/{name}"
        for ssv in sorted(ssd.parent.glob("*.ssv")):
            shutil.copy2(ssv, res / ssv.name)
        sources = [f"resources/{Path(s).name}" for s in system.parameter_sources]
        write_atomic(Path(tmp) / DEFAULT_SSD, ssd_text(system, parameter_sources=sources,
                                                       description=system.description))
        return _zip_folder(tmp, out_path)


def repack(folder, out_path):
    """Zip an unpacked archive folder back into an .ssp (its regular files only).

    SSPError, before anything is written, if ``folder`` is no folder or has no SSD at its
    root, if ``out_path`` lies inside ``folder`` (the archive would pack itself, growing), or
    if the folder holds a link, FIFO or device; then if ``out_path`` cannot be written.
    """
    folder, out = Path(folder), Path(out_path)
    if not folder.is_dir():
        raise SSPError(f"{folder}: not a folder")
    real = folder.resolve()
    out_real = out.parent.resolve() / out.name
    if out_real == real or real in out_real.parents:
        raise SSPError(f"--out {out}: lies inside the folder being packed ({folder}); write the archive elsewhere")
    if out.is_dir():
        raise SSPError(f"--out {out}: is a folder")
    _find_ssd(folder, folder)
    return _zip_folder(folder, out, _folder_files(folder))


# ---------------------------------------------------------------- validating


def _xsd_problems(path, xsd_name):
    import fmpy
    from lxml import etree

    try:
        data = read_regular(path, MAX_XML_BYTES)  # a regular file, read once and bounded
        parse_xml_bytes(data, str(path))  # DTD/entity/size/depth rules first
    except (UnsafeXML, OSError) as exc:
        return [str(exc)]
    schema_dir = Path(fmpy.__file__).parent / "ssp" / "schema"
    schema = etree.XMLSchema(etree.parse(str(schema_dir / xsd_name)))
    parser = etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False)
    try:
        doc = etree.fromstring(data, parser)
    except etree.XMLSyntaxError as exc:
        return [f"{path}: malformed XML: {exc}"]
    if schema.validate(doc):
        return []
    return [f"{path}:{e.line}: {e.message}" for e in schema.error_log]


def _fmu_variables(path):
    from ..fmi_version import read_description  # an FMI 3.0 FMU's Float64 is an SSP Real, Int32 an Integer

    md = read_description(path, validate=False)
    return {v.name: v for v in md.modelVariables}


def _semantic_problems(system, ssd_path):
    from ..fmu_build import find_fmu

    problems = []
    fmu_vars = {}
    for comp in system.components.values():
        where = f"{ssd_path}: Component {quoted(comp.name)}"
        path = find_fmu(system.base_dir, comp.source, build=False)  # validating builds nothing
        if path is None:
            problems.append(f"{where}: FMU {comp.source!r} not found")
            continue
        try:
            check_zip(path, what="FMU")
            variables = fmu_vars[comp.name] = _fmu_variables(path)
        except Exception as exc:  # an unreadable FMU of any kind is one problem here
            problems.append(f"{where}: FMU {comp.source!r} is unreadable: {' '.join(str(exc).split())}")
            continue
        for con in comp.connectors.values():
            v = variables.get(con.name)
            if v is None:
                note = normalisation_note(con.name, variables, "variable")
                problems.append(f"{where}: connector {quoted(con.name)} is not a variable of {comp.source!r}{note}")
                continue
            if v.causality != con.kind and not (con.kind == "parameter" and v.causality == "input"):
                problems.append(f"{where}: connector {con.name!r} is {con.kind} but the FMU says {v.causality}")
            if v.type != con.type:
                problems.append(f"{where}: connector {con.name!r} is {con.type} but the FMU says {v.type}")
            if con.unit and v.unit and con.unit != v.unit:
                problems.append(f"{where}: connector {con.name!r} has unit {con.unit!r}, the FMU {v.unit!r}")
    def connector(component, name):  # the SSD's connector; SSDs may leave one undeclared: the FMU's variable
        con = system.components[component].connectors.get(name)
        v = fmu_vars.get(component, {}).get(name)
        if con is None and v is not None:
            con = Connector(name, v.causality, v.type, v.unit)
        return con

    for i, c, problem in connection_problems(system, connector):
        problems.append(f"{ssd_path}: Connection[{i}] {arrow(c)}: {problem}")
    driven = {(c.end_element, c.end_connector) for c in system.connections}
    for name, variables in fmu_vars.items():
        for v in variables.values():
            if v.causality == "input" and (name, v.name) not in driven and v.start is None:
                problems.append(f"{ssd_path}: input {escaped(name)}.{escaped(v.name)} is neither connected nor has a "
                                "start value")
    fmu_types = {f"{name}.{v.name}": v.type for name, variables in fmu_vars.items() for v in variables.values()}
    try:  # the SSD's declared connectors were checked when it was read; here those it leaves to the FMU
        check_types(system, system.parameters, f"{ssd_path}: parameter binding", fmu_types)
    except SSPError as exc:
        problems.append(str(exc))
    for key in system.parameters:
        comp, _, con = key.partition(".")
        if comp not in system.components:
            note = normalisation_note(comp, system.components, "component")
            problems.append(f"{ssd_path}: parameter binding {quoted(key)} names no component{note}")
        elif comp in fmu_vars and con not in fmu_vars[comp]:
            note = normalisation_note(con, fmu_vars[comp], "variable")
            problems.append(f"{ssd_path}: parameter binding {quoted(key)}: {escaped(comp)} has no variable "
                            f"{quoted(con)}{note}")
        elif comp in fmu_vars and fmu_vars[comp][con].causality not in ("parameter", "input"):
            problems.append(f"{ssd_path}: parameter binding {quoted(key)}: {escaped(con)} is a "
                            f"{fmu_vars[comp][con].causality}")
    return problems


def _validate_ssd(ssd_path, root=None):
    problems = _xsd_problems(ssd_path, "SystemStructureDescription.xsd")
    if problems:
        return problems
    try:
        system = read_ssd(ssd_path, archive_root=root)
    except SSPError as exc:
        return [str(exc)]
    for src in system.parameter_sources:
        problems += _xsd_problems(Path(system.base_dir) / src, "SystemStructureParameterValues.xsd")
    return problems + _semantic_problems(system, ssd_path)


def validate(path):
    """Every problem of an .ssp archive or .ssd file against the SSP 1.0 XSDs and comanip's semantic rules.

    Returns a list of messages, each naming its place; an empty list means valid.  An
    archive must be self-contained (its FMUs and parameter sets inside it).  SSPError if
    ``path`` is nothing to validate: missing, or not a regular file (a FIFO, a device such
    as /dev/zero, a folder), refused before a byte is read.
    """
    path = Path(path)
    _regular(path)
    if path.suffix == ".ssp" or zipfile.is_zipfile(path):
        tmp = tempfile.mkdtemp(prefix=TEMP_PREFIX)
        try:
            _extract(path, tmp)
            ssd = _find_ssd(tmp, path)
            return [_named_inside(p, tmp, path) for p in _validate_ssd(ssd, root=tmp)]
        except SSPError as exc:
            return [_named_inside(str(exc), tmp, path)]
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    return _validate_ssd(path)
