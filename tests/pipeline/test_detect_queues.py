"""Stops and queues (issue 11): a creeping queue behind a wreck is no breakdown, an unexplained
stop is one after ``breakdown.min_s``, a wrong-way driver's stop is its own; the queue's
``traffic_jam`` kept current (live updates, rate-limited, and the same final values in batch);
standing vehicles' live causes. Hand-built scenes on ``straight_road()`` at 10 Hz (see
``test_detect_rules``); ``run_both`` checks that batch and stream give identical final events."""

from __future__ import annotations

import numpy as np
import pytest
from test_detect_rules import (
    DEFAULT,
    LANE1,
    LANE2,
    LANE3,
    LANES,
    mover,
    of_type,
    run_both,
    scene,
    still,
)

from roadwatch.pipeline.stream import StreamDetector, iter_frames

# lanes 2 and 3 flow at 30 m/s (20 cars, 50 m apart, wrapping at 1000 m) for the whole scene
FLOW = {f"f{k}": (mover(k * 50, 30.0, LANE2 if k % 2 else LANE3), "CAR", 0, 999) for k in range(20)}
CAR_LEN = 4.6  # default CAR box length (m)
SPACING = CAR_LEN + 3.0  # queued cars: centres 7.6 m apart (3 m bumper gaps)


def live_updates(rec, cfg=DEFAULT):
    """Every update the stream returns (frame by frame, :class:`Update` values) and its final
    events."""
    det = StreamDetector(LANES, cfg)
    ups = []
    for t, cols in iter_frames(rec):
        ids = cols.pop("track_id")
        ups += det.push(t, ids, cols.pop("x"), cols.pop("y"), **cols)
    return ups, det.finish()


def test_a_creeping_queue_behind_a_wreck_is_no_breakdown():
    # B (25 m/s from 100 m) hits A standing at 300 m in lane 1 at (300 - 4.6 - 100) / 25 =
    # 7.82 s; both stand for the rest of the 70 s. Behind the wreck a queue: Q1 stands 8 m
    # behind B and creeps 5 m at 2.5 m/s at 40 s; Q2 12 m behind Q1 (a merge gap), Q3 15 m
    # behind Q2 creeps 5 m at 2 m/s at 25 s; Q4-Q6 10 m apart behind it (Q5 creeps 5 m at
    # 30 s), more than scene_radius_m (60 m) from the wreck. They are seen from 10 s (after the
    # crash) and stand 60 s while lanes 2 and 3 flow.
    contact = 300 - CAR_LEN

    def b(t):
        return np.minimum(100 + 25 * t, contact), np.full(t.shape, LANE1)

    def creep(x0, t0, v):
        return lambda t: (np.clip(x0 + v * (t - t0), x0, x0 + 5.0), np.full(t.shape, LANE1))

    q1 = contact - CAR_LEN - 8.0
    q2 = q1 - CAR_LEN - 12.0
    q3 = q2 - CAR_LEN - 15.0
    q4, q5, q6 = (q3 - k * (CAR_LEN + 10.0) for k in (1, 2, 3))  # 232.0, 217.4, 202.8
    assert (300 + contact) / 2 - q4 > DEFAULT.accident.scene_radius_m
    tracks = {
        **FLOW,
        "A": (still(300, LANE1), "CAR", 0, 99),
        "B": (b, "CAR", 0, 99),
        "Q1": (creep(q1, 40.0, 2.5), "CAR", 10, 99),
        "Q2": (still(q2, LANE1), "CAR", 10, 99),
        "Q3": (creep(q3, 25.0, 2.0), "CAR", 10, 99),
        "Q4": (still(q4, LANE1), "CAR", 10, 99),
        "Q5": (creep(q5, 30.0, 2.5), "CAR", 10, 99),
        "Q6": (still(q6, LANE1), "CAR", 10, 99),
    }
    rec = scene(tracks, 70.0)
    ev = run_both(rec)
    assert [e.track_ids for e in of_type(ev, "accident")] == [("A", "B")]
    assert of_type(ev, "breakdown") == []
    # the queue stands 60 s: nothing but what is ahead of it explains that (with no reach of
    # the queue explanation, Q4-Q6, beyond the accident's scene, become breakdowns)
    blind = run_both(rec, DEFAULT.with_(standing={"queue_gap_m": 0.0}))
    assert sorted(e.track_ids[0] for e in of_type(blind, "breakdown")) == ["Q4", "Q5", "Q6"]


