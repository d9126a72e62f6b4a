"""The archive, SSP, validate, unpack and repack cases of the malformed-input gallery.

Data only: ``tests/test_malformed_gallery.py`` runs every case of ``CASES`` through the
``comanip`` command line and asserts the promise of docs/commands.md ("Exit statuses") for each (exit status, one line
naming the file or parameter, no traceback, nothing written outside the output, no
temporary file left, no complete-looking result).

A ``Case`` is ``comanip`` arguments plus a ``setup(bench) -> {name: text}`` that builds the
hostile input in the case's own folder (``bench.work``, the command's working folder) from
a pristine packed archive; the names fill the ``{...}`` in ``argv``, ``words``, ``names`` and
``outputs``.  ``status`` 2: a user error, exactly one line on stderr that contains ``words``
and ``names``.  ``status`` 1 with ``stream="stdout"``: ``comanip ssp validate``'s verdict
"invalid": the problems on stdout (one contains ``words`` and ``names``), its last line
"FILE: N problem(s)", nothing on stderr.  ``outputs``: what the command would write; none
of it may exist afterwards.  ``process``: run the command in a child process (for
resource limits) instead of calling ``orchestrator.cli.main`` in the test's process.
"""

import os
import re
import socket
import stat
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["Case", "Bench", "CASES"]


@dataclass
class Case:
    name: str
    argv: list
    words: str
    setup: object = None  # callable(Bench) -> dict of names for the {...} fields
    names: str = "{file}"  # the file or parameter the message must name
    status: int = 2
    stream: str = "stderr"  # where the message goes: stderr (user error) or stdout (validate's verdict)
    outputs: tuple = ()  # paths (relative to the work folder) that must not exist afterwards
    process: bool = False  # run in a child process
    rlimit_fsize: int = None  # child process only: RLIMIT_FSIZE in bytes (a "full disk": writes fail, EFBIG)
    issue_item: str = ""  # the item of issue 12 the case shows, if any
    extra: dict = field(default_factory=dict)


class Bench:
    """Builds a case's inputs in ``work`` from the pristine archive ``packed`` (read only)."""

    def __init__(self, work, packed):
        self.work = Path(work)
        self.packed = Path(packed)

    def entries(self):
        with zipfile.ZipFile(self.packed) as z:
            return {i.filename: z.read(i.filename) for i in z.infolist()}

    def archive(self, name="bad.ssp", ssd=None, ssv=None, drop=(), add=None, raw=None):
        """A variant of the packed archive: ``ssd``/``ssv``: text -> text edits of its SSD and paper.ssv;
        ``drop``: entries left out; ``add``: {name or ZipInfo: bytes}; ``raw``: bytes -> bytes of the file."""
        entries = self.entries()
        if ssd is not None:
            entries["SystemStructure.ssd"] = ssd(entries["SystemStructure.ssd"].decode()).encode()
        if ssv is not None:
            entries["resources/paper.ssv"] = ssv(entries["resources/paper.ssv"].decode()).encode()
        path = self.work / name
        with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
            for entry, data in entries.items():
                if entry not in drop:
                    z.writestr(entry, data)
            for entry, data in (add or {}).items():
                z.writestr(entry, data)
        if raw is not None:
            path.write_bytes(raw(path.read_bytes()))
        return {"file": name}

    def unpacked(self, name="unpacked"):
        folder = self.work / name
        with zipfile.ZipFile(self.packed) as z:
            z.extractall(folder)
        return folder

    def fifo(self, name):
        os.mkfifo(self.work / name)
        return {"file": name}

    def unix_socket(self, name):
        s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        s.bind(str(self.work / name))
        s.close()  # the socket file stays
        return {"file": name}


def link_entry(name, target):
    info = zipfile.ZipInfo(name)
    info.create_system = 3
    info.external_attr = (stat.S_IFLNK | 0o777) << 16
    return {info: target.encode()}


def entry_with_mode(name, mode, data=b"x"):
    info = zipfile.ZipInfo(name)
    info.create_system = 3
    info.external_attr = mode << 16
    return {info: data}


def named_entry(name, data=b"x"):
    """An entry named ``name`` exactly (zipfile itself refuses to write an empty name)."""
    info = zipfile.ZipInfo("placeholder")
    info.filename = name
    return {info: data}


