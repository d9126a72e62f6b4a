"""The sweep's table: one row per point; its journal while it runs; Parquet (pyarrow) and CSV.

While a sweep runs, each finished point is appended to the journal
``<table stem>.partial.jsonl`` beside the table (a header line, then one JSON
object per point, flushed and fsynced), so a sweep that is interrupted (Ctrl-C,
SIGTERM, a killed command, a lost worker) keeps every point it finished.  When
every point has a row the table is written (to a temporary name, then renamed)
and the journal removed: a table that exists is complete.  Every file goes through
``orchestrator.files`` (docs/design.md, "Files comanip writes"): a table is replaced only
if it is a comanip sweep table (``is_table``), a journal only if it is a comanip journal
(``is_journal``), a CSV only if the table beside it lists it with its size and SHA-256
(``csv_of_table``: the metadata's ``csv``); never a link, folder, FIFO or device.  ``--resume`` reads
the table and the journal and computes only the points with no row or a failed
one.

Columns: ``point``, the inputs (each axis, then the parameters a derived axis
sets), ``status`` (how the run ended: ok, diverged, failed), ``class`` (stable,
saturated, growing, diverged, failed: ``classes``), ``message``, ``attempts``, every metric (a per-axis pair
[x, y] as ``name_x``, ``name_y``), ``t_end_s``, ``wall_s``, ``worker``,
``worker_pid``, ``worker_points``.  The spec, its fingerprint and the fixed
settings are in the Parquet metadata (key ``comanip.sweep``).
"""

import hashlib
import json
import math
import os
import stat
from pathlib import Path

from comanip.plant.errors import Error

from .. import files
from .classes import point_class

__all__ = ["Journal", "flatten_row", "read_rows", "write_table", "read_table", "paths_for", "TableError",
           "is_table", "is_journal", "csv_of_table", "lock_for",
           "META_KEY", "JOURNAL_VERSION", "BOOKKEEPING"]

META_KEY = b"comanip.sweep"
JOURNAL_VERSION = 1
BOOKKEEPING = ("point", "status", "class", "message", "attempts", "floquet_radius", "t_end_s", "wall_s", "worker",
               "worker_pid", "worker_points")


class TableError(Error, ValueError):
    """A table or journal that cannot be read or does not belong to this sweep; the message names the file."""


def paths_for(table):
    """(table, journal, csv) paths of a table path ``X.parquet``."""
    table = Path(table)
    return table, table.with_name(table.stem + ".partial.jsonl"), table.with_suffix(".csv")


