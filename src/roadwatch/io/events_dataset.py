"""Events of many recordings as one Parquet dataset, partitioned by event type (hive layout).

``DIR/type=accident/part-0.parquet``, ``DIR/type=breakdown/…``: each row one contract event plus
the recording it came from (``recording`` key, ``input`` path) and its UTC ``date`` where the
clock is Unix time. ``details`` is kept as JSON text. The folder is written beside its final
place and swapped in, so a reader never sees half a dataset.
"""

from __future__ import annotations

import datetime as dt
from collections.abc import Iterable
from pathlib import Path

import orjson
import pyarrow as pa
import pyarrow.dataset as ds

from roadwatch.events import Event
from roadwatch.io.atomic import atomic_dir

#: Times at or above this (s) are taken as Unix time (2001-09-09) and get a calendar date.
UNIX_TIME_MIN_S = 1e9
#: Column the dataset is partitioned by.
PARTITION = "type"

SCHEMA = pa.schema(
    [
        ("recording", pa.string()),
        ("input", pa.string()),
        ("date", pa.string()),
        ("type", pa.string()),
        ("status", pa.string()),
        ("track_ids", pa.list_(pa.string())),
        ("start_time", pa.float64()),
        ("end_time", pa.float64()),
        ("detected_time", pa.float64()),
        ("candidate_time", pa.float64()),
        ("x", pa.float64()),
        ("y", pa.float64()),
        ("lane_id", pa.string()),
        ("confidence", pa.float64()),
        ("sources", pa.list_(pa.string())),
        ("details", pa.string()),
    ]
)


def utc_date(t: float | None) -> str | None:
    """``YYYY-MM-DD`` (UTC) of a Unix time in s; ``None`` for a relative clock."""
    if t is None or t < UNIX_TIME_MIN_S:
        return None
    return dt.datetime.fromtimestamp(t, tz=dt.UTC).date().isoformat()


def events_table(groups: Iterable[tuple[str, str, Iterable[Event]]]) -> pa.Table:
    """One table of ``(recording key, input path, events)`` groups, in :data:`SCHEMA`."""
    cols: dict[str, list] = {name: [] for name in SCHEMA.names}
    for key, source, events in groups:
        for e in events:
            cols["recording"].append(key)
            cols["input"].append(source)
            cols["date"].append(utc_date(e.start_time))
            cols["type"].append(e.type)
            cols["status"].append(e.status)
            cols["track_ids"].append(list(e.track_ids))
            for name in ("start_time", "end_time", "detected_time", "candidate_time", "x", "y"):
                cols[name].append(getattr(e, name))
            cols["lane_id"].append(e.lane_id)
            cols["confidence"].append(e.confidence)
            cols["sources"].append(list(e.sources))
            cols["details"].append(
                orjson.dumps(e.details, option=orjson.OPT_SERIALIZE_NUMPY).decode()
                if e.details
                else None
            )
    return pa.table(cols, schema=SCHEMA)


def write_events_dataset(table: pa.Table, path: str | Path) -> Path:
    """Write ``table`` as a dataset folder partitioned by ``type``, replacing ``path`` atomically."""
    path = Path(path)
    with atomic_dir(path) as tmp:
        if table.num_rows:
            ds.write_dataset(
                table,
                tmp,
                format="parquet",
                partitioning=ds.partitioning(pa.schema([(PARTITION, pa.string())]), flavor="hive"),
                existing_data_behavior="overwrite_or_ignore",
                basename_template="part-{i}.parquet",
            )
    return path


def read_events_dataset(path: str | Path) -> pa.Table:
    """Read the dataset back (all partitions; ``type`` restored as a column), in schema order."""
    path = Path(path)
    if not any(path.rglob("*.parquet")):
        return SCHEMA.empty_table()
    part = ds.partitioning(pa.schema([(PARTITION, pa.string())]), flavor="hive")
    table = ds.dataset(path, format="parquet", partitioning=part).to_table()
    return table.select(SCHEMA.names)