def set_encrypted_flag(data, name):
    """The archive ``data`` with the "encrypted" flag set on entry ``name`` (zipfile clears it when writing)."""
    out = bytearray(data)
    for signature, flags_at, name_len_at, name_at in ((b"PK\x03\x04", 6, 26, 30), (b"PK\x01\x02", 8, 28, 46)):
        i = out.find(signature)
        while i >= 0:
            n = int.from_bytes(out[i + name_len_at:i + name_len_at + 2], "little")
            if bytes(out[i + name_at:i + name_at + n]) == name.encode():
                out[i + flags_at] |= 0x1
            i = out.find(signature, i + 4)
    return bytes(out)


def _encrypted(b):
    return b.archive(add={"resources/secret.ssv": b"x"},
                     raw=lambda d: set_encrypted_flag(d, "resources/secret.ssv"))


def _file(b, name, text="mine"):
    """A plain file ``name`` in the work folder (something a command must not overwrite)."""
    (b.work / name).parent.mkdir(parents=True, exist_ok=True)
    (b.work / name).write_text(text)
    return b.work / name


def _unpack_into_file(b):
    _file(b, "taken")
    return {"file": "taken", "ssp": str(b.packed)}


def _unpack_into_full_folder(b):
    _file(b, "full/x")
    return {"file": "full", "ssp": str(b.packed)}


def _unpack_below_file(b):
    _file(b, "plain")
    return {"file": "plain/sub", "ssp": str(b.packed)}


def _repack_a_file(b):
    _file(b, "f")
    return {"file": "f"}


def _repack_out_folder(b):
    b.unpacked()
    (b.work / "o").mkdir()
    return {"dir": "unpacked", "file": "o"}


def _repack_out_below_file(b):
    b.unpacked()
    _file(b, "plain")
    return {"dir": "unpacked", "file": "plain/x.ssp"}


def _bool_ssv_file(b):
    _file(b, "bool.ssv", ssv_value("Controller.K_0", '<ssv:Boolean value="true" />')(
        b.entries()["resources/paper.ssv"].decode()))
    return {"file": "bool.ssv"}


def _entity_ssv_file(b):
    _file(b, "lol.ssv", BILLION_LAUGHS)
    return {"file": "lol.ssv"}


def _junk_archive(b):
    (b.work / "junk.ssp").write_bytes(bytes(range(256)) * 16)
    return {"file": "junk.ssp"}


def _folder(b, name):
    (b.work / name).mkdir()
    return {"file": name}


def ssv_value(name, element):
    """An edit of paper.ssv: parameter ``name``'s value element replaced by ``element``."""
    def edit(text):
        new, n = re.subn(rf'(<ssv:Parameter name="{re.escape(name)}">\s*)<ssv:\w+ value="[^"]*" />',
                         lambda m: m.group(1) + element, text)
        assert n == 1, name
        return new
    return edit


def replace(old, new, count=1):
    def edit(text):
        assert old in text, old
        return text.replace(old, new, count)
    return edit


def zip_in_zip(bench, name, entry):
    """An archive whose resources/ComanipPlant.fmu holds a hostile ``entry`` ({name or ZipInfo: bytes})."""
    fmu = bench.work / "inner.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        for k, v in entry.items():
            z.writestr(k, v)
    data = fmu.read_bytes()
    fmu.unlink()
    return bench.archive(name, add=None, drop=("resources/ComanipPlant.fmu",)) | \
        _add(bench, name, {"resources/ComanipPlant.fmu": data})


def _add(bench, name, entries):
    with zipfile.ZipFile(bench.work / name, "a") as z:
        for k, v in entries.items():
            z.writestr(k, v)
    return {"file": name}


UTF16_DOCTYPE = ('<?xml version="1.0" encoding="UTF-16"?>\n<!DOCTYPE s [<!ENTITY e "boom">]>\n'
                 '<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"'
                 ' version="1.0" name="&e;"><ssd:System name="s" /></ssd:SystemStructureDescription>').encode("utf-16")
