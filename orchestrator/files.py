"""Writing files so that a file that looks complete is complete (standard library only)."""

import os

__all__ = ["write_atomic"]


def write_atomic(path, text):
    """Write ``text`` (str, bytes, or an iterable of bytes pieces) to a temporary name beside ``path``, flush it to
    disk, then rename it into place.

    If anything fails (a full disk, a signal), the temporary file is removed and ``path`` is untouched.
    """
    path = os.fspath(path)
    tmp = f"{path}.tmp-{os.getpid()}"
    try:
        with open(tmp, "w" if isinstance(text, str) else "wb") as f:
            if isinstance(text, (str, bytes, bytearray, memoryview)):
                f.write(text)
            else:
                for piece in text:
                    f.write(piece)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
