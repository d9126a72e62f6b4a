"""XML safety for the system's files: ``comanip.plant.xmlsafe`` (the one copy, shared with the dcpx reader)."""

from comanip.plant.xmlsafe import (  # noqa: F401 - re-exported
    MAX_DEPTH,
    MAX_XML_BYTES,
    NotRegularFile,
    UnsafeXML,
    __all__,
    file_kind,
    parse_xml_bytes,
    parse_xml_file,
    read_regular,
)