def _clean(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def flatten_row(row, inputs):
    """A worker's row and the point's inputs -> one flat {column: value} (metrics spread, non-finite -> None)."""
    out = {"point": row["point"]}
    out.update(inputs)
    out["status"], out["message"], out["attempts"] = row["status"], row.get("message", ""), row.get("attempts", 1)
    out["class"] = row.get("class") or point_class(row["status"], row.get("metrics"), row.get("floquet_radius"))
    for key, value in (row.get("metrics") or {}).items():
        name = key if key not in BOOKKEEPING and key not in inputs else f"metric.{key}"
        if isinstance(value, (list, tuple)):
            suffixes = "xy" if len(value) == 2 else [str(i) for i in range(len(value))]
            for s, v in zip(suffixes, value):
                out[f"{name}_{s}"] = _clean(v)
        elif isinstance(value, dict):
            for k, v in value.items():
                out[f"{name}.{k}"] = _clean(v)
        else:
            out[name] = _clean(value)
    for key in BOOKKEEPING[5:]:
        out[key] = _clean(row.get(key))
    return out


class Journal:
    """Append-only JSON lines: a header {comanip_sweep, fingerprint, points}, then one row per line.

    A new journal (``new``) is created with its header through ``files`` (never over anything but, with
    ``replace``, a comanip journal); an existing one (``--resume``) is appended to only if it is a regular file.
    """

    def __init__(self, path, header, new=True, replace=False):
        self.path = Path(path)
        first = json.dumps({"comanip_sweep": JOURNAL_VERSION, **header}, allow_nan=False, default=str) + "\n"
        if new:
            files.check_target(self.path, provable=is_journal if replace else None, why="a comanip sweep journal")
            files.write_atomic(self.path, first, provable=is_journal if replace else None,
                               replace=False, why="a comanip sweep journal")
        self.f = files.open_append(self.path)

    def _write(self, obj):
        self.f.write((json.dumps(obj, allow_nan=False, default=str) + "\n").encode("utf-8"))
        self.f.flush()
        os.fsync(self.f.fileno())

    def append(self, row):
        self._write({k: _clean(v) for k, v in row.items()})

    def close(self):
        self.f.close()


def _holds(path, read):
    """True if ``path`` is a regular file that ``read`` (read_table or read_journal) accepts."""
    st = files.lstat_or_none(path)
    if st is None or not stat.S_ISREG(st.st_mode):
        return False
    try:
        read(path)
    except TableError:
        return False
    return True


def is_table(path):
    """True if ``path`` is a regular file holding a comanip sweep table (any sweep's)."""
    return _holds(path, read_table)


def is_journal(path):
    """True if ``path`` is a regular file holding a comanip sweep journal (any sweep's)."""
    return _holds(path, read_journal)


def csv_of_table(table, csv):
    """True if the comanip table ``table`` lists the file ``csv`` (its metadata's csv: size and SHA-256) and
    ``csv`` is still exactly that file: the table's own CSV, which a sweep may replace or remove."""
    if not is_table(table):
        return False
    meta, _ = read_table(table)
    rec = meta.get("csv")
    if not (isinstance(rec, dict) and isinstance(rec.get("size"), int) and isinstance(rec.get("sha256"), str)):
        return False
    return files.sha256_of(csv, rec["size"]) == rec["sha256"]


def lock_for(table):
    """The ``files.Lock`` of a table: ``.<table name>.lock`` beside it."""
    table = Path(table)
    return files.Lock(table.with_name(f".{table.name}.lock"), f"--out {table}")


def _point_row(obj):
    """True for a row of a sweep: a JSON object with an integer ``point`` >= 0 and a string ``status``."""
    return (isinstance(obj, dict) and isinstance(obj.get("point"), int) and not isinstance(obj["point"], bool)
            and obj["point"] >= 0 and isinstance(obj.get("status"), str))


def _meta_problem(meta):
    """What is wrong with a journal's header or a table's metadata (None: nothing): the names of its axes (and
    inputs), and of the right types what else the readers take from it (settings, points, spec_path)."""
    axes = meta.get("axes")
    if not (isinstance(axes, list) and axes and all(isinstance(v, str) for v in axes)):
        return "no list of axes"
    inputs = meta.get("inputs", [])
    if not (isinstance(inputs, list) and all(isinstance(v, str) for v in inputs)):
        return "inputs that are not a list of names"
    for key, kind in (("settings", dict), ("points", int), ("spec_path", str)):
        if key in meta and not isinstance(meta[key], kind):
            return f"a {key} that is not a {kind.__name__}"
    return None


def _journal_lines(path):
    """The lines of the journal file (bytes); TableError if it is not a regular file or cannot be read."""
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise TableError(f"{path}: cannot read: {exc.strerror or exc}") from None
    with os.fdopen(fd, "rb") as f:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise TableError(f"{path}: not a regular file")
        return f.read().split(b"\n")


def read_journal(path):
    """(header, rows) of a journal; a last line cut short by a crash is ignored.

    TableError (naming the file and the line) for anything else that is not a journal: not UTF-8, not
    JSON, a header that is not comanip's, a row that is not a JSON object with an integer ``point``
    and a string ``status``.
    """
    path = Path(path)
    header, rows = None, []
    lines = _journal_lines(path)
    last = max((i for i, line in enumerate(lines) if line.strip()), default=-1)
    for i, raw in enumerate(lines):
        if not raw.strip():
            continue
        try:
            obj = json.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, ValueError):
            if i == last:  # the line being written when the process died
                continue
            raise TableError(f"{path}: line {i + 1} is not JSON text (UTF-8): not a comanip sweep journal, or a "
                             "damaged one (--overwrite starts again)") from None
        if header is None:
            if not isinstance(obj, dict) or obj.get("comanip_sweep") != JOURNAL_VERSION:
                raise TableError(f"{path}: line {i + 1}: not a comanip sweep journal (version {JOURNAL_VERSION})")
            problem = _meta_problem(obj)
            if problem:
                raise TableError(f"{path}: line {i + 1}: a journal header with {problem}: a damaged journal")
            header = obj
        elif _point_row(obj):
            rows.append(obj)
        else:
            raise TableError(f"{path}: line {i + 1}: not a row of a sweep (a JSON object with an integer point and "
                             "a status): a damaged journal (--overwrite starts again)")
    if header is None:
        raise TableError(f"{path}: empty journal")
    return header, rows