@pytest.mark.parametrize("min_s", [30.0, 20.0])
def test_an_unexplained_stop_is_a_breakdown_after_the_configured_time(min_s):
    # S stands in lane 1 at 500 m from the start (its speed known from the second sample,
    # 0.1 s) with nothing ahead while lanes 2 and 3 flow: a breakdown min_s after 0.1 s
    cfg = DEFAULT.with_(breakdown={"min_s": min_s})
    ev = run_both(scene({**FLOW, "S": (still(500, LANE1), "CAR", 0, 99)}, 45.0), cfg)
    (bd,) = of_type(ev, "breakdown")
    assert bd.track_ids == ("S",)
    assert (bd.start_time, bd.detected_time) == pytest.approx((0.1, 0.1 + min_s))


def test_a_wrong_way_driver_that_stops_is_no_breakdown():
    # W drives against lane 3 (-x) at 20 m/s from 900 m and stops at 500 m (20 s), standing
    # for 40 s more: one wrong-way event, a standing vehicle, no breakdown
    def w(t):
        return np.maximum(900.0 - 20.0 * t, 500.0), np.full(t.shape, LANE3)

    flow = {k: v for k, v in FLOW.items() if int(k[1:]) % 2}  # lane 2 flows
    ev = run_both(scene({**flow, "W": (w, "CAR", 0, 99)}, 60.0))
    assert [e.track_ids for e in of_type(ev, "wrong_way")] == [("W",)]
    assert [e.track_ids for e in of_type(ev, "standing_vehicle")] == [("W",)]
    assert of_type(ev, "breakdown") == []
    # without the wrong-way rule, its 40 s stop is an unexplained one
    ev = run_both(scene({**flow, "W": (w, "CAR", 0, 99)}, 60.0),
                  DEFAULT.with_(wrong_way={"enabled": False}))  # fmt: skip
    assert [e.track_ids for e in of_type(ev, "breakdown")] == [("W",)]


def growing_queue(n: int = 20, every_s: float = 5.0, duration: float = 130.0):
    """B broken down in lane 1 at 600 m from the start; queued car k (1..n) appears standing
    at 600 - 7.6 k m at k * every_s s: the tail moves 7.6 m upstream every ``every_s``."""
    queue = {
        f"q{k:02d}": (still(600 - SPACING * k, LANE1), "CAR", k * every_s, 999)
        for k in range(1, n + 1)
    }
    return scene({**FLOW, "B": (still(600, LANE1), "CAR", 0, 999), **queue}, duration)


def tail_x(k: int) -> float:
    return 600 - SPACING * k


def test_the_jam_tail_moving_upstream_is_kept_current():
    # car k stands (speed known) from 5 k + 0.1 s and is queued at once (a standing car 3 m
    # ahead): 5 wait from 25.1 s, so the jam is held 30 s later, at 55.1 s, with 11 waiting
    rec = growing_queue()
    ev = run_both(rec)
    (jam,) = of_type(ev, "traffic_jam")
    assert (jam.start_time, jam.detected_time) == pytest.approx((25.1, 55.1))
    # final: the queue at the end (all 20 wait, tail at car 20, head at car 1)
    d = jam.details
    assert d["vehicles_waiting"] == 20
    assert (d["tail_x"], d["tail_y"]) == pytest.approx((tail_x(20), LANE1))
    assert (d["head_x"], d["head_y"]) == pytest.approx((tail_x(1), LANE1))
    assert d["queue_length_m"] == pytest.approx(19 * SPACING)
    assert d["cause"] == "breakdown" and "update" not in d
    # live: raised at 55.1 s with 11 waiting; default limits (>= 5 s apart; 3 more waiting or
    # the tail 20 m further): 14 waiting at 70.1 s (tail 22.8 m further), 17 at 85.1, 20 at
    # 100.1 s; then nothing changes, so the 60 s heartbeat sends nothing (the end comes with
    # finish(): the input ends at 129.9 s)
    ups, final = live_updates(rec)
    jams = [u for u in ups if u.event.type == "traffic_jam"]
    assert [u.kind for u in jams] == ["raised", "updated", "updated", "updated"]
    assert [u.reason for u in jams[1:]] == ["vehicles waiting changed by 3"] * 3
    raised, *updates = (u.event for u in jams)
    assert raised.details["vehicles_waiting"] == 11
    assert raised.details["tail_x"] == pytest.approx(tail_x(11))
    assert [e.end_time for e in updates] == pytest.approx([70.1, 85.1, 100.1])
    assert [e.details["vehicles_waiting"] for e in updates] == [14, 17, 20]
    assert [e.details["tail_x"] for e in updates] == pytest.approx([tail_x(14), tail_x(17),
                                                                     tail_x(20)])  # fmt: skip
    # an update is the same event (type, tracks, start, detection, place) at a new time
    for e in updates:
        assert (e.track_ids, e.start_time, e.detected_time, e.x, e.y) == (
            raised.track_ids, raised.start_time, raised.detected_time, raised.x, raised.y)  # fmt: skip
    (fj,) = of_type(final, "traffic_jam")
    assert fj.to_dict() == jam.to_dict()
    assert fj.end_time == pytest.approx(129.9) and fj.details["tail_x"] == updates[-1].details[
        "tail_x"]  # fmt: skip


