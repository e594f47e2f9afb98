"""Trajectory tables (contract section 1): CSV and Parquet, one row per object per frame."""

from __future__ import annotations

from pathlib import Path

import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

from roadwatch.errors import InputError
from roadwatch.io.atomic import atomic_path
from roadwatch.io.sniff import read_head
from roadwatch.recording import Recording

PARQUET_MAGIC = b"PAR1"
_TEXT_COLUMNS = {"track_id": pa.string(), "class": pa.string()}


def read_table(path: str | Path) -> Recording:
    """Read a CSV or Parquet trajectory table (chosen by content: Parquet starts with ``PAR1``)."""
    path = Path(path)
    head = read_head(path, len(PARQUET_MAGIC))
    table = _read_parquet(path) if head == PARQUET_MAGIC else _read_csv(path)
    try:
        names = table.column_names  # pyarrow decodes the names lazily
    except UnicodeDecodeError:
        raise InputError("column names are not UTF-8 text", source=path) from None
    for name in _TEXT_COLUMNS:  # Parquet does not check that its strings are UTF-8
        if name in names and pa.types.is_string(table.column(name).type):
            try:
                table.column(name).validate(full=True)
            except pa.ArrowInvalid:
                raise InputError("not UTF-8 text", source=path, field=name) from None
    rec = Recording.from_arrow(table, source=str(path))
    del table
    # the recording holds numpy copies; give the table's buffers back to the system (Arrow's
    # allocator keeps freed memory for reuse: ~90 MiB of 630,000 rows would stay resident)
    pa.default_memory_pool().release_unused()
    return rec


def _read_parquet(path: Path) -> pa.Table:
    # ParquetFile reads one file without pyarrow.dataset (whose import alone costs ~0.1-0.4 s)
    try:
        with pq.ParquetFile(path) as pf:
            return pf.read()
    except (pa.ArrowException, OSError, UnicodeDecodeError) as err:  # (metadata not UTF-8)
        raise InputError(f"not a readable Parquet file ({_first_line(err)})", source=path) from None


def _read_csv(path: Path) -> pa.Table:
    try:
        return pacsv.read_csv(
            path,
            convert_options=pacsv.ConvertOptions(
                column_types=_TEXT_COLUMNS, strings_can_be_null=True
            ),
        )
    except pa.ArrowInvalid as err:
        msg = _first_line(err)
        if "Empty CSV file" in msg:
            raise InputError("empty file", source=path) from None
        raise InputError(f"not a readable CSV table ({msg})", source=path) from None


def write_table(recording: Recording, path: str | Path) -> Path:
    """Write the contract table; ``.parquet`` (or ``.pq``) gives Parquet, anything else CSV."""
    path = Path(path)
    table = recording.to_arrow()
    with atomic_path(path) as tmp:
        if path.suffix.lower() in (".parquet", ".pq"):
            pq.write_table(table, tmp, compression="zstd")
        else:
            pacsv.write_csv(table, tmp)
    return path


def _first_line(err: Exception) -> str:
    return str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
