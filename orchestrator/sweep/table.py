"""The sweep's table: one row per point; its journal while it runs; Parquet (pyarrow) and CSV.

While a sweep runs, each finished point is appended to the journal
``<table stem>.partial.jsonl`` beside the table (a header line, then one JSON
object per point, flushed and fsynced), so a sweep that is interrupted (Ctrl-C,
SIGTERM, a killed command, a lost worker) keeps every point it finished.  When
every point has a row the table is written (to a temporary name, then renamed)
and the journal removed: a table that exists is complete.  ``--resume`` reads
the table and the journal and computes only the points with no row or a failed
one.

Columns: ``point``, the inputs (each axis, then the parameters a derived axis
sets), ``status`` (how the run ended: ok, diverged, failed), ``class`` (stable,
saturated, growing, diverged, failed: ``classes``), ``message``, ``attempts``, every metric (a per-axis pair
[x, y] as ``name_x``, ``name_y``), ``t_end_s``, ``wall_s``, ``worker``,
``worker_pid``, ``worker_points``.  The spec, its fingerprint and the fixed
settings are in the Parquet metadata (key ``comanip.sweep``).
"""

import json
import math
import os
from pathlib import Path

from .classes import point_class

__all__ = ["Journal", "flatten_row", "read_rows", "write_table", "read_table", "paths_for", "TableError",
           "META_KEY", "JOURNAL_VERSION", "BOOKKEEPING"]

META_KEY = b"comanip.sweep"
JOURNAL_VERSION = 1
BOOKKEEPING = ("point", "status", "class", "message", "attempts", "floquet_radius", "t_end_s", "wall_s", "worker",
               "worker_pid", "worker_points")


class TableError(ValueError):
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
    out["class"] = row.get("class") or point_class(row["status"], row.get("metrics"))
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
    """Append-only JSON lines: a header {comanip_sweep, fingerprint, points}, then one row per line."""

    def __init__(self, path, header):
        self.path = Path(path)
        new = not self.path.exists() or self.path.stat().st_size == 0
        self.f = open(self.path, "a")
        if new:
            self._write({"comanip_sweep": JOURNAL_VERSION, **header})

    def _write(self, obj):
        self.f.write(json.dumps(obj, allow_nan=False, default=str) + "\n")
        self.f.flush()
        os.fsync(self.f.fileno())

    def append(self, row):
        self._write({k: _clean(v) for k, v in row.items()})

    def close(self):
        self.f.close()


def read_journal(path):
    """(header, rows) of a journal; a last line cut short by a crash is ignored."""
    path = Path(path)
    header, rows = None, []
    with open(path) as f:
        lines = f.read().split("\n")
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            obj = json.loads(line)
        except json.JSONDecodeError:
            if i >= len(lines) - 2:  # the line being written when the process died
                continue
            raise TableError(f"{path}: line {i + 1} is not JSON") from None
        if header is None:
            if obj.get("comanip_sweep") != JOURNAL_VERSION:
                raise TableError(f"{path}: not a comanip sweep journal (version {JOURNAL_VERSION})")
            header = obj
        else:
            rows.append(obj)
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


def write_table(path, rows, meta, first=(), csv=None):
    """Write the Parquet table (rows sorted by point) atomically, and the CSV beside it if ``csv``."""
    _, pq = _pyarrow()
    rows = sorted(rows, key=lambda r: r["point"])
    table = _arrow_table(rows, meta, first)
    path = Path(path)
    tmp = path.with_name(f"{path.name}.tmp-{os.getpid()}")
    pq.write_table(table, tmp)
    os.replace(tmp, path)
    if csv:
        import pyarrow.csv as pacsv

        tmp = Path(csv).with_name(f"{Path(csv).name}.tmp-{os.getpid()}")
        pacsv.write_csv(table, tmp)
        os.replace(tmp, csv)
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
    return json.loads(raw), table.to_pylist()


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