@pytest.mark.parametrize(
    ("limits", "expect"),
    [
        # any change, at most every 7.45 s: 62.6 (car 12 came at 60.1), 70.1, ..., 100.1 (car
        # 20); after it nothing changes
        ({"update_min_s": 7.45, "update_vehicles": 1, "update_tail_m": 0.0},
         [62.6, 70.1, 77.6, 85.1, 92.6, 100.1]),
        # no limit: every arrival from 60.1 to 100.1 s
        ({"update_min_s": 0.0, "update_vehicles": 1, "update_tail_m": 0.0},
         [60.1 + 5 * k for k in range(9)]),
        # only the tail, 30 m (4 cars): 75.1 (car 15), 95.1 (car 19)
        ({"update_min_s": 0.0, "update_vehicles": 0, "update_tail_m": 30.0,
          "update_every_s": 0.0}, [75.1, 95.1]),
        # only the heartbeat, 19.95 s, when something changed: the first frames after 75.05,
        # 95.05 and 115.05 s (car 20 came at 100.1 s); at 135 s the recording has ended
        ({"update_min_s": 0.0, "update_vehicles": 0, "update_tail_m": 0.0,
          "update_every_s": 19.95}, [75.1, 95.1, 115.1]),
    ],
)  # fmt: skip
def test_jam_updates_are_rate_limited(limits, expect):
    cfg = DEFAULT.with_(traffic_jam=limits)
    ups, final = live_updates(growing_queue(), cfg)
    times = [u.event.end_time for u in ups if u.event.type == "traffic_jam" and u.kind == "updated"]
    assert times == pytest.approx(expect)
    # the limits change what is sent live, never the final event
    assert [e.to_dict() for e in of_type(final, "traffic_jam")] == [
        e.to_dict() for e in of_type(run_both(growing_queue()), "traffic_jam")
    ]


def test_standing_vehicle_live_updates_carry_the_cause():
    # B broken down (as above, no queue): raised as a standing vehicle at 2.1 s (0.1 s + 2 s)
    # with an unknown cause; at 30.1 s its stop becomes a breakdown and the standing vehicle is
    # updated with the cause the final event has
    ups, final = live_updates(scene({**FLOW, "B": (still(600, LANE1), "CAR", 0, 99)}, 40.0))
    sv = [u.event for u in ups if u.event.type == "standing_vehicle"]
    kinds = [(u.kind, u.reason) for u in ups if u.event.type == "standing_vehicle"]
    assert kinds == [("raised", "its condition held 2 s"), ("updated", "cause: breakdown")]
    assert [(e.detected_time, e.end_time) for e in sv] == [(2.1, 2.1), (2.1, 30.1)]
    assert [e.details["cause"] for e in sv] == ["unknown", "breakdown"]
    link = {"type": "breakdown", "start_time": 0.1, "track_ids": ["B"]}
    assert sv[1].details["cause_event"] == link
    (f,) = of_type(final, "standing_vehicle")
    assert (f.details["cause"], f.details["cause_event"]) == ("breakdown", link)


# -- a lane closed at a fixed place the sensors do not see (pipeline.blocked)
CLOSE_X = 590.0  # where lane 1's queue head waits before an invisible closure (m)
LANE3_FLOW = {k: v for k, v in FLOW.items() if not int(k[1:]) % 2}  # lane 3 only flows