def _pyarrow():
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:  # pragma: no cover - a dependency
        raise TableError("the sweep's table needs pyarrow: pip install pyarrow") from None
    return pa, pq


def _columns(rows, first=()):
    cols = list(first)
    seen = set(cols)
    for r in rows:
        for k in r:
            if k not in seen:
                seen.add(k)
                cols.append(k)
    return cols


def _arrow_table(rows, meta, first=()):
    pa, _ = _pyarrow()
    cols = _columns(rows, first)
    arrays = []
    for c in cols:
        values = [r.get(c) for r in rows]
        kinds = {type(v) for v in values if v is not None}
        if kinds and kinds <= {int, float} and float in kinds:
            values = [None if v is None else float(v) for v in values]
        elif len(kinds) > 1:
            values = [None if v is None else str(v) for v in values]
        arrays.append(pa.array(values))
    return pa.Table.from_arrays(arrays, names=cols,
                                metadata={META_KEY: json.dumps(meta, default=str).encode()})


def write_table(path, rows, meta, first=(), csv=None, replace_csv=False):
    """Write the Parquet table (rows sorted by point) and the CSV beside it if ``csv``, each atomically.

    The table replaces only a comanip sweep table; the CSV only what ``replace_csv`` says was this table's CSV
    (``csv_of_table``, asked before anything was written).  The CSV is put in place first, then the table that
    lists it (metadata ``csv``: size and SHA-256).
    """
    _, pq = _pyarrow()
    rows = sorted(rows, key=lambda r: r["point"])
    path = Path(path)
    meta = dict(meta)
    if csv:
        import pyarrow as pa
        import pyarrow.csv as pacsv

        sink = pa.BufferOutputStream()
        pacsv.write_csv(_arrow_table(rows, meta, first), sink)
        data = sink.getvalue().to_pybytes()
        meta["csv"] = {"name": Path(csv).name, "size": len(data), "sha256": hashlib.sha256(data).hexdigest()}
        files.check_target(csv, replace=replace_csv, why="the CSV of a comanip table")
    files.check_target(path, provable=is_table, why="a comanip sweep table")
    table = _arrow_table(rows, meta, first)
    if csv:
        files.write_atomic(csv, data, replace=replace_csv, why="the CSV of a comanip table")
    files.write_atomic(path, lambda f: pq.write_table(table, f), replace=False, provable=is_table,
                       why="a comanip sweep table")
    return path


def read_table(path):
    """(meta, rows) of a Parquet table written by ``write_table``."""
    _, pq = _pyarrow()
    path = Path(path)
    try:
        table = pq.read_table(path)
    except Exception as exc:  # pyarrow.ArrowInvalid and friends: not a Parquet file
        raise TableError(f"{path}: not a readable Parquet table ({exc})") from None
    raw = (table.schema.metadata or {}).get(META_KEY)
    if raw is None:
        raise TableError(f"{path}: not a comanip sweep table (no {META_KEY.decode()} metadata)")
    try:
        meta = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, ValueError):
        meta = None
    if not isinstance(meta, dict) or _meta_problem(meta):
        raise TableError(f"{path}: its {META_KEY.decode()} metadata is not a sweep's (a JSON object naming the axes "
                         "and inputs): a damaged table")
    rows = table.to_pylist()
    bad = next((i for i, r in enumerate(rows) if not _point_row(r)), None)
    if bad is not None:
        raise TableError(f"{path}: row {bad} has no integer point and status: a damaged table")
    return meta, rows


def read_rows(path):
    """(meta, rows, complete) of a table (.parquet) or a journal (.partial.jsonl): what the plots read."""
    path = Path(path)
    if not path.exists():
        raise TableError(f"{path}: no such file")
    if path.suffix == ".jsonl":
        header, rows = read_journal(path)
        latest = {}
        for r in rows:
            latest[r["point"]] = r
        return header, [latest[k] for k in sorted(latest)], False
    meta, rows = read_table(path)
    return meta, rows, True
