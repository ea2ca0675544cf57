"""A study's rows as ``results.parquet`` (pyarrow) and ``results.csv``, each written atomically.

A row is a flat dict (the variant's parameters and figures). Columns are the union of the rows'
keys in first-seen order; a column whose values mix numbers and text (``tolerance = ["none",
0.001]``) is written as text, so that every column has one type.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

__all__ = ["columns_of", "write_results_csv", "write_results_parquet"]


def columns_of(rows: Sequence[dict[str, Any]]) -> list[str]:
    """The union of the rows' keys, in first-seen order."""
    cols: dict[str, None] = {}
    for r in rows:
        cols.update(dict.fromkeys(r))
    return list(cols)


def _kind(values: list[Any]) -> str:
    present = [v for v in values if v is not None]
    if not present:
        return "null"
    if all(isinstance(v, bool) for v in present):
        return "bool"
    if all(isinstance(v, int) and not isinstance(v, bool) for v in present):
        return "int"
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
        return "float"
    return "str"


def _as_text(v: Any) -> str | None:
    if v is None:
        return None
    if isinstance(v, float) and math.isfinite(v):
        return repr(v)
    return str(v)


def write_results_parquet(path: str | Path, rows: Sequence[dict[str, Any]]) -> Path:
    """Write ``rows`` as a parquet table (one typed column per key) and return the path."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from checker_cad.io.atomic import atomic_path

    types = {"null": pa.null(), "bool": pa.bool_(), "int": pa.int64(), "float": pa.float64(),
             "str": pa.string()}
    arrays, names = [], []
    for col in columns_of(rows):
        values = [r.get(col) for r in rows]
        kind = _kind(values)
        if kind == "float":
            values = [None if v is None else float(v) for v in values]
        elif kind == "str":
            values = [_as_text(v) for v in values]
        arrays.append(pa.array(values, type=types[kind]))
        names.append(col)
    table = pa.Table.from_arrays(arrays, names=names) if names else pa.table({})
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)
    return Path(path)


def write_results_csv(path: str | Path, rows: Sequence[dict[str, Any]]) -> Path:
    """Write ``rows`` as CSV (empty cells for missing values) and return the path."""
    from checker_cad.io.atomic import atomic_write_text

    cols = columns_of(rows)
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(cols)
    for r in rows:
        w.writerow(["" if r.get(c) is None else _as_text(r.get(c)) for c in cols])
    atomic_write_text(path, buf.getvalue())
    return Path(path)