def merger(x_wait: float, t_up: float, t_leave: float):
    """Stands in lane 1 at ``x_wait - SPACING`` (queued) until ``t_up``, creeps 7.6 m at 2 m/s
    (below the 2.5 m/s leave speed: still stopped) to ``x_wait``, stands there and at
    ``t_leave`` merges into lane 2: 3 m/s along, 1.5 m/s across (12 km/h, a slow head), over the
    lane boundary at y = 7.25 after (7.25 - 5.375) / 1.5 = 1.25 s, then on in lane 2."""

    def at(t):
        return np.clip(x_wait - SPACING + 2.0 * (t - t_up), x_wait - SPACING, x_wait)

    def fn(t):
        x = np.where(t >= t_leave, at(np.float64(t_leave)) + 3.0 * (t - t_leave), at(t))
        y = np.clip(LANE1 + 1.5 * (t - t_leave), LANE1, LANE2)
        return x, y

    return fn


def closure_scene(block_memory_s: float | None = None):
    """H0 stands at the closure from 0 s and merges at 20 s; H1 queues behind it from 10 s,
    moves up at 20 s and merges at 60 s; H2 queues behind H1 from 30 s, moves up at 60 s and
    merges at 100 s. Each track ends 4 s after it merges; lane 3 flows throughout."""
    tracks = {
        **LANE3_FLOW,
        "H0": (merger(CLOSE_X, -10.0, 20.0), "CAR", 0, 24),
        "H1": (merger(CLOSE_X, 20.0, 60.0), "CAR", 10, 64),
        "H2": (merger(CLOSE_X, 60.0, 100.0), "CAR", 30, 104),
    }
    cfg = DEFAULT
    if block_memory_s is not None:
        cfg = DEFAULT.with_(standing={"block_memory_s": block_memory_s})
    return run_both(scene(tracks, 110.0), cfg)


def test_a_closure_queue_is_no_breakdown():
    # H1 (H2) sees H0 (H1) ahead in lane 1 until its last sample there at 21.2 s (61.2 s);
    # then it waits with nothing visible ahead until 60 s (100 s): 38.8 s, more than the 30 s
    # of breakdown.min_s. But H0 (H1) left lane 1 as a slow head from 590 m + 3 x 1.2 = 593.6 m
    # (its last sample in lane 1), 3.6 m ahead of where H1 (H2) waits: a blocked point ahead
    ev = closure_scene()
    assert of_type(ev, "breakdown") == []
    assert of_type(ev, "accident") == []
    # without blocked points, both waits are breakdowns 30 s after that last sample
    blind = closure_scene(block_memory_s=0.0)
    bds = sorted(of_type(blind, "breakdown"), key=lambda e: e.detected_time)
    assert [e.track_ids for e in bds] == [("H1",), ("H2",)]
    assert [e.detected_time for e in bds] == pytest.approx([51.2, 91.2])


def test_a_broken_down_vehicle_at_the_head_of_its_queue_is_still_a_breakdown():
    # B stands at the head of lane 1 (590 m) from the start (speed known from 0.1 s); Q1
    # queues behind it at 590 - 2 x 7.6 = 574.8 m (a 10.6 m gap) from 10 s and merges into
    # lane 2 at 25 s with B ahead (no head exit; and from 574.8 + 3.6 = 578.4 m, 11.6 m
    # behind B), Q2 the same from 35 s, merging at 45 s: B is a breakdown at 0.1 + 30 s,
    # exactly as without blocked points
    tracks = {
        **LANE3_FLOW,
        "B": (still(CLOSE_X, LANE1), "CAR", 0, 999),
        "Q1": (merger(CLOSE_X - SPACING, 999.0, 25.0), "CAR", 10, 29),
        "Q2": (merger(CLOSE_X - SPACING, 999.0, 45.0), "CAR", 35, 49),
    }
    rec = scene(tracks, 60.0)
    ev = run_both(rec)
    (bd,) = of_type(ev, "breakdown")
    assert bd.track_ids == ("B",)
    assert (bd.start_time, bd.detected_time) == pytest.approx((0.1, 30.1))
    assert ev == run_both(rec, DEFAULT.with_(standing={"block_memory_s": 0.0}))
