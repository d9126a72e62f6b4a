"""Parsing XML from files we did not write: no DTDs, no entities, bounded size and depth.

The one copy of the rule for every XML file comanip reads: the system's (SSD, SSV: ``orchestrator.system``,
which re-exports this module as ``orchestrator.system.xmlsafe``) and the DCP slave descriptions (dcpx:
``hil_link.dcp.dcpx``, which the HIL bridge FMU carries).  Standard library only, so it lives beside
``errors.py`` in ``plant``, the package every FMU and the orchestrator share.

Files are read only if they are regular files (``read_regular``): a FIFO, a
device such as /dev/zero or a folder is refused before a byte is read, and
opening never blocks (O_NONBLOCK), whoever holds the other end of a FIFO.
"""

import os
import stat
import xml.etree.ElementTree as ET
from xml.parsers import expat

from .errors import Error

__all__ = ["UnsafeXML", "NotRegularFile", "parse_xml_bytes", "parse_xml_file", "read_regular", "file_kind",
           "MAX_XML_BYTES", "MAX_DEPTH"]

MAX_XML_BYTES = 16 * 1024 * 1024
MAX_DEPTH = 64


class UnsafeXML(Error, ValueError):
    """Malformed or dangerous XML; the message names the file."""


class NotRegularFile(UnsafeXML):
    """A path that is not a regular file (a FIFO, a device, a folder, a socket); the message names it."""


def file_kind(mode):
    """What a file of ``st_mode`` is, for messages ("a FIFO", "a device", ...)."""
    kinds = ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a device"),
             (stat.S_ISBLK, "a device"), (stat.S_ISSOCK, "a socket"), (stat.S_ISLNK, "a symbolic link"),
             (stat.S_ISREG, "a regular file"))
    return next((text for test, text in kinds if test(mode)), "of an unknown kind")


def read_regular(path, limit):
    """The bytes of the regular file ``path``, at most ``limit`` + 1 of them (so that the caller sees "too large").

    NotRegularFile for anything but a regular file (checked on the opened file, so
    a path swapped after a check is caught too); OSError if it cannot be opened.
    """
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_NOCTTY", 0)
    fd = os.open(path, flags)
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise NotRegularFile(f"{path}: {file_kind(mode)}, not a regular file")
        chunks, left = [], limit + 1
        while left > 0:
            chunk = os.read(fd, min(left, 1 << 20))
            if not chunk:
                break
            chunks.append(chunk)
            left -= len(chunk)
        return b"".join(chunks)
    finally:
        os.close(fd)


def _refuse_declarations(data, where):
    """UnsafeXML if expat sees a DOCTYPE or an entity declaration in ``data``, in whatever encoding it is.

    The byte test in ``parse_xml_bytes`` sees only ASCII-compatible encodings; a
    UTF-16 document would pass it, and ElementTree expands internal entities.
    """
    def refuse(*_args):
        raise UnsafeXML(f"{where}: DOCTYPE/ENTITY declarations are not allowed (entity expansion)")

    parser = expat.ParserCreate()
    parser.StartDoctypeDeclHandler = refuse
    parser.EntityDeclHandler = refuse
    parser.SetParamEntityParsing(expat.XML_PARAM_ENTITY_PARSING_NEVER)
    try:
        parser.Parse(data, True)
    except (expat.ExpatError, ValueError, LookupError) as exc:  # ValueError, LookupError: the declared encoding
        if isinstance(exc, UnsafeXML):
            raise
        raise UnsafeXML(f"{where}: malformed XML: {exc}") from None


def parse_xml_bytes(data, where):
    """Parse ``data`` (bytes) into an Element; ``where`` names the source in errors (UnsafeXML, nothing else)."""
    if len(data) > MAX_XML_BYTES:
        raise UnsafeXML(f"{where}: XML larger than {MAX_XML_BYTES} bytes")
    head = data.upper()
    if b"<!DOCTYPE" in head or b"<!ENTITY" in head:
        raise UnsafeXML(f"{where}: DOCTYPE/ENTITY declarations are not allowed (entity expansion)")
    _refuse_declarations(data, where)
    try:
        root = ET.fromstring(data)
    except (ET.ParseError, ValueError, LookupError) as exc:
        raise UnsafeXML(f"{where}: malformed XML: {exc}") from None
    stack = [(root, 1)]
    while stack:
        el, depth = stack.pop()
        if depth > MAX_DEPTH:
            raise UnsafeXML(f"{where}: XML nested deeper than {MAX_DEPTH} levels")
        stack.extend((child, depth + 1) for child in el)
    return root


def parse_xml_file(path):
    """Parse the regular file ``path`` (``read_regular``) into an Element; UnsafeXML or OSError."""
    return parse_xml_bytes(read_regular(path, MAX_XML_BYTES), str(path))
