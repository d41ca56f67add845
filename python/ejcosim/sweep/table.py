"""The results of a sweep on disk: an append-only journal and the Parquet/CSV tables made from it.

- ``results.jsonl``: one JSON line per finished variant, appended and fsync'ed as each result
  arrives (a line is written whole with one ``write`` of an ``O_APPEND`` file; a line cut short by
  a crash is ignored on reading). It is what a resumed sweep reads: a variant found there is not
  run again. Floats are written with ``repr`` and read back exactly.
- ``results.parquet`` and ``results.csv``: the table, one row per variant sorted by variant
  number, rewritten from the journal while the sweep runs (at most every few seconds) and at its
  end, each time to a temporary file renamed over the old one (a reader never sees half a table).
"""

from __future__ import annotations

import csv
import json
import math
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

__all__ = ["Journal", "read_table", "write_tables"]

JOURNAL = "results.jsonl"
PARQUET = "results.parquet"
CSV = "results.csv"


class Journal:
    """The append-only results journal of one sweep (module docstring)."""

    def __init__(self, path: Path, sweep_hash: str) -> None:
        self.path = path
        self.hash = sweep_hash
        #: variant number → row, of every complete line of this sweep read or appended
        self.rows: dict[int, dict[str, Any]] = {}
        self.duplicates = 0  #: lines of a variant already in the journal (0 unless something is wrong)
        if path.is_file():
            for line in path.read_text().splitlines():
                try:
                    row = json.loads(line)
                except json.JSONDecodeError:
                    continue  # a line cut short by a crash
                if row.get("sweep") != sweep_hash:
                    continue
                if row["variant"] in self.rows:
                    self.duplicates += 1
                self.rows[row["variant"]] = row

    def append(self, row: dict[str, Any]) -> None:
        """Record one finished variant durably (one write, then fsync)."""
        row = {"sweep": self.hash, **row}
        data = (json.dumps(row, allow_nan=True) + "\n").encode()
        fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            # a crash may have left a line without its newline: start a new line after it
            if os.fstat(fd).st_size and self._last_byte() != b"\n":
                data = b"\n" + data
            os.write(fd, data)
            os.fsync(fd)
        finally:
            os.close(fd)
        if row["variant"] in self.rows:
            self.duplicates += 1
        self.rows[row["variant"]] = row

    def _last_byte(self) -> bytes:
        with self.path.open("rb") as fh:
            fh.seek(-1, os.SEEK_END)
            return fh.read(1)


def _atomic(path: Path, write: Any) -> None:
    """Write via ``write(tmp_path)`` to a temporary file, fsync it, rename it over ``path``."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    write(tmp)
    fd = os.open(tmp, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
    os.replace(tmp, path)


def _csv_value(x: Any) -> str:
    if isinstance(x, float):
        return "nan" if math.isnan(x) else repr(x)
    if isinstance(x, list):
        return json.dumps(x)
    return str(x)


def write_tables(rows: Iterable[dict[str, Any]], columns: Sequence[str], out: Path) -> tuple[Path, Path]:
    """Write the rows (sorted by variant) as ``results.parquet`` and ``results.csv`` in ``out``,
    each atomically; columns in the given order. Returns both paths."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    rows = sorted(rows, key=lambda r: r["variant"])
    data = {c: [r.get(c) for r in rows] for c in columns}
    arrays = {}
    for c, vals in data.items():
        present = [v for v in vals if v is not None]
        if present and all(isinstance(v, bool) for v in present):
            arrays[c] = pa.array(vals, type=pa.bool_())
        elif present and all(isinstance(v, int) and not isinstance(v, bool) for v in present):
            arrays[c] = pa.array(vals, type=pa.int64())
        elif present and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
            arrays[c] = pa.array([float(v) if v is not None else None for v in vals], type=pa.float64())
        elif present and all(isinstance(v, list) for v in present):
            arrays[c] = pa.array(vals, type=pa.list_(pa.float64()))
        else:
            arrays[c] = pa.array([None if v is None else str(v) for v in vals], type=pa.string())
    table = pa.table(arrays)
    pq_path, csv_path = out / PARQUET, out / CSV
    _atomic(pq_path, lambda p: pq.write_table(table, p))

    def write_csv(p: Path) -> None:
        with p.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(columns)
            for r in rows:
                w.writerow(["" if r.get(c) is None else _csv_value(r.get(c)) for c in columns])

    _atomic(csv_path, write_csv)
    return pq_path, csv_path


def read_table(path: str | os.PathLike[str]) -> dict[str, list[Any]]:
    """A results table (``.parquet`` or a sweep folder) as column → list of values."""
    import pyarrow.parquet as pq

    p = Path(path)
    if p.is_dir():
        p = p / PARQUET
    return pq.read_table(p).to_pydict()
