from __future__ import annotations

import json

import pytest

from roadwatch.errors import InputError
from roadwatch.events import Event
from roadwatch.io.events import read_events, write_events


def test_round_trip(tmp_path):
    events = [
        Event(
            type="accident",
            track_ids=("1", "2"),
            start_time=10.0,
            end_time=30.0,
            x=5.0,
            y=-1.5,
            detected_time=10.4,
            confidence=0.9,
        ),
        Event(
            type="breakdown",
            track_ids=("3",),
            start_time=1.0,
            end_time=2.0,
            x=0.0,
            y=0.0,
            status="withdrawn",
        ),
    ]
    path = write_events(tmp_path / "e.jsonl", events)
    assert read_events(path) == events
    assert len(path.read_text().splitlines()) == 2


def test_empty_and_blank_lines(tmp_path):
    path = tmp_path / "e.jsonl"
    path.write_text("\n\n")
    assert read_events(path) == []


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ('{"type": "accident"\n', "row 1: not valid JSON"),
        ("\n[1, 2]\n", "row 2: expected a JSON object"),
    ],
)
def test_bad_lines_are_named(tmp_path, text, fragment):
    path = tmp_path / "e.jsonl"
    path.write_text(text)
    with pytest.raises(InputError, match=fragment):
        read_events(path)


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="cannot read events file"):
        read_events(tmp_path / "nope.jsonl")


def test_events_get_lat_lon_with_a_georeference(tmp_path):
    from roadwatch.road.georef import Georeference

    ev = Event(type="accident", track_ids=("1",), start_time=0.0, end_time=1.0, x=0.0, y=1000.0)
    ref = Georeference.local(48.25, 11.65)
    path = write_events(tmp_path / "e.jsonl", [ev], georef=ref)
    obj = json.loads(path.read_text())
    # 1000 m north of the origin: 1000 / 111 200 m per degree of latitude further north
    assert obj["lat"] == pytest.approx(48.25 + 1000.0 / 111_200.0, abs=1e-4)
    assert obj["lon"] == pytest.approx(11.65, abs=1e-7)
    assert read_events(path) == [ev]  # lat / lon are extra keys: reading ignores them
    plain = json.loads(write_events(tmp_path / "p.jsonl", [ev]).read_text())
    assert "lat" not in plain and "lon" not in plain
