"""The one writer of every file comanip writes (standard library only; docs/design.md, "Files comanip writes").

The rule, for every command (run outputs, figures, the sweep's table, CSV and journal, ``ssp pack`` and
``repack``, dcpx files, FMU builds):

* **Temporaries**: a new file is written under a fresh name in the target's own folder, made with
  ``O_CREAT | O_EXCL | O_NOFOLLOW`` (``.<name>.<16 random hex digits>.comanip-tmp``): never a name another
  process can predict and plant a link at, never through a symbolic link.  It is flushed and fsynced,
  then renamed into place (``os.replace``, which replaces a name, never follows it) and the folder fsynced.
  Anything that fails (a full disk, a signal) removes the temporary file; the target is untouched.
* **Targets** (``check_target``): a target must be absent, or a regular file comanip can prove it wrote
  (the caller's ``provable(path)``: a comanip table, an archive comanip packed, ...), or, with
  ``--force``/``--overwrite`` (``replace=True``), a regular file.  A symbolic link, a folder, a FIFO, a
  device or a socket is never replaced: ``WriteRefused`` (a ``UserError``: one line, exit status 2).  The
  target is checked again just before the rename.
* **Locks** (``Lock``): an advisory ``fcntl.flock`` on a lock file (``.comanip.lock`` in an output folder,
  ``.<table>.lock`` beside a sweep's table) for as long as a command writes there; a second writer gets
  ``Busy`` naming the holder's PID (exit 2).  The lock file is removed when the lock is released.
* **OS errors** (``describe``): ENOSPC, EROFS, ENAMETOOLONG, ELOOP, EISDIR, a path too deep for Python
  (RecursionError) are one line naming the file; the command line maps them to exit status 2
  (``comanip.command.exit_status``).
"""

import errno
import fcntl
import os
import secrets
import stat
from pathlib import Path

from .errors import UserError

__all__ = ["write_atomic", "commit", "check_target", "WriteRefused", "Busy", "Lock", "describe", "kind_of",
           "lstat_or_none", "open_append", "remove_if_regular", "make_folder", "remove_folders", "fsync_folder",
           "has_marker", "sha256_of", "TEMP_SUFFIX", "LOCK_NAME"]

TEMP_SUFFIX = ".comanip-tmp"  # .<name>.<random>.comanip-tmp: a temporary file of this module's
LOCK_NAME = ".comanip.lock"  # an output folder's lock file
_NAME_MAX = 255  # bytes of one name on Linux, macOS, Windows
_FLAGS = os.O_CLOEXEC | getattr(os, "O_NOFOLLOW", 0)


class WriteRefused(UserError):
    """A target comanip does not replace: a link, folder, FIFO, device, socket, or a regular file it cannot prove
    it wrote (without --force/--overwrite).  One line naming it."""


class Busy(UserError):
    """Another comanip process holds the lock of an output folder or a table; ``pid``: the holder's."""

    def __init__(self, message, pid=None):
        super().__init__(message)
        self.pid = pid


def describe(exc):
    """One line for an OS error or a RecursionError (a path nested too deeply for Python): its reason only."""
    if isinstance(exc, RecursionError):
        return "too deep (more nested folders or links than comanip follows)"
    if isinstance(exc, OSError):
        return exc.strerror or str(exc)
    return str(exc)


