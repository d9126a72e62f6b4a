"""Names in messages: shown so that what a terminal prints is what the file holds.

A name from an SSD, an SSV or the command line may hold characters a terminal does not show as
they are: controls, the bidirectional overrides (U+202E turns the rest of a line around) and other
format characters.  ``escaped`` writes those as ``\\uXXXX``; every line ``comanip ssp validate``
and the command line's errors print passes through it.  Two names may also look alike and differ
only by Unicode normalisation ('Café' as one code point or as 'e' and a combining accent):
``normalisation_note`` says so, with both spelled out in ASCII.
"""

import unicodedata

__all__ = ["escaped", "quoted", "spelled_out", "normalisation_note"]

_HIDDEN = {"Cc", "Cf", "Cs", "Co", "Cn", "Zl", "Zp"}  # control, format (bidi), surrogate, private, unassigned


def escaped(text):
    """``text`` with every character a terminal would not show as itself written as \\uXXXX (newline, tab kept)."""
    if text.isprintable():
        return text
    out = []
    for c in text:
        if c in "\n\t" or unicodedata.category(c) not in _HIDDEN:
            out.append(c)
        else:
            out.append(f"\\u{ord(c):04x}" if ord(c) <= 0xFFFF else f"\\U{ord(c):08x}")
    return "".join(out)


def quoted(name):
    """'name' for a message, escaped (``escaped``); a newline or tab in a name is escaped too."""
    return "'" + escaped(str(name)).replace("\n", "\\n").replace("\t", "\\t") + "'"


def spelled_out(name):
    """``name`` in ASCII: every other character as \\xXX, \\uXXXX (so that look-alikes differ visibly)."""
    return str(name).encode("ascii", "backslashreplace").decode("ascii")


def _form(name):
    for form in ("NFC", "NFD"):
        if unicodedata.is_normalized(form, name):
            return form
    return "neither NFC nor NFD"


def normalisation_note(name, names, what="name"):
    """' (the <what> '...' differs from it only by Unicode normalisation: ...)' if one of ``names`` does, else ''."""
    if not isinstance(name, str):
        return ""
    key = unicodedata.normalize("NFC", name)
    for other in names:
        if isinstance(other, str) and other != name and unicodedata.normalize("NFC", other) == key:
            return (f" (the {what} '{spelled_out(other)}' differs from '{spelled_out(name)}' only by Unicode "
                    f"normalisation: {_form(other)} and {_form(name)})")
    return ""
