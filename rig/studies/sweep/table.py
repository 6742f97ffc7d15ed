"""The results table: its columns, ``OUT/results.parquet``, the flushed parts, CSV.

Rows are flushed to ``OUT/parts/part-NNNNN.parquet`` as they arrive (:class:`PartWriter`),
so an interrupted sweep loses nothing finished; :func:`consolidate` merges the parts into
``OUT/results.parquet`` in run order.
"""

from __future__ import annotations

import contextlib
import csv
import os
import time
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from rig.studies.sweep.run import INDEX_COLUMNS, JOINT_COLUMNS
from rig.studies.sweep.spec import Spec

#: Columns that differ between two executions of the same run (excluded when tables are compared).
TIMING_COLUMNS = ("wall_s", "worker")
RESULTS = "results.parquet"
PARTS = "parts"


def columns(spec: Spec) -> list:
    """(name, arrow type name) of every column, in table order."""
    n = spec.robot["n"]
    cols = [
        ("run_id", "int64"),
        ("run_key", "string"),
        ("point", "int64"),
        ("experiment", "string"),
        ("law", "string"),
        ("seed", "int64"),
    ]
    cols += [(f"target_deg[{j}]", "float64") for j in range(n)]
    cols += [(p.name, "float64") for p in spec.parameters if p.name not in {c for c, _ in cols}]
    cols += [("status", "string"), ("message", "string")] + [(c, "float64") for c in INDEX_COLUMNS]
    for name in JOINT_COLUMNS:
        cols += [(f"{name}[{j}]", "float64") for j in range(n)]
    cols += [("gains", "string"), ("wall_s", "float64"), ("worker", "string")]
    return cols


def _write_parquet(rows, cols, path: Path) -> None:
    """``rows`` as a Parquet file of ``cols``, written to a temporary name and moved into place."""
    names = [c for c, _ in cols]
    schema = pa.schema([(c, getattr(pa, t)()) for c, t in cols])
    table = pa.Table.from_pylist([{c: r.get(c) for c in names} for r in rows], schema=schema)
    tmp = path.with_name(path.name + ".tmp")
    pq.write_table(table, tmp)
    os.replace(tmp, path)


def read_table(path) -> list:
    """Rows of a results file (``results.parquet``) or an output folder (table and unmerged parts)."""
    path = Path(path)
    files = []
    if path.is_dir():
        if (path / RESULTS).is_file():
            files.append(path / RESULTS)
        files += sorted((path / PARTS).glob("part-*.parquet")) if (path / PARTS).is_dir() else []
    elif path.is_file():
        files.append(path)
    rows, seen = [], set()
    for f in files:
        for r in pq.read_table(f).to_pylist():
            if r["run_key"] not in seen:
                seen.add(r["run_key"])
                rows.append(r)
    return rows


def write_csv(rows, cols, path: Path) -> None:
    """``rows`` as CSV with a header of ``cols``' names (floats as ``repr``, None as empty)."""
    names = [c for c, _ in cols]
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for r in rows:
            w.writerow(["" if r.get(c) is None else (repr(r[c]) if isinstance(r[c], float) else r[c]) for c in names])


class PartWriter:
    """Rows as they arrive → ``OUT/parts/part-NNNNN.parquet`` (every ``every_rows`` or ``every_s``)."""

    def __init__(self, out: Path, cols, every_rows=200, every_s=15.0):
        self.dir = out / PARTS
        self.dir.mkdir(parents=True, exist_ok=True)
        self.cols = cols
        self.every_rows, self.every_s = every_rows, every_s
        self.buf, self.t = [], time.monotonic()
        existing = [int(p.stem.split("-")[1]) for p in self.dir.glob("part-*.parquet")]
        self.next = max(existing, default=0) + 1

    def add(self, rows) -> None:
        self.buf.extend(rows)
        if len(self.buf) >= self.every_rows or time.monotonic() - self.t >= self.every_s:
            self.flush()

    def flush(self) -> None:
        if self.buf:
            _write_parquet(self.buf, self.cols, self.dir / f"part-{self.next:05d}.parquet")
            self.next += 1
            self.buf = []
        self.t = time.monotonic()


def consolidate(out: Path, spec: Spec, runs) -> list:
    """Merge the table and its parts into ``results.parquet`` (rows in run order); returns the rows.

    Rows of runs that are not in this spec (an earlier, different spec in the same folder)
    are kept after the others, with ``run_id`` null.
    """
    order = {r["run_key"]: r["run_id"] for r in runs}
    rows = read_table(out)
    for r in rows:
        r["run_id"] = order.get(r["run_key"])
    rows.sort(key=lambda r: (r["run_id"] is None, r["run_id"] if r["run_id"] is not None else 0))
    _write_parquet(rows, columns(spec), out / RESULTS)
    parts = out / PARTS
    if parts.is_dir():
        for p in parts.glob("part-*.parquet"):
            p.unlink()
        with contextlib.suppress(OSError):  # not empty: something else was put there
            parts.rmdir()
    return rows
