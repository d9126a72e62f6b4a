"""The output folder of ``comanip run``: it shows the files of one run, and never loses a file of the user's.

The rule for what a run may remove or replace (docs/design.md, "Files comanip writes"): only a file it can
prove comanip wrote — one listed in the previous run's metrics.json with its size and SHA-256 and unchanged
since (same size, same SHA-256, a regular file) — or a file it wrote itself.  Anything else stays: a file
comanip never wrote, one changed since, one whose record has no hash, a symbolic link, a FIFO, a device.
The previous run's metrics.json is replaced only if it is a comanip run's record (``RECORD``), read as a
regular file of at most ``MAX_RECORD_BYTES``.  Every file goes through ``orchestrator.files`` (O_EXCL
temporaries in the folder, never through a link).

The steps of a run:

* ``check()``: before anything is simulated, the folder can hold results (not a file, not below a
  file, not a dangling symbolic link); nothing in it changes.
* ``claim(names, inputs)``: the names this run may write (metrics.json, each mode's CSV and
  partial CSV, the figures) and the run's input files.  A name that is one of the inputs, or
  that exists and is not provably the previous run's, is a one-line error (exit 2): the run
  would replace a file of the user's.  Nothing is written or removed yet.
* ``create()``: the folder (and its parents) are made and locked (``files.Lock``, ``.comanip.lock``): a
  second run into the same folder meanwhile exits 2 naming this one's PID.
* ``begin()``: once the first FMU set-up has succeeded; the claimed names are checked again.
* ``write(name, data)``: staged (written and fsynced under a temporary name in the folder), recording size
  and SHA-256 for this run's metrics.json.  Nothing the previous run left is touched yet.
* the run's record with its final status (complete, failed, interrupted: ``write(RECORD, ...)``) commits
  the run: the previous metrics.json is removed first, this run's files are renamed into place, the previous
  run's other provable files are removed, and this run's metrics.json is renamed into place last.  So a
  metrics.json always describes the files beside it, and a run whose writing fails (a full disk, a read-only
  folder, a refused name) or that stops before its record keeps the previous run's complete results as
  they were: its staged files are removed (``discard``).
* ``abandon()`` (always, last): discards what was not committed, releases the lock, and removes the folders
  ``create`` made if nothing was committed.
"""

import errno
import hashlib
import json
import os
import re
import stat
from pathlib import Path

from .. import files
from ..errors import UserError

__all__ = ["OutputFolder", "WriteFailed", "FIGURES", "RECORD", "MAX_RECORD_BYTES", "partial_name", "file_record",
           "provable_files"]

FIGURES = ("fig6_estimation.png", "fig7_displacement.png", "fig8_human_force.png", "mass_and_amplification.png")
RECORD = "metrics.json"  # the run's record: its numbers and its provenance (which lists the files it wrote)
MAX_RECORD_BYTES = 64 * 1024 * 1024  # a metrics.json is ~30 KB; a larger one is not comanip's
_RUN_ID = re.compile(r"[0-9a-f]{32}")
_SHA256 = re.compile(r"[0-9a-f]{64}")


def partial_name(name):
    """'es.csv' -> 'es.partial.csv' (the name of a run that stopped early)."""
    p = Path(name)
    return f"{p.stem}.partial{p.suffix or '.csv'}"


def file_record(name, data):
    """{'name', 'size' [bytes], 'sha256'} of the bytes ``data`` written as ``name`` (metrics.json's provenance)."""
    return {"name": name, "size": len(data), "sha256": hashlib.sha256(data).hexdigest()}


class WriteFailed(UserError):
    """A file of the run could not be written (full disk, read-only folder)."""


_describe = files.describe


def _plain(name):
    return (isinstance(name, str) and name not in ("", ".", "..") and "/" not in name and "\0" not in name
            and not (os.altsep and os.altsep in name))


def _lstat(path):
    try:
        return os.lstat(path)
    except OSError as exc:
        if exc.errno in (errno.ENOENT, errno.ENOTDIR, errno.ELOOP):  # nothing there (or not reachable)
            return None
        raise


def _kind(st):
    from ..system.xmlsafe import file_kind

    return file_kind(st.st_mode)


def _read_record(path):
    """The provenance of the comanip metrics.json at ``path``; ValueError (the reason) if it is not one."""
    from ..system.xmlsafe import NotRegularFile, read_regular

    st = _lstat(path)
    if not stat.S_ISREG(st.st_mode):
        raise ValueError(f"{_kind(st)}, not a regular file")
    try:
        data = read_regular(path, MAX_RECORD_BYTES)
    except NotRegularFile as exc:
        raise ValueError(str(exc).rpartition(": ")[2]) from None
    except OSError as exc:
        raise ValueError(f"cannot read it: {_describe(exc)}") from None
    if len(data) > MAX_RECORD_BYTES:
        raise ValueError(f"larger than {MAX_RECORD_BYTES // 2**20} MiB")
    try:
        doc = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, ValueError):
        raise ValueError("not JSON") from None
    prov = doc.get("provenance") if isinstance(doc, dict) else None
    if not (isinstance(prov, dict) and isinstance(prov.get("run_id"), str) and _RUN_ID.fullmatch(prov["run_id"])
            and isinstance(prov.get("comanip"), dict) and isinstance(prov.get("files", []), list)):
        raise ValueError("not the record of a comanip run (no provenance with a run_id)")
    return prov


