"""Writing files so that a file that looks complete is complete (standard library only)."""

import os

__all__ = ["write_atomic"]


def write_atomic(path, text):
    """Write ``text`` to a temporary name beside ``path``, flush it to disk, then rename it into place."""
    path = os.fspath(path)
    tmp = f"{path}.tmp-{os.getpid()}"
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