BILLION_LAUGHS = ('<?xml version="1.0"?>\n<!DOCTYPE lolz [<!ENTITY lol "lol"><!ENTITY lol2 "&lol;&lol;&lol;">]>\n'
                  '<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"'
                  ' version="1.0" name="&lol2;"><ssd:System name="s" /></ssd:SystemStructureDescription>')
BINDING = '<ssd:ParameterBinding source="resources/paper.ssv" />'
INLINE_BOOLEAN_PHI = ('<ssd:ParameterBinding><ssd:ParameterValues><ssv:ParameterSet xmlns:ssv='
                      '"http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="i">'
                      '<ssv:Parameters><ssv:Parameter name="Controller.Phi"><ssv:Boolean value="false" />'
                      '</ssv:Parameter></ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding>')
RUN = ["run", "--mode", "es", "--stop-time", "0.001", "--no-plots", "--out", "out"]


def validate_verdict(name, words, setup, item="", names="{file}"):
    """``comanip ssp validate`` of a bad archive: exit 1, the problem on stdout."""
    return Case(name, ["ssp", "validate", "{file}"], words, setup, names=names, status=1, stream="stdout",
                issue_item=item)


def run_refusal(name, words, setup, item="", names="{file}"):
    """``comanip run --ssp`` of a bad archive: a user error before anything is simulated."""
    return Case(name, [*RUN, "--ssp", "{file}"], words, setup, names=names, outputs=("out",), issue_item=item)


def _duplicate_connections(b):
    connection = '<ssd:Connection startElement="Plant" startConnector="x" endElement="Human" endConnector="x" />'
    return b.archive(ssd=replace(connection, connection * 100_000))


def _missing_human(b):
    return b.archive(drop=("resources/ComanipHuman.fmu",))


def _escaping_fmu(b):
    return b.archive(ssd=replace('source="resources/ComanipHuman.fmu"', 'source="../../elsewhere/ComanipHuman.fmu"'))


def _escaping_ssv(b):
    (b.work.parent / "x.ssv").write_bytes(b.entries()["resources/paper.ssv"])  # it is there, outside
    return b.archive(ssd=replace('source="resources/paper.ssv"', 'source="../../x.ssv"'))


def _boolean_for_real(b):
    return b.archive(ssv=ssv_value("Controller.K_0", '<ssv:Boolean value="true" />'))


def _start_after_stop(b):
    return b.archive(ssd=replace('startTime="0.0" stopTime="10.0"', 'startTime="5.0" stopTime="1.0"'))


def _zip_slip(b):
    return b.archive(add={"../evil.txt": b"x"})


