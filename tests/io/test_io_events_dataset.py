"""The merged events dataset: partitioned by type, every field back, atomic replacement."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from roadwatch.events import Event
from roadwatch.io.events_dataset import (
    events_table,
    read_events_dataset,
    utc_date,
    write_events_dataset,
)


def _events() -> list[Event]:
    return [
        Event(
            type="accident",
            track_ids=("a", "b"),
            start_time=1_700_000_000.0,
            end_time=1_700_000_005.5,
            x=10.0,
            y=-2.0,
            detected_time=1_700_000_001.0,
            lane_id="2",
            confidence=0.9,
            sources=("rules",),
            details={"ttc_s": 0.4},
        ),
        Event(
            type="standing_vehicle", track_ids=("c",), start_time=12.0, end_time=40.0, x=3.0, y=4.0
        ),
        Event(
            type="accident",
            track_ids=("d",),
            start_time=5.0,
            end_time=6.0,
            x=0.0,
            y=0.0,
            status="withdrawn",
            candidate_time=5.5,
        ),
    ]


def test_round_trip_partitioned_by_type(tmp_path: Path) -> None:
    ev = _events()
    out = write_events_dataset(
        events_table([("rec1", "/in/r1.bag", ev[:2]), ("rec2", "/in/r2.csv", ev[2:])]),
        tmp_path / "e",
    )
    assert sorted(p.name for p in out.iterdir()) == ["type=accident", "type=standing_vehicle"]
    rows = sorted(read_events_dataset(out).to_pylist(), key=lambda r: r["start_time"])
    assert [r["type"] for r in rows] == ["accident", "standing_vehicle", "accident"]
    first = rows[2]
    assert first["recording"] == "rec1" and first["input"] == "/in/r1.bag"
    assert (
        first["track_ids"] == ["a", "b"]
        and first["lane_id"] == "2"
        and first["sources"] == ["rules"]
    )
    assert json.loads(first["details"]) == {"ttc_s": 0.4}
    assert first["date"] == "2023-11-14"  # 1_700_000_000 s = 2023-11-14 22:13:20 UTC
    assert rows[0]["status"] == "withdrawn" and rows[0]["candidate_time"] == 5.5
    assert (
        rows[0]["date"] is None and rows[1]["details"] is None and rows[1]["detected_time"] is None
    )


def test_replaces_atomically_and_empty(tmp_path: Path) -> None:
    path = write_events_dataset(events_table([("r", "i", _events())]), tmp_path / "e")
    write_events_dataset(events_table([]), path)
    assert read_events_dataset(path).num_rows == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["e"]


@pytest.mark.parametrize(
    ("t", "want"), [(0.0, None), (999_999_999.0, None), (1_000_000_000.0, "2001-09-09")]
)
def test_utc_date(t: float, want: str | None) -> None:
    assert utc_date(t) == want
