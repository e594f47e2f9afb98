"""Ground truth from hand-built vehicle states (no SUMO needed): numbers worked out by hand."""

from __future__ import annotations

import numpy as np
import pytest

from roadwatch.sim.scenarios import WARMUP_S, plan_scenario
from roadwatch.sim.tracks import SimTracks
from roadwatch.sim.truth import absent_types, build_truth, min_ttc_same_lane, pair_ttc

RATE_HZ = 10
LANE_Y = {0: 1.75, 1: 5.375, 2: 9.125, 3: 12.875}
CAR_LEN = 4.5  # exact in binary: the hand-worked gaps below come out exact


def make_tracks(vehicles: dict[str, tuple[np.ndarray, np.ndarray, int]]) -> SimTracks:
    """``vehicles``: id -> (frames, front_x per frame, SUMO lane); speed from the front's motion."""
    cols: dict[str, list] = {k: [] for k in ("frame", "vid", "front_x", "lane", "speed")}
    for vid, (frames, front_x, lane) in vehicles.items():
        cols["frame"].append(np.asarray(frames))
        cols["vid"].append(np.full(len(frames), vid, dtype=object))
        cols["front_x"].append(np.asarray(front_x, dtype=float))
        cols["lane"].append(np.full(len(frames), lane))
        v = np.gradient(np.asarray(front_x, dtype=float)) * RATE_HZ if len(frames) > 1 else [0.0]
        cols["speed"].append(np.round(np.asarray(v, dtype=float), 9))
    c = {k: np.concatenate(v) for k, v in cols.items()}
    order = np.lexsort((c["vid"].astype(str), c["frame"]))
    c = {k: v[order] for k, v in c.items()}
    n = c["frame"].size
    x = c["front_x"] - CAR_LEN / 2
    return SimTracks(
        t=c["frame"] / RATE_HZ,
        frame=c["frame"],
        vid=c["vid"],
        cls=np.zeros(n, dtype=np.int8),
        x=x,
        y=np.array([LANE_Y[k] for k in c["lane"]]),
        front_x=c["front_x"],
        yaw=np.zeros(n),
        speed=c["speed"],
        length=np.full(n, CAR_LEN),
        width=np.full(n, 1.85),
        height=np.full(n, 1.5),
        lane=c["lane"],
        in_fov=(x >= 1000.0) & (x <= 1400.0),
    )


def near_miss_tracks() -> SimTracks:
    """Leader (front 1104.5 + 10 t, rear 1100 + 10 t) at 10 m/s; follower (front 1070 + 20 t) at
    20 m/s until t = 2.5 s, then at 10 m/s, 5 m behind.

    Gap = 30 - 10 t, closing speed 10 m/s: TTC = 3 - t, exactly 1.5 s at t = 1.5 s (not below),
    below from t = 1.6 s. Speeds are central differences of the positions, so at t = 2.5 s the
    follower's speed is (20 + 10) / 2 = 15 m/s: TTC = 5 m / 5 m/s = 1 s; the smallest TTC is
    0.6 s (gap 6 m, closing 10 m/s) at t = 2.4 s; from t = 2.6 s on it is not closing in.
    """
    frames = np.arange(0, 41)
    t = frames / RATE_HZ
    lead = 1104.5 + 10.0 * t
    fol = np.where(t <= 2.5, 1070.0 + 20.0 * t, 1120.0 + 10.0 * (t - 2.5))
    return make_tracks({"L": (frames, lead, 1), "F": (frames, fol, 1)})


def test_pair_ttc_by_hand():
    tr = near_miss_tracks()
    t, gap, ttc = pair_ttc(tr, "L", "F")
    np.testing.assert_allclose(gap[:26], 30.0 - 10.0 * t[:26], atol=1e-9)
    np.testing.assert_allclose(gap[26:], 5.0, atol=1e-9)
    np.testing.assert_allclose(ttc[:25], 3.0 - t[:25], atol=1e-9)
    assert ttc[25] == pytest.approx(1.0)
    assert np.all(np.isinf(ttc[26:]))


def test_near_miss_event_by_hand():
    plan = plan_scenario("near_miss", 0, 60.0)
    log = {"collisions": [], "incident": {"vehicles": ["L", "F"]}}
    truth = build_truth(plan, near_miss_tracks(), log)
    (ev,) = truth.events
    assert ev.type == "near_miss" and ev.track_ids == ("L", "F")
    assert ev.start_time == pytest.approx(1.6)
    assert ev.end_time == pytest.approx(2.5)
    assert ev.details["min_ttc_s"] == pytest.approx(0.6)
    assert ev.details["min_gap_m"] == pytest.approx(5.0)
    assert ev.lane_id == "1"
    # midpoint of the centres at t = 2.4 s: fronts 1128.5 and 1118, centres 2.25 m behind
    assert ev.x == pytest.approx((1128.5 + 1118.0) / 2 - 2.25)
    assert ev.y == pytest.approx(5.375)
    # a collision of the pair would make it no near miss
    hit = dict(log, collisions=[{"time": WARMUP_S + 3.0, "collider": "F", "victim": "L",
                                 "type": "collision", "collider_speed": 5.0, "victim_speed": 0.0}])  # fmt: skip
    assert [e.type for e in build_truth(plan, near_miss_tracks(), hit).events] == ["accident"]


