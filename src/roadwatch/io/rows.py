"""Tables of records (statistics, conflicts) written as CSV or Parquet, atomically.

Columns keep the order given; a float NaN or infinity is written as an empty CSV cell (null in
Parquet), so "not defined" reads back as missing in pandas, R or a spreadsheet.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from roadwatch.errors import InputError
from roadwatch.io.atomic import atomic_path

#: File suffixes :func:`write_rows` writes.
ROW_SUFFIXES: tuple[str, ...] = (".csv", ".parquet")


def _cell(value: Any) -> Any:
    return None if isinstance(value, float) and not math.isfinite(value) else value


def write_rows(rows: Sequence[dict[str, Any]], names: Sequence[str], out: Path) -> None:
    """Write ``rows`` (dicts holding at least ``names``) to ``out`` (``.csv`` or ``.parquet``),
    columns in the order of ``names``; an empty table keeps its header."""
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    suffix = out.suffix.lower()
    if suffix not in ROW_SUFFIXES:
        raise InputError("expected a .csv or .parquet file", source=out)
    columns = {n: [_cell(r[n]) for r in rows] for n in names}
    types = {n: _type(columns[n]) for n in names}
    table = pa.table({n: pa.array(columns[n], type=types[n]) for n in names})
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(out) as tmp:
        if suffix == ".parquet":
            pq.write_table(table, tmp)
        else:
            pacsv.write_csv(table, tmp)


def _type(values: list[Any]) -> Any:
    """The column's Arrow type: int64 / float64 / string by its first non-null value (string
    when all are null)."""
    import pyarrow as pa

    for v in values:
        if v is None:
            continue
        if isinstance(v, bool):
            return pa.bool_()
        if isinstance(v, int):
            return pa.int64()
        if isinstance(v, float):
            return pa.float64()
        return pa.string()
    return pa.string()