CASES = [
    # ---- ssp validate: nothing to validate (a user error, refused before a byte is read; item 5)
    Case("validate /dev/zero", ["ssp", "validate", "/dev/zero"], "a device, not a regular file", names="/dev/zero",
         issue_item="5"),
    Case("validate a FIFO", ["ssp", "validate", "{file}"], "a FIFO, not a regular file",
         lambda b: b.fifo("pipe.ssp"), issue_item="5"),
    Case("validate a folder", ["ssp", "validate", "{file}"], "a folder, not a regular file",
         lambda b: _folder(b, "dir.ssp"), issue_item="5"),
    Case("validate a socket", ["ssp", "validate", "{file}"], "a socket, not a regular file",
         lambda b: b.unix_socket("sock.ssd"), issue_item="5"),
    Case("validate a missing file", ["ssp", "validate", "{file}"], "no such file", lambda b: {"file": "nothere.ssp"}),
    # ---- ssp validate: the verdict "invalid", every problem named (exit 1)
    validate_verdict("validate: an FMU missing from the archive", "FMU 'resources/ComanipHuman.fmu' not found",
                     _missing_human, "3"),
    validate_verdict("validate: an FMU source outside the archive", "lies outside the archive", _escaping_fmu, "2"),
    validate_verdict("validate: a parameter set outside the archive", "lies outside the archive", _escaping_ssv, "2"),
    validate_verdict("validate: an absolute FMU source", "is an absolute path", lambda b: b.archive(
        ssd=replace('source="resources/ComanipPlant.fmu"', 'source="/opt/ComanipPlant.fmu"')), "2"),
    validate_verdict("validate: an absolute parameter set", "is an absolute path", lambda b: b.archive(
        ssd=replace('source="resources/paper.ssv"', 'source="/etc/passwd"')), "2"),
    validate_verdict("validate: a parameter set by URL", "only relative file paths", lambda b: b.archive(
        ssd=replace('source="resources/paper.ssv"', 'source="http://example.invalid/paper.ssv"')), "2"),
    validate_verdict("validate: an FMU by file URL", "relative paths inside it", lambda b: b.archive(
        ssd=replace('source="resources/ComanipPlant.fmu"', 'source="file:///etc/ComanipPlant.fmu"')), "2"),
    validate_verdict("validate: start after stop", "stopTime: 1.0 is out of range", _start_after_stop, "12"),
    validate_verdict("validate: stepSize -1", "stepSize: -1.0 is out of range: allowed > 0", lambda b: b.archive(
        ssd=replace('gauss-seidel" stepSize="0.0001" />', 'gauss-seidel" stepSize="-1" />')), "12"),
    validate_verdict("validate: baseStepSize 0", "0.0 is out of range: allowed > 0", lambda b: b.archive(
        ssd=replace('baseStepSize="0.0001"', 'baseStepSize="0"')), "12"),
    validate_verdict("validate: startTime NaN", "startTime: 'NaN' is out of range", lambda b: b.archive(
        ssd=replace('startTime="0.0"', 'startTime="NaN"')), "12"),
    validate_verdict("validate: stopTime INF", "stopTime: 'INF' is out of range", lambda b: b.archive(
        ssd=replace('stopTime="10.0"', 'stopTime="INF"')), "12"),
    validate_verdict("validate: a step longer than the run", "allowed > 0 and <= stopTime - startTime",
                     lambda b: b.archive(ssd=replace('stopTime="10.0"', 'stopTime="0.00001"')), "12"),
    validate_verdict("validate: a Boolean for a Real", "Controller.K_0: a Boolean value (true) for a Real connector",
                     _boolean_for_real, "11", names="{file}!/resources/paper.ssv"),
    validate_verdict("validate: a String for a Real", "Plant.l1: a String value ('3') for a Real connector",
                     lambda b: b.archive(ssv=ssv_value("Plant.l1", '<ssv:String value="3" />')), "11",
                     names="{file}!/resources/paper.ssv"),
    validate_verdict("validate: a Real 2.5 for an Integer", "Plant.substeps: the Real 2.5 is not a whole number",
                     lambda b: b.archive(ssv=ssv_value("Plant.substeps", '<ssv:Real value="2.5" />')), "11",
                     names="{file}!/resources/paper.ssv"),
    validate_verdict("validate: an Integer beyond 32 bits", "Integer '3000000000' is out of range",
                     lambda b: b.archive(ssv=ssv_value("Plant.substeps", '<ssv:Integer value="3000000000" />')), "8",
                     names="{file}!/resources/paper.ssv"),
    validate_verdict("validate: an inline Boolean for a Real", "Controller.Phi: a Boolean value (false)",
                     lambda b: b.archive(ssd=replace(BINDING, BINDING + INLINE_BOOLEAN_PHI)), "11"),
    validate_verdict("validate: zip slip", "would land outside the extraction folder", _zip_slip),
    validate_verdict("validate: an absolute entry", "is an absolute path",
                     lambda b: b.archive(add={"/tmp/comanip-gallery-evil.txt": b"x"})),
    validate_verdict("validate: a link entry", "is a symbolic link",
                     lambda b: b.archive(add=link_entry("resources/passwd.ssv", "/etc/passwd"))),
    validate_verdict("validate: a FIFO entry", "is not a regular file or folder",
                     lambda b: b.archive(add=entry_with_mode("resources/pipe", stat.S_IFIFO | 0o644))),
    validate_verdict("validate: an encrypted entry", "is encrypted", _encrypted),
    validate_verdict("validate: an entry with an empty name", "has an empty name",
                     lambda b: b.archive(add=named_entry(""))),
    validate_verdict("validate: nesting 40 folders deep", "is nested deeper than",
                     lambda b: b.archive(add={"a/" * 40 + "x": b"x"})),
    validate_verdict("validate: an entry twice", "is in the archive twice",
                     lambda b: b.archive(add={"resources/paper.ssv": b"<x/>"})),
    validate_verdict("validate: entity expansion", "DOCTYPE/ENTITY declarations are not allowed",
                     lambda b: b.archive(ssd=lambda t: BILLION_LAUGHS)),
    validate_verdict("validate: a DOCTYPE in UTF-16", "DOCTYPE/ENTITY declarations are not allowed",
                     lambda b: b.archive(drop=("SystemStructure.ssd",), add={"SystemStructure.ssd": UTF16_DOCTYPE})),
    validate_verdict("validate: broken XML", "malformed XML", lambda b: b.archive(ssd=lambda t: t[: len(t) // 2])),
    validate_verdict("validate: binary garbage as .ssp", "not a readable zip archive",
                     _junk_archive),
    validate_verdict("validate: a truncated archive", "not a readable zip archive",
                     lambda b: b.archive(raw=lambda d: d[: len(d) // 3])),
    validate_verdict("validate: no SSD at the root", "no SystemStructure.ssd at the archive root",
                     lambda b: b.archive(drop=("SystemStructure.ssd",))),
    validate_verdict("validate: an FMU that is no zip", "not a readable zip FMU", lambda b: b.archive(
        drop=("resources/ComanipPlant.fmu",), add={"resources/ComanipPlant.fmu": b"MZ not a zip"})),
    validate_verdict("validate: zip slip inside an FMU", "would land outside the extraction folder",
                     lambda b: zip_in_zip(b, "bad.ssp", {"../../evil.txt": b"x"})),
    validate_verdict("validate: a connection to no component", "no component 'Ghost'",
                     lambda b: b.archive(ssd=replace('startElement="Human"', 'startElement="Ghost"'))),
    validate_verdict("validate: a connector type the FMU contradicts", "connector 'mode' is Real but the FMU says "
                     "Integer", lambda b: b.archive(ssd=replace(
                         '<ssd:Connector name="mode" kind="parameter">\n            <ssc:Integer />',
                         '<ssd:Connector name="mode" kind="parameter">\n            <ssc:Real />'))),
    # ---- run --ssp: the same archives are user errors before anything runs (and the FMU cache is not touched)
    run_refusal("run: an FMU missing from the archive", "FMU 'resources/ComanipHuman.fmu' not found in the archive",
                _missing_human, "3"),
    run_refusal("run: an FMU source outside the archive", "lies outside the archive", _escaping_fmu, "2"),
    run_refusal("run: a parameter set outside the archive", "lies outside the archive", _escaping_ssv, "2"),
    run_refusal("run: a Boolean for a Real", "Controller.K_0: a Boolean value (true) for a Real connector",
                _boolean_for_real, "11"),
    run_refusal("run: start after stop", "stopTime: 1.0 is out of range", _start_after_stop, "12"),
    run_refusal("run: zip slip", "would land outside the extraction folder", _zip_slip),
    run_refusal("run: 100,000 duplicate connections", "SystemStructure.ssd: Connection[1] Plant.x -> Human.x: input "
                "Human.x is driven twice", _duplicate_connections, names="{file}!/"),  # issue 24, item 9
    run_refusal("run: a link entry", "is a symbolic link",
                lambda b: b.archive(add=link_entry("resources/passwd.ssv", "/etc/passwd"))),
    run_refusal("run: a FIFO as .ssp", "a FIFO, not a regular file", lambda b: b.fifo("pipe.ssp"), "5"),
    Case("run: /dev/zero as the system", [*RUN, "--ssp", "/dev/zero"], "a device, not a regular file",
         names="/dev/zero", outputs=("out",), issue_item="5"),
    Case("run --ssv: a Boolean for a Real", [*RUN, "--ssv", "{file}"],
         "Controller.K_0: a Boolean value (true) for a Real connector", _bool_ssv_file, outputs=("out",),
         issue_item="11"),
    Case("run --ssv: /dev/zero", [*RUN, "--ssv", "/dev/zero"], "a device, not a regular file", names="/dev/zero",
         outputs=("out",), issue_item="5"),
    Case("run --ssv: entity expansion", [*RUN, "--ssv", "{file}"], "DOCTYPE/ENTITY declarations are not allowed",
         _entity_ssv_file, outputs=("out",),
         issue_item="10"),
    # ---- unpack
    Case("unpack into an existing file", ["ssp", "unpack", "{ssp}", "{file}"], "exists and is not a folder",
         _unpack_into_file, issue_item="7"),
    Case("unpack into a folder that is not empty", ["ssp", "unpack", "{ssp}", "{file}"], "not empty",
         _unpack_into_full_folder),
    Case("unpack below a file", ["ssp", "unpack", "{ssp}", "{file}"], "is a file, not a folder",
         _unpack_below_file, issue_item="7"),
    Case("unpack zip slip", ["ssp", "unpack", "{file}", "dest"], "would land outside the extraction folder",
         _zip_slip, outputs=("dest",)),
    Case("unpack a link entry", ["ssp", "unpack", "{file}", "dest"], "is a symbolic link",
         lambda b: b.archive(add=link_entry("resources/passwd.ssv", "/etc/passwd")), outputs=("dest",)),
    Case("unpack /dev/zero", ["ssp", "unpack", "/dev/zero", "dest"], "a device, not a regular file",
         names="/dev/zero", outputs=("dest",), issue_item="5"),
    Case("unpack onto a full disk", ["ssp", "unpack", "{ssp}", "dest"], "cannot be written: File too large",
         lambda b: {"ssp": str(b.packed)}, names="{ssp}", outputs=("dest",), process=True,
         rlimit_fsize=64 * 1024, issue_item="7"),
    # ---- repack
    Case("repack into its own folder", ["ssp", "repack", "{dir}", "--out", "{dir}/self.ssp"],
         "lies inside the folder being packed", lambda b: b.unpacked() and {"dir": "unpacked"}, names="{dir}/self.ssp",
         outputs=("unpacked/self.ssp",), issue_item="1"),
    Case("repack a link to /etc/passwd", ["ssp", "repack", "{dir}", "--out", "out.ssp"], "a symbolic link",
         lambda b: os.symlink("/etc/passwd", b.unpacked() / "resources" / "passwd.ssv") or {"dir": "unpacked"},
         names="{dir}/resources/passwd.ssv", outputs=("out.ssp",), issue_item="4"),
    Case("repack a linked folder", ["ssp", "repack", "{dir}", "--out", "out.ssp"], "a symbolic link",
         lambda b: os.symlink("/etc", b.unpacked() / "resources" / "etc") or {"dir": "unpacked"},
         names="{dir}/resources/etc", outputs=("out.ssp",), issue_item="4"),
    Case("repack a FIFO", ["ssp", "repack", "{dir}", "--out", "out.ssp"], "a FIFO",
         lambda b: os.mkfifo(b.unpacked() / "pipe") or {"dir": "unpacked"}, names="{dir}/pipe",
         outputs=("out.ssp",), issue_item="4"),
    Case("repack a folder without an SSD", ["ssp", "repack", "{dir}", "--out", "out.ssp"],
         "no SystemStructure.ssd at the archive root",
         lambda b: (b.unpacked() / "SystemStructure.ssd").unlink() or {"dir": "unpacked"}, names="{dir}",
         outputs=("out.ssp",)),
    Case("repack a file", ["ssp", "repack", "{file}", "--out", "out.ssp"], "not a folder",
         _repack_a_file, outputs=("out.ssp",)),
    Case("repack --out a folder", ["ssp", "repack", "{dir}", "--out", "{file}"], "is a folder",
         _repack_out_folder),
    Case("repack --out below a file", ["ssp", "repack", "{dir}", "--out", "{file}"], "is a file, not a folder",
         _repack_out_below_file, issue_item="7"),
    Case("repack onto a full disk", ["ssp", "repack", "{dir}", "--out", "out.ssp"], "cannot write the archive",
         lambda b: b.unpacked() and {"dir": "unpacked"}, names="out.ssp", outputs=("out.ssp",), process=True,
         rlimit_fsize=64 * 1024, issue_item="7"),
    # ---- pack
    Case("pack an SSD that is /dev/zero", ["ssp", "pack", "--ssd", "/dev/zero", "--out", "out.ssp"],
         "a device, not a regular file", names="/dev/zero", outputs=("out.ssp",), issue_item="5"),
]