def kind_of(st):
    """'a symbolic link', 'a folder', 'a FIFO', 'a character device', ... of an ``os.stat_result``."""
    mode = st.st_mode
    for test, name in ((stat.S_ISLNK, "a symbolic link"), (stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket"), (stat.S_ISREG, "a regular file")):
        if test(mode):
            return name
    return "not a regular file"


def lstat_or_none(path):
    """``os.lstat(path)``, or None if nothing is there (or a parent is missing or not a folder)."""
    try:
        return os.lstat(path)
    except FileNotFoundError:
        return None
    except NotADirectoryError:
        return None


def check_target(path, *, replace=False, provable=None, why=None):
    """Refuse (WriteRefused) to write ``path`` unless it is absent, a regular file ``provable(path)`` says comanip
    wrote, or (``replace``) any regular file.  ``why``: what a refused regular file is not ('a comanip table')."""
    st = lstat_or_none(path)
    if st is None:
        return
    if not stat.S_ISREG(st.st_mode):
        raise WriteRefused(f"{path}: is {kind_of(st)}: comanip replaces only regular files it wrote; move it or "
                           "give another name")
    if replace or (provable is not None and provable(path)):
        return
    raise WriteRefused(f"{path}: exists and is not {why or 'a file comanip wrote'}: comanip does not replace it; "
                       "move it or give another name")


def make_folder(folder, option):
    """Create ``folder`` and its parents (returns those it made, deepest first); a UserError naming ``option``
    (e.g. '--out X') if it cannot be: a file or a link that leads nowhere on the way, a read-only file system, a
    name too long, a path too deep."""
    folder = Path(folder)
    made = []
    try:
        made = [up for up in (folder, *folder.parents) if str(up) not in ("", ".") and lstat_or_none(up) is None]
        for up in (folder, *folder.parents):
            st = lstat_or_none(up)
            if st is None:
                continue
            if stat.S_ISLNK(st.st_mode) and not up.exists():
                raise UserError(f"{option}: {up}: a symbolic link that leads nowhere (dangling, or a loop)")
            if not up.is_dir():
                raise UserError(f"{option}: {up} is a file, not a folder")
            break
        folder.mkdir(parents=True, exist_ok=True)
    except (OSError, RecursionError) as exc:
        remove_folders(made)
        raise UserError(f"{option}: cannot create the folder: {describe(exc)}") from None
    return made


def remove_folders(made):
    """Remove the folders ``make_folder`` made (deepest first), as long as they are empty."""
    for up in made:
        try:
            os.rmdir(up)
        except OSError:
            break


def _temp_name(target):
    """A fresh, unpredictable name beside ``target`` (within the name-length limit)."""
    token = secrets.token_hex(8)
    base = os.fsencode(target.name)
    room = _NAME_MAX - len(TEMP_SUFFIX) - len(token) - 3
    return target.with_name(f".{os.fsdecode(base[:max(room, 1)]).rstrip(chr(0xFFFD))}.{token}{TEMP_SUFFIX}")


def _create_temp(target):
    """(fd, path) of a new temporary file beside ``target``, made with O_EXCL and O_NOFOLLOW."""
    for _ in range(100):
        tmp = _temp_name(target)
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | _FLAGS, 0o666)
        except FileExistsError:
            continue
        except OSError as exc:
            raise _named(exc, target) from None
        return fd, tmp
    raise FileExistsError(errno.EEXIST, "no fresh temporary name", str(target))


def _named(exc, path):
    """The OS error ``exc`` as if it had been raised for ``path`` (the target, not the temporary name)."""
    return type(exc)(exc.errno, exc.strerror, str(path)) if exc.errno is not None else exc


def fsync_folder(folder):
    """fsync a folder so a rename in it survives a crash (where the platform allows; never fails)."""
    try:
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0) | os.O_CLOEXEC)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _feed(f, data):
    """Write ``data`` into the binary file ``f``: str (UTF-8), bytes, an iterable of bytes, or a callable(f)."""
    if isinstance(data, str):
        f.write(data.encode("utf-8"))
    elif isinstance(data, (bytes, bytearray, memoryview)):
        f.write(data)
    elif callable(data):
        data(f)
    else:
        for piece in data:
            f.write(piece.encode("utf-8") if isinstance(piece, str) else piece)


def write_atomic(path, data, *, replace=True, provable=None, why=None, stage=False):
    """Write ``data`` (str, bytes, an iterable of bytes pieces, or a callable taking the binary file) as ``path``.

    The target rule (``check_target``) is checked before and just before the rename; ``replace=True`` (the
    default, for files inside a folder comanip made for itself) replaces any regular file.  With ``stage``
    the file is only written and fsynced and its temporary path returned (``commit`` renames it later).
    OS errors propagate as OSError naming ``path``; a refused target is WriteRefused.
    """
    path = Path(os.fspath(path))
    check_target(path, replace=replace, provable=provable, why=why)
    fd, tmp = _create_temp(path)
    try:
        with os.fdopen(fd, "wb") as f:
            _feed(f, data)
            f.flush()
            os.fsync(f.fileno())
        if stage:
            return tmp
        commit(tmp, path, replace=replace, provable=provable, why=why)
    except OSError as exc:
        _unlink_quietly(tmp)
        raise _named(exc, path) from None
    except BaseException:
        _unlink_quietly(tmp)
        raise
    return path


def commit(tmp, path, *, replace=True, provable=None, why=None):
    """Rename the temporary file ``tmp`` (``write_atomic(stage=True)``'s) over ``path``, checking it first."""
    path = Path(path)
    check_target(path, replace=replace, provable=provable, why=why)
    os.replace(tmp, path)
    fsync_folder(path.parent if str(path.parent) else ".")
    return path


def _unlink_quietly(path):
    try:
        os.unlink(path)
    except OSError:
        pass


def remove_if_regular(path):
    """Remove ``path`` if it is a regular file (never a link's target, a folder or a device); True if removed."""
    st = lstat_or_none(path)
    if st is None or not stat.S_ISREG(st.st_mode):
        return False
    os.unlink(path)
    return True


