"""DENM (its-client JSON) of service events: cause codes, action id, TimestampIts, position
encoding and the cancellation, checked against values worked out by hand from alerts.md."""

from __future__ import annotations

import pytest

from roadwatch.alerts.denm import denm_message, its_ms


def event(**kw) -> dict:
    ev = {
        "id": "0a1f00000000beef",
        "site": "a9",
        "version": 2,
        "type": "accident",
        "track_ids": ["1", "2"],
        "status": "confirmed",
        "active": True,
        "confidence": 0.9,
        "created_at": "2026-01-01T00:00:00.000Z",
        "updated_at": "2026-01-01T00:00:02.500Z",
        "position": {"lat": 48.2345678, "lon": 11.6012345},
        "details": {},
    }
    ev.update(kw)
    return ev


def test_its_timestamp_is_tai_ms_since_2004():
    # 2004-01-01T00:00:00Z is 0 UTC ms; TAI is 5 leap seconds ahead since 2017
    assert its_ms("2004-01-01T00:00:00Z") == 5000
    # 2026-01-01T00:00:00Z = Unix 1767225600 s
    assert its_ms("2026-01-01T00:00:00.000Z") == 1767225600_000 - 1072915200_000 + 5000


def test_accident_denm():
    m = denm_message(event(), station_id=77)
    assert m["message_type"] == "denm" and m["version"] == "2.3.0"
    assert m["timestamp"] == 1767225602500
    msg = m["message"]
    man = msg["management"]
    assert man["action_id"] == {"originating_station_id": 77, "sequence_number": 0x0A1F}
    assert man["detection_time"] == its_ms("2026-01-01T00:00:00.000Z")
    assert man["reference_time"] == man["detection_time"] + 2500
    assert man["event_position"]["latitude"] == 482345678
    assert man["event_position"]["longitude"] == 116012345
    assert man["station_type"] == 15 and "termination" not in man
    assert msg["situation"] == {
        "information_quality": 6,  # round(0.9 * 7)
        "event_type": {"cause": 2, "subcause": 0},
    }


@pytest.mark.parametrize(
    ("kw", "cause"),
    [
        ({"track_ids": ["1", "2", "3"]}, (2, 1)),
        ({"type": "wrong_way", "track_ids": ["9"]}, (14, 2)),
        ({"type": "breakdown"}, (91, 0)),
        ({"type": "standing_vehicle", "details": {"cause": "accident"}}, (94, 3)),
        ({"type": "standing_vehicle", "details": {"cause": "breakdown"}}, (94, 2)),
        ({"type": "standing_shoulder"}, (94, 0)),
        ({"type": "traffic_jam"}, (1, 0)),
        ({"type": "near_miss"}, (97, 0)),
    ],
)
def test_cause_codes(kw, cause):
    sit = denm_message(event(**kw), station_id=1)["message"]["situation"]["event_type"]
    assert (sit["cause"], sit["subcause"]) == cause


@pytest.mark.parametrize(
    "kw",
    [
        {"status": "candidate"},
        {"status": "withdrawn", "active": False},
        {"type": "speeding"},
        {"position": None},
    ],
)
def test_no_denm(kw):
    assert denm_message(event(**kw), station_id=1) is None


@pytest.mark.parametrize(
    "kw", [{"active": False}, {"operator": {"state": "false_alarm", "at": "x", "note": None}}]
)
def test_cancellation_keeps_action_id(kw):
    live = denm_message(event(), station_id=5)["message"]
    end = denm_message(event(version=3, **kw), station_id=5)["message"]
    assert end["management"]["termination"] == 0
    assert "situation" not in end
    assert end["management"]["action_id"] == live["management"]["action_id"]
    assert end["management"]["detection_time"] == live["management"]["detection_time"]


def test_a_queue_is_a_dangerous_end_of_queue_at_its_current_tail():
    # a jam with a queue: cause 27 (dangerousEndOfQueue), located at the tail the service
    # converted (tail_position), not at the jam's place; each update moves it with the tail
    tail = {"lat": 48.2301234, "lon": 11.5998765}
    m = denm_message(
        event(type="traffic_jam", tail_position=tail, details={"tail_x": 1.0, "tail_y": 2.0}),
        station_id=1,
    )["message"]
    assert (m["situation"]["event_type"]["cause"], m["situation"]["event_type"]["subcause"]) == (
        27,
        0,
    )
    pos = m["management"]["event_position"]
    assert (pos["latitude"], pos["longitude"]) == (482301234, 115998765)
    # a jam without a queue stays a traffic condition at the jam's place
    m = denm_message(event(type="traffic_jam"), station_id=1)["message"]
    assert m["management"]["event_position"]["latitude"] == 482345678