_sha256_of = files.sha256_of


def provable_files(folder, provenance):
    """{name: record} of the files ``provenance`` lists that are still exactly as that run wrote them."""
    out = {}
    for rec in provenance.get("files") or []:
        if not isinstance(rec, dict):
            continue  # an older record (names only): nothing to prove a file with
        name, size, digest = rec.get("name"), rec.get("size"), rec.get("sha256")
        if (not _plain(name) or name == RECORD or isinstance(size, bool) or not isinstance(size, int)
                or not isinstance(digest, str) or not _SHA256.fullmatch(digest)):
            continue
        if _sha256_of(Path(folder) / name, size) == digest:
            out[name] = rec
    return out


class OutputFolder:
    def __init__(self, path, option="--out", shown=None):
        self.path = Path(path)
        self.option = option
        self.shown = shown if shown is not None else self.path  # what the user gave (--output-file: the file)
        self.written = []  # names this run wrote, in order
        self.records = {}  # name -> file_record of what this run wrote
        self.claimed = None  # names this run may write (claim)
        self.previous = {}  # name -> record: the previous run's files, provably unchanged (claim)
        self.created = []  # folders create() made
        self.begun = False
        self.staged = {}  # name -> its temporary file in the folder, written and fsynced, not yet in place
        self.committed = set()  # names this run has put in place
        self.lock = None  # files.Lock of the folder, from create() to abandon()

    # ------------------------------------------------------------------ before the run
    def check(self):
        """Refuse a path that is a file, lies below one, or is a symbolic link to nothing (nothing is created)."""
        p, shown = self.path, f"{self.option} {self.shown}"
        for folder in (p, *p.parents):
            st = _lstat(folder) if str(folder) not in ("", ".") else None
            if st is None:
                continue
            if stat.S_ISLNK(st.st_mode) and not folder.exists():
                what = "" if folder == p else f"{folder}: "
                raise UserError(f"{shown}: {what}a symbolic link that leads nowhere (dangling, or a loop)")
            if folder.exists() and not folder.is_dir():
                if folder == p:
                    raise UserError(f"{shown}: {p} is a file, not a folder" if p != self.shown else
                                    f"{shown}: is a file, not a folder")
                raise UserError(f"{shown}: {folder} is a file, not a folder")
            if folder.exists():
                break

    def claim(self, names, inputs=()):
        """Refuse the run if writing ``names`` in the folder could lose a file of the user's (module doc).

        ``inputs``: (how the run names it, path) of every file the run reads (system, parameter sets, FMUs).
        """
        self.claimed = list(dict.fromkeys([RECORD, *names]))
        shown = f"{self.option} {self.shown}"
        for name in self.claimed:
            target = self.path / name
            for what, path in inputs:
                if _same_file(target, path):
                    raise UserError(f"{shown}: {target} is this run's input ({what}): give another output file")
        self.previous = self._previous_files(shown)
        for name in self.claimed:
            target = self.path / name
            st = _lstat(target)
            if st is None or name == RECORD or name in self.previous:
                continue
            if not stat.S_ISREG(st.st_mode):
                why = f"is {_kind(st)}"
            else:
                why = "is not a file of the previous comanip run (not in its metrics.json with this size and SHA-256)"
            raise UserError(f"{shown}: {target} {why}: comanip does not replace it; move it or give another folder")

    def _previous_files(self, shown):
        """{name: record} of the previous run's provable files; UserError if its metrics.json is not comanip's."""
        record = self.path / RECORD
        if _lstat(record) is None:
            return {}
        try:
            provenance = _read_record(record)
        except ValueError as exc:
            raise UserError(f"{shown}: {record} is {exc}: comanip does not replace it; move it or give another "
                            "folder") from None
        return provable_files(self.path, provenance)

    def create(self):
        """Create the folder (and its parents) and lock it (``files.Lock``): a second run there exits 2."""
        missing = [p for p in (self.path, *self.path.parents) if _lstat(p) is None]
        try:
            self.path.mkdir(parents=True, exist_ok=True)
            self.created = missing
            self.lock = files.Lock(self.path / files.LOCK_NAME, f"{self.option} {self.shown}").acquire()
        except (OSError, RecursionError) as exc:
            self.abandon()
            raise UserError(f"{self.option} {self.shown}: cannot write there: {_describe(exc)}") from None
        except UserError:
            self.abandon()
            raise

    def abandon(self):
        """After a run (always): remove what was staged and not committed, release the lock, and remove the
        folders ``create`` made if this run left nothing in them."""
        self.discard()
        lock, self.lock = getattr(self, "lock", None), None
        if lock is not None:
            lock.release()
        if self.committed:
            return
        for folder in self.created:
            try:
                folder.rmdir()
            except OSError:
                break
        self.created = []

    # ------------------------------------------------------------------ the run
    def begin(self):
        """Once the first FMU set-up has succeeded: check again that no claimed name appeared meanwhile."""
        if self.begun:
            return
        self.begun = True
        shown = f"{self.option} {self.shown}"
        current = self._previous_files(shown)  # again: the folder may have changed since claim()
        for name in self.claimed or ():
            st = _lstat(self.path / name)
            if st is not None and name != RECORD and name not in current:
                raise UserError(f"{shown}: {self.path / name} appeared during the set-up and is not comanip's: "
                                "comanip does not replace it")

    def write(self, name, data):
        """Stage ``data`` (str, bytes, or an iterable of bytes pieces) as ``name``, recording its size and SHA-256;
        the record (``RECORD``) with a final status commits the run (module doc).  A failure removes what this
        run staged and leaves the folder as it was (WriteFailed)."""
        target = self.path / name
        if self.claimed is not None and name not in self.claimed:
            raise ValueError(f"{name}: not a name this run claimed")  # a programming error, never the user's
        if name not in self.written and name != RECORD and _lstat(target) is not None and name not in self.previous:
            self.discard()
            raise WriteFailed(f"{target}: appeared during the run and is not this run's: not replaced (this run's "
                              "files were removed)")
        if isinstance(data, str):
            data = data.encode("utf-8")
        pieces = [data] if isinstance(data, (bytes, bytearray, memoryview)) else data
        digest, size = hashlib.sha256(), 0
        kept = bytearray() if name == RECORD else None

        def hashed():
            nonlocal size
            for piece in pieces:
                digest.update(piece)
                size += len(piece)
                if kept is not None:
                    kept.extend(piece)
                yield piece

        try:
            tmp = files.write_atomic(target, hashed(), replace=True, stage=True)
        except (OSError, RecursionError) as exc:
            self.discard()
            raise WriteFailed(f"{target}: cannot write: {_describe(exc)} (this run's files were removed)") from None
        except UserError as exc:
            self.discard()
            raise WriteFailed(f"{exc} (this run's files were removed)") from None
        if name in self.staged:
            _unlink(self.staged[name])
        self.staged[name] = tmp
        if name not in self.written:
            self.written.append(name)
        self.records[name] = {"name": name, "size": size, "sha256": digest.hexdigest()}
        if kept is not None and _final(kept):
            self.commit()
        return target

    def commit(self):
        """Put this run's staged files in place of the previous run's, its metrics.json last (module doc)."""
        shown = f"{self.option} {self.shown}"
        try:
            current = self._previous_files(shown)
            for name in self.staged:  # a name of the user's that appeared meanwhile stays
                st = _lstat(self.path / name)
                if name != RECORD and st is not None and name not in current and name not in self.committed:
                    raise WriteFailed(f"{self.path / name}: appeared during the run and is not this run's: not "
                                      "replaced (this run's files were removed)")
            if _lstat(self.path / RECORD) is not None and RECORD not in self.committed:
                os.unlink(self.path / RECORD)  # the previous record first: it must not describe files now gone
            for name, tmp in list(self.staged.items()):
                if name != RECORD:
                    os.replace(tmp, self.path / name)
                    self.committed.add(name)
                    del self.staged[name]
            for name, rec in current.items():  # the previous run's files this run did not write
                if name not in self.committed and _sha256_of(self.path / name, rec["size"]) == rec["sha256"]:
                    os.unlink(self.path / name)
            os.replace(self.staged.pop(RECORD), self.path / RECORD)
            self.committed.add(RECORD)
            files.fsync_folder(self.path)
        except (OSError, RecursionError) as exc:
            self.discard()
            raise WriteFailed(f"{self.path}: cannot put this run's files in place: {_describe(exc)}") from None
        except UserError:
            self.discard()
            raise
        self.previous = {}

    def file_records(self):
        """[file_record] of this run's files but metrics.json, in the order written (for its provenance)."""
        return [self.records[n] for n in self.written if n != RECORD]

    def discard(self):
        """Remove every file this run staged and did not commit (the folder keeps what it held)."""
        for tmp in self.staged.values():
            _unlink(tmp)
        self.staged = {}
        self.written = [n for n in self.written if n in self.committed]
        self.records = {n: r for n, r in self.records.items() if n in self.committed}


def _final(record):
    """True if the metrics.json text ``record`` (bytes) has a final status: its run is over."""
    try:
        status = json.loads(bytes(record).decode("utf-8")).get("provenance", {}).get("status")
    except (ValueError, AttributeError):
        return False
    return status in ("complete", "failed", "interrupted")


def _unlink(path):
    try:
        os.unlink(path)
    except OSError:
        pass


def _same_file(target, path):
    """True if ``target`` (may not exist) and ``path`` are one file (or would be: the same resolved path)."""
    try:
        if os.path.exists(target) and os.path.exists(path):
            return os.path.samefile(target, path)
        return os.path.realpath(target) == os.path.realpath(path)
    except OSError:
        return False