def open_append(path, header=None):
    """A binary file object appending to the regular file ``path`` (never through a link).

    ``header`` (bytes): ``path`` must not exist yet; it is created holding ``header`` (written to a temporary
    name and renamed into place, so a journal is never seen without its header), then opened for appending.
    """
    path = Path(path)
    if header is not None:
        write_atomic(path, header, replace=False)
    try:
        fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_NONBLOCK | _FLAGS)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise WriteRefused(f"{path}: is a symbolic link: comanip appends only to regular files it wrote") \
                from None
        raise
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode):
        os.close(fd)
        raise WriteRefused(f"{path}: is {kind_of(st)}: comanip appends only to regular files it wrote")
    return os.fdopen(fd, "ab")


def sha256_of(path, size):
    """SHA-256 (hex) of the regular file ``path`` if it has ``size`` bytes, else None (never follows a link, never
    blocks on a FIFO): how comanip proves a file is one it wrote and recorded."""
    import hashlib

    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | _FLAGS)
    except OSError:
        return None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode) or st.st_size != size:
            return None
        h = hashlib.sha256()
        while True:
            chunk = os.read(fd, 1 << 20)
            if not chunk:
                break
            h.update(chunk)
        return h.hexdigest()
    except OSError:
        return None
    finally:
        os.close(fd)


def has_marker(path, marker, where="tail", size=65536):
    """True if the regular file ``path`` holds ``marker`` (bytes) in its first or last ``size`` bytes (``where``
    'head' or 'tail'); never follows a link, never blocks on a FIFO."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | _FLAGS)
    except OSError:
        return False
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            return False
        if where == "tail" and st.st_size > size:
            os.lseek(fd, st.st_size - size, os.SEEK_SET)
        chunk = os.read(fd, size)
        return marker in chunk
    except OSError:
        return False
    finally:
        os.close(fd)


class Lock:
    """An advisory lock (``fcntl.flock``) on the lock file ``path`` while comanip writes beside it.

    ``acquire`` raises ``Busy`` naming the holder's PID if another process holds it (``what``: how the
    message names the guarded place, e.g. '--out results').  The lock file holds the holder's PID and is
    removed on ``release``; a lock file left by a killed process is taken over (the kernel released its lock).
    """

    def __init__(self, path, what=None):
        self.path = Path(path)
        self.what = what or str(self.path.parent)
        self.fd = None

    def acquire(self):
        for _ in range(100):
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_NONBLOCK | _FLAGS, 0o644)
            except OSError as exc:
                if exc.errno == errno.ELOOP:
                    raise WriteRefused(f"{self.path}: is a symbolic link: not comanip's lock file; move it") from None
                raise UserError(f"{self.what}: cannot write there: {describe(exc)}") from None
            st = os.fstat(fd)
            if not stat.S_ISREG(st.st_mode):
                os.close(fd)
                raise WriteRefused(f"{self.path}: is {kind_of(st)}: not comanip's lock file; move it")
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                pid = _read_pid(fd)
                os.close(fd)
                holder = f"PID {pid}" if pid else "a process whose PID is not recorded yet"
                raise Busy(f"{self.what}: another comanip ({holder}) is writing there: wait for it to finish, or give "
                           "another place", pid) from None
            now = lstat_or_none(self.path)
            if now is None or (now.st_ino, now.st_dev) != (st.st_ino, st.st_dev):
                os.close(fd)  # the holder removed it as we opened it: take the new one
                continue
            if not _read_pid(fd, empty_ok=True):  # a file of the user's that happens to have this name
                os.close(fd)
                raise WriteRefused(f"{self.path}: exists and is not comanip's lock file (a PID): comanip does not "
                                   "replace it; move it")
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)  # at the start: the PID check above moved the offset
            self.fd = fd
            return self
        raise Busy(f"{self.what}: its lock file {self.path} keeps changing: another comanip is writing there")

    def release(self):
        if self.fd is None:
            return
        try:
            os.unlink(self.path)  # still holding the lock: a waiting process sees the name gone and retries
        except OSError:
            pass
        os.close(self.fd)
        self.fd = None

    def __enter__(self):
        return self.acquire()

    def __exit__(self, *exc):
        self.release()


def _read_pid(fd, empty_ok=False):
    """The PID a lock file holds (None if none); with ``empty_ok``, True for an empty file (one just made)."""
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        raw = os.read(fd, 33)
    except OSError:
        return None
    text = raw.decode("ascii", "replace").strip()
    if empty_ok and not raw:
        return True
    return int(text) if text.isdigit() and len(raw) <= 32 else None
