"""The event book: detector updates -> one incident per event with a version per change (pure,
no server)."""

from __future__ import annotations

import pytest

from roadwatch.errors import InputError
from roadwatch.events import Event
from roadwatch.pipeline.events import Update
from roadwatch.service.book import EventBook, Incident


def up(kind: str, ev: Event) -> Update:
    """The detector's update of ``kind`` for ``ev``."""
    return Update(kind, ev, "test")


def run_ev(
    track: str, start: float, det: float, end: float, typ: str = "standing_vehicle", **details
):
    return Event(
        type=typ,
        track_ids=(track,),
        start_time=start,
        end_time=end,
        x=10.0,
        y=2.0,
        detected_time=det,
        details=details,
    )


def acc(tracks, cand: float, status: str, det: float | None, end: float) -> Event:
    return Event(
        type="accident", track_ids=tuple(tracks), start_time=cand - 0.2, end_time=end, x=5.0, y=5.0,
        detected_time=det if det is not None else cand, status=status,
        candidate_time=cand if status != "confirmed" or (det is not None and det > cand) else None,
    )  # fmt: skip


def test_run_event_raised_then_ended():
    book = EventBook("s", keep_s=600)
    (c1,) = book.apply([up("raised", run_ev("7", 1.0, 3.0, 3.0))], 3.0)
    assert (c1.version, c1.change, c1.event["active"]) == (1, "confirmed", True)
    assert book.apply([], 4.0) == []
    (c2,) = book.apply([up("ended", run_ev("7", 1.0, 3.0, 9.5))], 9.6)
    assert c2.incident.id == c1.incident.id
    assert (c2.version, c2.change, c2.event["active"], c2.event["end_time"]) == (
        2,
        "ended",
        False,
        9.5,
    )


def test_incident_candidate_confirmed_ended_one_id():
    book = EventBook("s", keep_s=600)
    (a,) = book.apply([up("raised", acc(["1", "2"], 10.0, "candidate", None, 10.0))], 10.0)
    (b,) = book.apply([up("confirmed", acc(["1", "2", "3"], 10.0, "confirmed", 10.6, 10.6))], 10.6)
    (c,) = book.apply([up("ended", acc(["1", "2", "3"], 10.0, "confirmed", 10.6, 30.0))], 33.0)
    assert a.incident.id == b.incident.id == c.incident.id
    assert [x.change for x in (a, b, c)] == ["candidate", "confirmed", "ended"]
    assert [x.version for x in (a, b, c)] == [1, 2, 3]
    assert c.event["track_ids"] == ["1", "2", "3"] and not c.event["active"]


def test_two_incidents_in_one_frame_are_two_events():
    book = EventBook("s", keep_s=600)
    ch = book.apply(
        [up("raised", run_ev("1", 0.0, 2.0, 2.0)), up("raised", run_ev("2", 0.0, 2.0, 2.0))], 2.0
    )
    assert len({c.incident.id for c in ch}) == 2


def test_stop_continued_under_new_id_joins_its_incident():
    book = EventBook("s", keep_s=600)
    (first,) = book.apply([up("raised", run_ev("1", 5.0, 7.0, 7.0))], 7.0)
    book.apply([up("ended", run_ev("1", 5.0, 7.0, 20.0))], 20.1)  # track 1 lost at 20 s
    cont = run_ev("2", 5.0, 22.0, 22.0, continues="1", stop_start_s=5.0)
    (ch,) = book.apply([up("raised", cont)], 22.0)
    assert ch.incident.id == first.incident.id
    assert ch.event["track_ids"] == ["1", "2"] and ch.event["active"]
    assert ch.event["detected_time"] == 7.0 and ch.change == "updated"


def test_finish_gives_final_form():
    book = EventBook("s", keep_s=600)
    (c1,) = book.apply([up("raised", run_ev("1", 5.0, 7.0, 7.0))], 7.0)
    (c2,) = book.finish([run_ev("1", 5.0, 7.0, 12.0)], 12.0)
    assert c2.incident.id == c1.incident.id
    assert (c2.change, c2.event["end_time"], c2.event["active"]) == ("ended", 12.0, False)
    assert book.finish([run_ev("1", 5.0, 7.0, 12.0)], 12.0) == []  # nothing changed