def test_min_ttc_same_lane_ignores_other_lanes():
    tr = near_miss_tracks()
    assert min_ttc_same_lane(tr) == pytest.approx(0.6)
    frames = np.arange(0, 41)
    t = frames / RATE_HZ
    # a fast car right behind the leader but one lane over: not a conflict
    both = make_tracks(
        {
            "L": (frames, 1100.0 + 10.0 * t, 1),
            "X": (frames, 1098.0 + 20.0 * t, 2),
        }
    )
    assert min_ttc_same_lane(both) == np.inf


def test_jam_from_standing_vehicles():
    plan = plan_scenario("jam", 0, 60.0)
    frames = np.arange(100, 201)  # 10.0 .. 20.0 s
    vehicles = {
        f"q{k}": (frames, np.full(frames.size, 1350.0 - 8.0 * (k // 3)), 1 + k % 3)
        for k in range(8)
    }
    truth = build_truth(plan, make_tracks(vehicles), {"collisions": [], "incident": {}})
    (ev,) = truth.events
    assert ev.type == "traffic_jam"
    assert (ev.start_time, ev.end_time) == (10.0, 20.0)
    assert ev.track_ids == tuple(sorted(vehicles))
    # centres: front 1350, 1342, 1334 (three, three, two vehicles) minus 2.3
    assert ev.x == pytest.approx((3 * 1350 + 3 * 1342 + 2 * 1334) / 8 - 2.25)
    # five standing vehicles are not a jam (at least six)
    few = {k: v for k, v in vehicles.items() if k in ("q0", "q1", "q2", "q3", "q4")}
    assert build_truth(plan, make_tracks(few), {"collisions": [], "incident": {}}).events == ()


def test_collisions_sharing_vehicles_form_one_accident():
    plan = plan_scenario("pileup", 0, 60.0)
    frames = np.arange(0, 301)
    standing = {
        "a": (frames, np.full(frames.size, 1200.0), 2),
        "b": (frames, np.full(frames.size, 1205.0), 2),
        "c": (frames, np.full(frames.size, 1195.0), 2),
        "d": (frames, np.full(frames.size, 500.0), 2),  # outside the field of view
        "e": (frames, np.full(frames.size, 505.0), 2),
    }

    def coll(t, a, b):
        return {
            "time": WARMUP_S + t,
            "collider": a,
            "victim": b,
            "type": "collision",
            "collider_speed": 10.0,
            "victim_speed": 0.0,
        }

    log = {
        "collisions": [coll(12.0, "a", "b"), coll(13.5, "c", "a"), coll(20.0, "d", "e")],
        "incident": {},
    }
    truth = build_truth(plan, make_tracks(standing), log)
    (acc,) = [e for e in truth.events if e.type == "accident"]
    assert acc.track_ids == ("a", "b", "c")
    assert acc.start_time == 12.0 and acc.end_time == 30.0
    assert [c["time"] for c in acc.details["collisions"]] == [12.0, 13.5]
    # midpoint of a's and b's centres at the first impact
    assert acc.x == pytest.approx((1200.0 + 1205.0) / 2 - 2.25)
    assert acc.lane_id == "2"
    assert truth.counts["events_outside_fov"] == 1 and truth.counts["collisions"] == 3
    assert "accident" not in truth.absent_types
    # the wrecks stand in lane 2 (all stand from the start): standing vehicles from their first
    # collision (a, b at 12 s, c at 13.5 s) to the last frame (30 s)
    wrecks = {e.track_ids: e for e in truth.events if e.type == "standing_vehicle"}
    assert {k: (e.start_time, e.end_time, e.lane_id) for k, e in wrecks.items()} == {
        ("a",): (12.0, 30.0, "2"),
        ("b",): (12.0, 30.0, "2"),
        ("c",): (13.5, 30.0, "2"),
    }
    assert all(e.details["cause"] == "accident" for e in wrecks.values())


def test_absent_types_follow_the_traffic():
    plan = plan_scenario("normal", 0, 60.0)
    frames = np.arange(0, 101)
    t = frames / RATE_HZ
    free = {"m": (frames, 1010.0 + 30.0 * t, 1), "n": (frames, 1200.0 + 30.0 * t, 2)}
    absent = set(absent_types(plan, make_tracks(free), []))
    assert absent == {
        "accident",
        "breakdown",
        "standing_vehicle",
        "standing_shoulder",
        "traffic_jam",
        "wrong_way",
        "near_miss",
        "pedestrian_on_road",
    }
    # a vehicle crawling at 1 m/s in lane 1: no longer "nobody stood" (< 2 m/s)
    slow = dict(free, s=(frames, 1100.0 + 1.0 * t, 1))
    absent = set(absent_types(plan, make_tracks(slow), []))
    assert "standing_vehicle" not in absent
    assert "breakdown" in absent  # it never stood still (>= 0.1 m/s)
