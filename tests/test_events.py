from __future__ import annotations

import pytest

from roadwatch.errors import InputError
from roadwatch.events import Event

BASE = {
    "type": "accident",
    "track_ids": ["1", "2"],
    "start_time": 1.0,
    "end_time": 2.5,
    "x": 3.0,
    "y": 4.0,
}


def test_round_trip_keeps_optional_fields():
    ev = Event(
        type="near_miss",
        track_ids=("7",),
        start_time=1.0,
        end_time=2.0,
        x=5.0,
        y=6.0,
        detected_time=1.4,
        status="candidate",
        candidate_time=1.2,
        lane_id="2",
        confidence=0.75,
        sources=("rules",),
        details={"ttc_s": 0.4},
    )
    back = Event.from_dict(ev.to_dict())
    assert back == ev
    assert back.details == {"ttc_s": 0.4}


def test_defaults_and_numeric_ids():
    ev = Event.from_dict({**BASE, "track_ids": [1, 2]})
    assert ev.track_ids == ("1", "2")
    assert ev.status == "confirmed"
    assert ev.counts
    assert not Event.from_dict({**BASE, "status": "withdrawn"}).counts


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"type": None}, "type"),
        ({"track_ids": "12"}, "track_ids"),
        ({"start_time": "soon"}, "start_time"),
        ({"end_time": 0.5}, "end_time"),
        ({"x": float("nan")}, "x"),
        ({"status": "maybe"}, "status"),
        ({"confidence": 1.5}, "confidence"),
        ({"details": [1]}, "details"),
    ],
)
def test_bad_event_names_the_key(change, field):
    obj = {**BASE, **change}
    with pytest.raises(InputError) as info:
        Event.from_dict(obj, source="ev.jsonl", row=3)
    assert (info.value.field, info.value.row) == (field, 3)


def test_missing_key():
    obj = dict(BASE)
    del obj["y"]
    with pytest.raises(InputError, match=r"field .y.*missing required key"):
        Event.from_dict(obj)
