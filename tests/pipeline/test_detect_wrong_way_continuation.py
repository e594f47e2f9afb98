"""One wrong-way event per wrong-way driver: a driver lost and picked up again (an id switch, a
gap in its track) continues its event (roadwatch.pipeline.stages.wrong_way), live and batch alike; two
drivers stay two events. Hand-built trajectories on the straight default road (x = arc length s
of every lane, lanes run along +x)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from roadwatch.config import load_config
from roadwatch.pipeline.detect import run_stream
from roadwatch.pipeline.stream import StreamDetector, iter_frames
from roadwatch.recording import Recording
from roadwatch.service.book import EventBook
from tests.pipeline.test_detect_rules import LANE3, LANES, of_type, run_both, scene

DEFAULT = load_config("default")
OFF = replace(DEFAULT, wrong_way=replace(DEFAULT.wrong_way, continue_s=0.0))
V = 30.0  # m/s, the wrong-way drivers' speed (against the lanes: x falls)


def against(x0: float):
    """A driver in lane 3 at x0 (m) at t = 0, driving at V against the lane."""
    return lambda t: (x0 - V * t, np.full(t.shape, LANE3))


def id_switch_scene():
    """One driver: id W1 from 0 to 6 s, W2 from 8 to 19.9 s (the tracker lost it for 2 s)."""
    w = against(800.0)
    return scene({"W1": (w, "CAR", 0.0, 6.0), "W2": (w, "CAR", 8.0, 99.0)})


def test_wrong_way_driver_under_a_new_id_is_one_event_listing_both():
    ev = run_both(id_switch_scene())
    (ww,) = of_type(ev, "wrong_way")
    assert ww.track_ids == ("W1", "W2")
    # the first event's timing is kept: its run began at the second sample (0.1 s, the first
    # with a speed), detected min_s = 1 s later (30 m covered at 30 m/s: min_distance_m); the
    # joined event ends with W2's last sample (19.9 s)
    assert ww.start_time == pytest.approx(0.1)
    assert ww.detected_time == pytest.approx(1.1)
    assert ww.end_time == pytest.approx(19.9)
    assert ww.details["duration_s"] == pytest.approx(19.8)
    assert "continues" not in ww.details
    # W2 is detected at 9.1 s at x = 800 - 273 = 527 m; W1 was last seen at 6.0 s at
    # x = 620 m, carried on at 30 m/s for 3.1 s: 527 m, well within 20 + 3 * 3.1 m
    assert ww.x == pytest.approx(800.0 - V * 1.1, abs=0.5)


def test_without_continuation_the_same_driver_is_raised_twice():
    ev = run_both(id_switch_scene(), OFF)
    assert [e.track_ids for e in of_type(ev, "wrong_way")] == [("W1",), ("W2",)]


def test_a_gap_in_the_same_track_is_one_event():
    # W unseen from 6.0 to 9.0 s: longer than kinematics.max_gap_s (1 s), a new track segment
    # (its wrong-way run restarts at 9.1 s, detected at 10.1 s at x = 497 m; predicted from
    # 6.0 s at 620 m: 620 - 30 * 4.1 = 497 m)
    t = np.round(np.arange(0.0, 20.0, 0.1), 6)
    t = t[~((t > 6.0) & (t < 9.0))]
    x, y = against(800.0)(t)
    rec = Recording.from_columns(t, np.full(len(t), "W"), x, y)
    (ww,) = of_type(run_both(rec), "wrong_way")
    assert ww.track_ids == ("W",)
    assert (ww.detected_time, ww.end_time) == pytest.approx((1.1, 19.9))
    assert [e.detected_time for e in of_type(run_both(rec, OFF), "wrong_way")] == pytest.approx(
        [1.1, 10.1]
    )


def test_two_drivers_far_apart_are_two_events():
    # W2 appears at 8 s at x = 300 m; W1 (last seen at 6.0 s at 620 m) would be at
    # 620 - 30 * 3.1 = 527 m when W2 is detected (9.1 s, x = 300 - 33 = 267 m): 260 m away,
    # far beyond the gate of 20 + 3 * 3.1 = 29.3 m
    ev = run_both(
        scene({"W1": (against(800.0), "CAR", 0.0, 6.0), "W2": (against(540.0), "CAR", 8.0, 99.0)})
    )
    assert [e.track_ids for e in of_type(ev, "wrong_way")] == [("W1",), ("W2",)]


@pytest.mark.parametrize("w1_until", [6.0, 5.0])
def test_two_drivers_seen_at_once_are_two_events(w1_until):
    # W2 drives 15 m behind W1 from 4.0 s (its run from 4.1 s, detected at 5.1 s at 662 m);
    # W1's place predicted from 5.0 s (650 m) is 647 m: within the gate, but W1 is still seen
    # at 5.1 s (until 6.0), or was last seen after W2's run began (until 5.0): two drivers
    rec = scene(
        {"W1": (against(800.0), "CAR", 0.0, w1_until), "W2": (against(815.0), "CAR", 4.0, 99.0)}
    )
    assert [e.track_ids for e in of_type(run_both(rec), "wrong_way")] == [("W1",), ("W2",)]


def test_the_service_sees_the_continued_driver_as_one_incident():
    det = StreamDetector(LANES, DEFAULT)
    book = EventBook("s", keep_s=600)
    changes = []
    for t, cols in iter_frames(id_switch_scene()):
        ids = cols.pop("track_id")
        up = det.push(t, ids, cols.pop("x"), cols.pop("y"), **cols)
        changes += [c for c in book.apply(up, t) if c.event["type"] == "wrong_way"]
    final = [e for e in det.finish() if e.type == "wrong_way"]
    assert len({c.incident.id for c in changes}) == 1
    assert changes[0].change == "confirmed" and changes[0].event["track_ids"] == ["W1"]
    last = changes[-1].event
    assert last["track_ids"] == ["W1", "W2"] and last["detected_time"] == pytest.approx(1.1)
    assert [e.track_ids for e in final] == [("W1", "W2")]
    assert final == [
        e for e in run_stream(id_switch_scene(), LANES, DEFAULT) if e.type == "wrong_way"
    ]


def test_a_wrong_way_driver_that_stops_after_a_jump_in_its_track_is_no_breakdown():
    """W drives against lane 3 at V, brakes at 5 m/s2 from 10 s and stands from 16 s to the end
    (60 s). At 15.5 s one detection lies 10 m off (100 m/s from the last: a jump, which restarts
    its kinematic segment twice). Its wrong-way latch was per segment: the stop it began just
    after is still the driver's, not a breakdown 30 s later."""
    stop_t = 10.0 + V / 5.0

    def w(t):
        tau = np.clip(t - 10.0, 0.0, V / 5.0)
        x = 900.0 - V * np.minimum(t, 10.0) - (V * tau - 2.5 * tau**2)
        return np.where(np.abs(t - 15.5) < 1e-6, x + 10.0, x), np.full(t.shape, LANE3)

    ev = run_both(scene({"W": (w, "CAR", 0.0, 99.0)}, duration=60.0))
    assert [e.track_ids for e in of_type(ev, "wrong_way")] == [("W",)]
    (sv,) = of_type(ev, "standing_vehicle")
    assert sv.start_time >= stop_t - 1.0
    assert not of_type(ev, "breakdown")
