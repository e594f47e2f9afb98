"""Stops continued under a new track id: the assignment, the event merge, and whole scenes in
both drivers (``roadwatch.pipeline.stitch``)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from test_detect_rules import (
    DEFAULT,
    LANE1,
    LANE2,
    LANE3,
    mover,
    of_type,
    rear_end_scene,
    run_both,
    scene,
    still,
)

from roadwatch.events import Event
from roadwatch.pipeline.stitch import assign_stitches, merge_continued
from roadwatch.recording import Recording


def test_assign_greedy_by_distance_one_each() -> None:
    # q0-c0 1 m, q1-c0 2 m, q1-c1 0.1 m, q0-c1 2.9 m (beyond 2.5): q1-c1 first, then q0-c0
    pairs = assign_stitches(
        ["q0", "q1"], np.array([[0.0, 0.0], [3.0, 0.0]]),
        ["c0", "c1"], np.array([[1.0, 0.0], [2.9, 0.0]]), 2.5,
    )  # fmt: skip
    assert sorted(pairs) == [(0, 0), (1, 1)]


@pytest.mark.parametrize(("radius", "expected"), [(0.0, []), (0.9, []), (1.0, [(1, 0)])])
def test_assign_radius_and_name_tie_break(radius: float, expected: list) -> None:
    # two new runs 1 m either side of one lost stop: the name decides ("a" before "b")
    pairs = assign_stitches(
        ["b", "a"], np.array([[-1.0, 0.0], [1.0, 0.0]]), ["lost"], np.array([[0.0, 0.0]]), radius
    )
    assert pairs == expected


def _stop(tracks, start, end, *, typ="standing_vehicle", **details) -> Event:
    return Event(
        type=typ, track_ids=tracks, start_time=start, end_time=end, x=0.0, y=0.0,
        detected_time=start + 2.0, details={"duration_s": end - start, **details},
    )  # fmt: skip


def test_merge_joins_the_stop_it_continues_and_chains() -> None:
    earlier = _stop(("a",), 0.0, 10.0)  # a's earlier stop: ended before this stop began
    a = _stop(("a",), 20.0, 25.0)
    b = _stop(("a", "b"), 26.0, 30.0, continues="a", stop_start_s=19.0)
    c = _stop(("b", "c"), 31.0, 40.0, continues="b", stop_start_s=19.0)
    other_type = _stop(("a", "b"), 26.0, 30.0, typ="breakdown", continues="a", stop_start_s=19.0)
    out = merge_continued([earlier, a, b, c, other_type])
    assert out[0] == earlier and out[2] == other_type  # no breakdown of a to join
    j = out[1]
    assert (j.track_ids, j.start_time, j.end_time, j.detected_time) == (("a", "b", "c"), 20, 40, 22)
    assert j.details == {"duration_s": 20.0}
    assert len(out) == 3


# --------------------------------------------------------------------- whole scenes, both drivers
FLOW = {f"f{k}": (mover(k * 50, 30.0, LANE2 if k % 2 else LANE3), "CAR", 0, 99) for k in range(20)}


def _switch_scene(parts: list[tuple[str, float, float, float]]) -> dict:
    """One vehicle standing in lane 1 at x under the ids of ``parts`` (name, x, t_from, t_to)."""
    return {**FLOW, **{n: (still(x, LANE1), "CAR", t0, t1) for n, x, t0, t1 in parts}}


def test_an_id_switch_keeps_one_stop_and_its_breakdown() -> None:
    # L stands at 600 m from 0 s; the tracker switches it to L2 at 20.1 s (same place).
    # L: speed known from 0.1 s -> standing from 0.1, standing_vehicle held 2 s -> 2.1 s.
    # L2: speed known from 20.2 s; 0.2 s after L's last sample at 20.0, 0 m away: it continues
    # L's stop, so its standing began at 0.1 s and the breakdown (30 s) is due at 30.1 s.
    ev = run_both(scene(_switch_scene([("L", 600, 0, 20.0), ("L2", 600, 20.1, 99)]), 40.0))
    (sv,) = of_type(ev, "standing_vehicle")
    assert sv.track_ids == ("L", "L2")
    assert (sv.start_time, sv.detected_time, sv.end_time) == pytest.approx((0.1, 2.1, 39.9))
    (bd,) = of_type(ev, "breakdown")
    assert bd.track_ids == ("L", "L2")
    assert (bd.start_time, bd.detected_time) == pytest.approx((0.1, 30.1))
    assert bd.details["continues"] == "L" and bd.details["stop_start_s"] == pytest.approx(0.1)


@pytest.mark.parametrize(("back_at", "stitched"), [(21.5, True), (24.0, False)])
def test_a_gap_in_a_standing_track(back_at: float, stitched: bool) -> None:
    # L stands at 600 m, is not seen after 20.0 s, and is back at the same place at 21.5 s
    # (or 24.0 s). The gap restarts its kinematics (> max_gap_s, 1 s): the speed is unknown at
    # the first sample back, so L is not standing there, and stands again 0.1 s later (within
    # the 0.5 s tolerance). A gap of 1.5 s (<= stitch_gap_s, 3.5 s) does not end the stop;
    # one of 4 s does, and the final events join the two again.
    track = lambda t: (np.full(t.shape, 600.0), np.full(t.shape, LANE1))  # noqa: E731
    tracks = {**FLOW, "L1": (track, "CAR", 0, 20.0), "L2": (track, "CAR", back_at, 99)}
    rec = scene(tracks, 40.0)
    # one track id for both parts
    rec = Recording.from_columns(
        rec.timestamp, np.where(np.char.startswith(rec.track_id.astype(str), "L"), "L", rec.track_id),
        rec.x, rec.y, frame=rec.frame,
    )  # fmt: skip
    ev = run_both(rec)
    sv = of_type(ev, "standing_vehicle")
    bd = of_type(ev, "breakdown")
    if stitched:
        assert [(e.track_ids, e.start_time, e.end_time) for e in sv] == [
            (("L",), pytest.approx(0.1), pytest.approx(39.9))
        ]
        assert [(e.start_time, e.detected_time) for e in bd] == [
            (pytest.approx(0.1), pytest.approx(30.1))
        ]
    else:
        # the two stops are one standing event in the final events (standing.rejoin_s, 10 s:
        # the same track back at its place) but neither stood the 30 s of a breakdown
        assert [(e.track_ids, e.start_time, e.end_time) for e in sv] == [
            (("L",), pytest.approx(0.1), pytest.approx(39.9))
        ]
        assert bd == []
        no_rejoin = replace(DEFAULT, standing=replace(DEFAULT.standing, rejoin_s=0.0))
        sv = of_type(run_both(rec, no_rejoin), "standing_vehicle")
        assert [e.start_time for e in sv] == pytest.approx([0.1, back_at + 0.1])


def test_a_chain_of_switches() -> None:
    parts = [("L", 600, 0, 15.0), ("L2", 600.5, 15.1, 28.0), ("L3", 600, 28.1, 99)]
    ev = run_both(scene(_switch_scene(parts), 40.0))
    (sv,) = of_type(ev, "standing_vehicle")
    assert sv.track_ids == ("L", "L2", "L3") and sv.start_time == pytest.approx(0.1)
    (bd,) = of_type(ev, "breakdown")
    assert bd.track_ids == ("L2", "L3") and bd.detected_time == pytest.approx(30.1)


@pytest.mark.parametrize(
    "parts",
    [
        [("L", 600, 0, 20.0), ("L2", 600, 24.0, 99)],  # 4.2 s after L's last one (> 3.5 s)
        [("L", 600, 0, 20.0), ("L2", 605, 20.1, 99)],  # 5 m away (> 2.5 m): another vehicle
        [("L", 600, 0, 99), ("L2", 606, 20.1, 99)],  # L is still there: a second vehicle
    ],
)
def test_no_stitch(parts) -> None:
    ev = run_both(scene(_switch_scene(parts), 40.0))
    sv = of_type(ev, "standing_vehicle")
    assert [e.track_ids for e in sv] == [("L",), ("L2",)]
    assert all("continues" not in e.details for e in ev)


def test_stitching_off() -> None:
    cfg = DEFAULT.with_(standing={"stitch_radius_m": 0.0})
    parts = [("L", 600, 0, 20.0), ("L2", 600, 20.1, 99)]
    ev = run_both(scene(_switch_scene(parts), 40.0), cfg)
    assert [e.track_ids for e in of_type(ev, "standing_vehicle")] == [("L",), ("L2",)]
    assert not of_type(ev, "breakdown")  # neither id stood 30 s


@pytest.mark.parametrize("radius", [0.0, 2.5])
def test_wrecks_under_new_ids_stay_the_accident(radius: float) -> None:
    # B (25 m/s from 100 m) hits A standing at 300 m at 7.82 s; both wrecks stand, and at
    # 12.1 s the tracker switches them to A2 and B2. The accident (A, B) ends with their ids.
    _, t_imp = rear_end_scene()
    contact = 300 - 4.5

    def b(t):
        return np.minimum(100 + 25 * t, contact), np.full(t.shape, LANE1)

    tracks = {
        **FLOW,
        "A": (still(300, LANE1), "CAR", 0, 12.0),
        "B": (b, "CAR", 0, 12.0),
        "A2": (still(300, LANE1), "CAR", 12.1, 99),
        "B2": (still(contact, LANE1), "CAR", 12.1, 99),
    }
    ev = run_both(scene(tracks, 50.0), DEFAULT.with_(standing={"stitch_radius_m": radius}))
    (acc,) = of_type(ev, "accident")
    assert acc.track_ids == ("A", "B") and acc.start_time == pytest.approx(t_imp)
    after = [e for e in ev if e.type in ("standing_vehicle", "breakdown") and "A2" in e.track_ids]
    if radius:  # A2 continues A, one of the accident's vehicles: no breakdown, and A's stop in
        # its lane (standing from 0.1 s, a standing vehicle before it was hit) goes on as one
        # standing_vehicle to the end under both ids
        assert [(e.type, e.track_ids) for e in after] == [("standing_vehicle", ("A", "A2"))]
        assert (after[0].start_time, after[0].end_time) == pytest.approx((0.1, 49.9))
    else:  # A2 stands from 12.2 s (speed known) at the scene of the accident that ended: not
        # a breakdown (breakdown.after_accident_s); without that rule, one 30 s later
        assert of_type(after, "breakdown") == []
        cfg = DEFAULT.with_(standing={"stitch_radius_m": 0.0}, breakdown={"after_accident_s": 0.0})
        ev = run_both(scene(tracks, 50.0), cfg)
        (bd,) = [e for e in of_type(ev, "breakdown") if "A2" in e.track_ids]
        assert (bd.start_time, bd.detected_time) == pytest.approx((12.2, 42.2))


def test_merge_joins_breakdowns_of_one_stop() -> None:
    # a breakdown's start is its stop's start: two of one track with the same start are one
    # stop whose condition lapsed and held again; another start is another stop
    first = _stop(("x",), 5.0, 40.0, typ="breakdown")
    again = replace(first, detected_time=50.0, end_time=60.0)
    other_stop = _stop(("x",), 70.0, 90.0, typ="breakdown")
    out = merge_continued([first, again, other_stop])
    assert [(e.start_time, e.detected_time, e.end_time) for e in out] == [
        (5.0, 7.0, 60.0),
        (70.0, 72.0, 90.0),
    ]


@pytest.mark.parametrize(
    ("start", "x", "joined"),
    [
        (43.8, 0.5, True),  # 3.8 s after the first ended, 0.5 m away: the same vehicle
        (75.0, 0.5, False),  # 35 s after (> rejoin_s 30 s): another breakdown
        (43.8, 5.0, False),  # 5 m away (> 2.5 m): another vehicle
    ],
)
def test_merge_rejoins_a_breakdown_at_its_place(start: float, x: float, joined: bool) -> None:
    first = _stop(("a",), 5.0, 40.0, typ="breakdown")
    later = replace(_stop(("b",), start, start + 30.0, typ="breakdown"), x=x)
    out = merge_continued([first, later], rejoin_s=30.0, radius_m=2.5)
    if joined:
        assert [(e.track_ids, e.start_time, e.end_time) for e in out] == [
            (("a", "b"), 5.0, start + 30.0)
        ]
    else:
        assert out == [first, later]
    assert merge_continued([first, later]) == [first, later]  # rejoining off by default


@pytest.mark.parametrize("typ", ["standing_shoulder", "standing_vehicle"])
@pytest.mark.parametrize(
    ("tracks", "start", "x", "joined"),
    [
        (("a",), 43.8, 0.5, True),  # its own track 3.8 s after, 0.5 m away: the same stop
        (("a", "c"), 49.0, 0.0, True),  # a chain holding that track, 9 s after
        (("a",), 52.0, 0.0, False),  # 12 s after (> rejoin 10 s): another stop
        (("a",), 43.8, 5.0, False),  # 5 m away (> 2.5 m): it moved on
        (("b",), 43.8, 0.5, False),  # no track in common: another vehicle
    ],
)
def test_merge_rejoins_an_interrupted_standing_stop(
    typ: str, tracks: tuple[str, ...], start: float, x: float, joined: bool
) -> None:
    first = _stop(("a",), 5.0, 40.0, typ=typ)
    later = replace(_stop(tracks, start, start + 20.0, typ=typ), x=x)
    out = merge_continued([first, later], radius_m=2.5, standing_rejoin_s=10.0)
    if joined:
        assert [(e.track_ids, e.start_time, e.end_time) for e in out] == [
            (tuple(sorted({"a", *tracks})), 5.0, start + 20.0)
        ]
    else:
        assert out == [first, later]
    assert merge_continued([first, later], radius_m=2.5) == [first, later]  # off by default


def test_merge_joins_a_breakdown_of_a_track_whose_breakdown_goes_on() -> None:
    # the chain's breakdown (x, y) runs 100-280 s; y's own breakdown starts at 240 s while it goes
    # on: one vehicle, one breakdown (a later one, after it ended, stays another)
    chain = _stop(("x", "y"), 100.0, 280.0, typ="breakdown")
    own = _stop(("y",), 240.0, 300.0, typ="breakdown")
    later = _stop(("y",), 290.0, 300.0, typ="breakdown")
    assert [(e.track_ids, e.start_time, e.end_time) for e in merge_continued([chain, own])] == [
        (("x", "y"), 100.0, 300.0)
    ]
    assert merge_continued([chain, later]) == [chain, later]