def test_operator_transitions():
    book = EventBook("s", keep_s=600)
    (c,) = book.apply([up("raised", run_ev("1", 5.0, 7.0, 7.0))], 7.0)
    inc = c.incident
    ack = book.operator_action(inc, "acknowledged", "on it")
    assert ack.version == 2 and ack.event["operator"]["note"] == "on it"
    with pytest.raises(InputError, match="acknowledged after acknowledged"):
        book.operator_action(inc, "acknowledged", None)
    assert book.operator_action(inc, "false_alarm", None).version == 3
    for state in ("acknowledged", "closed", "false_alarm"):
        with pytest.raises(InputError):
            book.operator_action(inc, state, None)


def test_restore_round_trip():
    book = EventBook("s", keep_s=600)
    (c,) = book.apply([up("raised", run_ev("1", 5.0, 7.0, 7.0))], 7.0)
    inc = c.incident
    row = {
        "id": inc.id, "site": "s", "type": inc.type, "version": inc.version,
        "active": inc.active, "last_t": inc.last_t, "parts": inc.parts_json(), "event": inc.event,
    }  # fmt: skip
    again = EventBook("s", keep_s=600, incidents=[Incident.restore(row)])
    (c2,) = again.apply([up("ended", run_ev("1", 5.0, 7.0, 9.0))], 9.0)
    assert (c2.incident.id, c2.version, c2.change) == (inc.id, 2, "ended")
    assert c2.event["created_at"] == c.event["created_at"]


def test_extend_an_open_incident_to_a_later_frame():
    book = EventBook("s", keep_s=600)
    (c1,) = book.apply([up("raised", run_ev("1", 1.0, 3.0, 3.0))], 3.0)
    c2 = book.extend(c1.incident, 9.0)  # still there at 9 s: seen until then
    assert c2 is not None and (c2.version, c2.change, c2.event["end_time"]) == (2, "updated", 9.0)
    assert c2.event["active"] and c2.event["detected_time"] == 3.0
    assert book.extend(c1.incident, 9.0) is None  # nothing new
    # the detector's end replaces the extended part (its own end time)
    (c3,) = book.apply([up("ended", run_ev("1", 1.0, 3.0, 8.5))], 9.5)
    assert (c3.change, c3.event["end_time"], c3.event["active"]) == ("ended", 8.5, False)
    assert book.extend(c1.incident, 12.0) is None  # ended: no more versions


@pytest.mark.parametrize(
    ("typ", "second_track", "joined"),
    [
        ("standing_shoulder", "7", True),  # its own track back at its place: the same stop
        ("standing_shoulder", "8", False),  # another track: another vehicle's stop
        ("breakdown", "8", True),  # a breakdown at the place of one: the same broken-down car
    ],
)
def test_a_stop_raised_again_at_its_place_is_a_new_version(
    typ: str, second_track: str, joined: bool
) -> None:
    from roadwatch.config import load_config
    from roadwatch.pipeline.stages import join_stops

    cfg = load_config("default")  # standing.rejoin_s 10 s, breakdown.rejoin_s 30 s
    book = EventBook("s", keep_s=600, join=lambda parts: join_stops(parts, cfg))
    (a,) = book.apply([up("raised", run_ev("7", 1.0, 3.0, 3.0, typ))], 3.0)
    (ended,) = book.apply([up("ended", run_ev("7", 1.0, 3.0, 9.0, typ))], 9.5)
    assert ended.change == "ended" and not ended.event["active"]
    (b,) = book.apply([up("raised", run_ev(second_track, 14.0, 16.0, 16.0, typ))], 16.0)
    assert (b.incident.id == a.incident.id) is joined
    if joined:
        assert b.version == 3 and b.event["active"]
        assert b.event["track_ids"] == sorted({"7", second_track})
        assert (b.event["start_time"], b.event["end_time"]) == (1.0, 16.0)
    else:
        assert b.version == 1
