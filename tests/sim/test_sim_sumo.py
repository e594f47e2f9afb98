"""Scenarios generated in SUMO: each kind shows the events its truth claims.

Skipped when the optional SUMO packages (``roadwatch[sim]``) are not installed. Each scenario is
simulated once per module (short recordings), the tests check the claims against the tracks.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from roadwatch.sim.run import sumo_available

pytestmark = [
    pytest.mark.sim,
    pytest.mark.skipif(not sumo_available(), reason="SUMO (roadwatch[sim]) is not installed"),
]

#: s: recording length per kind in these tests.
DURATION_S = {"jam": 60.0, "breakdown_shoulder": 45.0, "breakdown_lane": 45.0}
SHORT_S = 30.0
SEED = 1
_cache: dict[tuple, object] = {}


def scenario(kind: str, seed: int = SEED, noise: str = "clean", hz: int = 10, lanes: int = 3):
    from roadwatch.sim.network import RoadSpec
    from roadwatch.sim.simulate import simulate

    key = (kind, seed, noise, hz, lanes)
    if key not in _cache:
        road = RoadSpec(n_lanes=lanes)
        _cache[key] = simulate(kind, seed, DURATION_S.get(kind, SHORT_S), hz, noise, road)
    return _cache[key]


def rows_of(rec, track_id: str) -> np.ndarray:
    i = int(np.flatnonzero(rec.track_names == track_id)[0])
    return np.arange(rec.track_slice(i).start, rec.track_slice(i).stop)


def speed(rec, rows) -> np.ndarray:
    return np.hypot(rec.vx[rows], rec.vy[rows])


def cared(events):
    """The truth events a detector must report: not don't-care (queued vehicles, the band
    around the speeding threshold), and not speeding (every kind's traffic has some)."""
    return [e for e in events if not e.details.get("dont_care") and e.type != "speeding"]


def only(events, type_):
    found = [e for e in cared(events) if e.type == type_]
    assert len(found) == 1, [e.type for e in events]
    return found[0]


def in_fov(sc, x) -> bool:
    return sc.plan.road.fov_start_m <= x <= sc.plan.road.fov_end_m


@pytest.mark.parametrize("kind", ["rear_end", "pileup", "side_swipe"])
def test_crash_lies_in_the_window_and_wrecks_stand(kind):
    sc = scenario(kind)
    acc = only(sc.events, "accident")
    rec = sc.recording
    assert in_fov(sc, acc.x)
    assert 0.0 < acc.start_time < sc.plan.duration_s
    assert len(acc.track_ids) >= (3 if kind == "pileup" else 2)
    collisions = acc.details["collisions"]
    assert collisions[0]["time"] == acc.start_time
    if kind == "side_swipe":
        assert collisions[0]["sumo_type"] == "side"
    else:
        assert all(c["sumo_type"] == "collision" for c in collisions)
    for tid in acc.track_ids:
        rows = rows_of(rec, tid)
        # a wreck slides to rest at 8 m/s² (<= 4.6 s from 130 km/h); from 5 s after the last
        # impact on it stands still where it came to rest
        t_rest = max(c["time"] for c in collisions) + 5.0
        after = rows[rec.timestamp[rows] >= t_rest]
        assert after.size > 0
        assert np.all(speed(rec, after) < 0.05)
        assert np.ptp(rec.x[after]) < 1e-6 and np.ptp(rec.y[after]) < 1e-6
        # and it is seen until the end of the recording
        assert rec.timestamp[rows[-1]] == pytest.approx(sc.plan.duration_s - 0.1)
    # the two vehicles of the first impact touch: their boxes' centres are about a car apart
    # (clean noise: one output id per vehicle, in the order of the source ids)
    out_id = dict(zip(acc.details["source_ids"], acc.track_ids, strict=True))
    pair = (out_id[collisions[0]["collider"]], out_id[collisions[0]["victim"]])
    first = rows_of(rec, pair[0]), rows_of(rec, pair[1])
    t0 = acc.start_time
    a = first[0][np.isclose(rec.timestamp[first[0]], t0)]
    b = first[1][np.isclose(rec.timestamp[first[1]], t0)]
    d = math.hypot(rec.x[a[0]] - rec.x[b[0]], rec.y[a[0]] - rec.y[b[0]])
    assert d < 0.5 * (rec.length[a[0]] + rec.length[b[0]]) + 1.0


def test_wrecks_are_rotated_and_traffic_passes():
    sc = scenario("rear_end")
    acc = only(sc.events, "accident")
    rec = sc.recording
    end_rows = [rows_of(rec, t)[-1] for t in acc.track_ids]
    # the drawn rest poses turn each wreck by 4..35 degrees away from the lane heading (0)
    for r in end_rows:
        assert np.deg2rad(4.0) - 1e-9 <= abs(rec.yaw[r]) <= np.deg2rad(35.0) + 1e-9
    # vehicles still move through the window after the crash (they change lanes around it)
    later = rec.timestamp > acc.start_time + 10.0
    moving = later & (np.hypot(rec.vx, rec.vy) > 10.0)
    assert len(set(rec.track_id[moving])) >= 3


def test_breakdown_on_the_shoulder():
    sc = scenario("breakdown_shoulder")
    bd = only(sc.events, "breakdown")
    st = only(sc.events, "standing_shoulder")
    assert bd.track_ids == st.track_ids and len(bd.track_ids) == 1
    assert st.lane_id == "shoulder"
    rec = sc.recording
    rows = rows_of(rec, bd.track_ids[0])
    stood = rows[rec.timestamp[rows] >= bd.start_time]
    # standing on the shoulder (0 <= y <= 3.5 m) from the start of the event to the end
    assert np.all(speed(rec, stood) < 0.1)
    assert np.all((rec.y[stood] > 0.0) & (rec.y[stood] < 3.5))
    assert in_fov(sc, bd.x)
    # it was driving before
    assert speed(rec, rows).max() > 10.0
    assert "accident" in sc.meta.absent_types and "standing_vehicle" in sc.meta.absent_types


def test_breakdown_in_a_driving_lane_traffic_squeezes_past():
    sc = scenario("breakdown_lane")
    bd = only(sc.events, "breakdown")
    st = only(sc.events, "standing_vehicle")
    assert st.lane_id in {"1", "2", "3"}
    rec = sc.recording
    rows = rows_of(rec, bd.track_ids[0])
    stood = rows[rec.timestamp[rows] >= bd.start_time]
    assert np.all(speed(rec, stood) < 0.1)
    lane_k = int(st.lane_id)
    y_centre = 3.5 + (lane_k - 0.5) * 3.75
    assert np.all(np.abs(rec.y[stood] - y_centre) < 1.0)
    # others pass the standing vehicle: tracks beyond it (x larger) after it stopped
    beyond = (rec.timestamp > bd.start_time + 2.0) & (rec.x > bd.x + 20.0)
    assert len(set(rec.track_id[beyond])) >= 2
    assert "accident" in sc.meta.absent_types


def test_jam_has_standing_vehicles_but_no_accident():
    sc = scenario("jam")
    jam = only(sc.events, "traffic_jam")
    assert not [e for e in sc.events if e.type == "accident"]
    assert {"accident", "breakdown"} <= set(sc.meta.absent_types)
    rec = sc.recording
    during = (rec.timestamp >= jam.start_time) & (rec.timestamp <= jam.end_time)
    standing = during & (np.hypot(rec.vx, rec.vy) < 0.1)
    assert len(set(rec.track_id[standing])) >= 5
    assert set(jam.track_ids) <= set(rec.track_names.tolist())
    # at the start of the jam at least 6 vehicles in the window are slower than 10 km/h
    k = np.isclose(rec.timestamp, jam.start_time) & (np.hypot(rec.vx, rec.vy) < 10 / 3.6)
    assert k.sum() >= 6


def test_near_miss_has_low_ttc_and_no_contact():
    sc = scenario("near_miss")
    nm = only(sc.events, "near_miss")
    assert not [e for e in sc.events if e.type == "accident"]
    assert sc.meta.counts["collisions"] == 0
    rec = sc.recording
    lead, fol = (rows_of(rec, t) for t in nm.track_ids)
    common, i, j = np.intersect1d(rec.timestamp[lead], rec.timestamp[fol], return_indices=True)
    lead, fol = lead[i], fol[j]
    # around the event, both in one lane (afterwards the follower may change lane and pass)
    near = (common >= nm.start_time - 2.0) & (common <= nm.end_time + 2.0)
    common, lead, fol = common[near], lead[near], fol[near]
    assert np.all(np.abs(rec.y[lead] - rec.y[fol]) < 1.0)
    # bumper gap from box centres and lengths; closing speed from the velocities
    gap = (rec.x[lead] - rec.length[lead] / 2) - (rec.x[fol] + rec.length[fol] / 2)
    closing = rec.vx[fol] - rec.vx[lead]
    ttc = np.where(closing > 0, gap / np.where(closing > 0, closing, 1.0), np.inf)
    assert gap.min() > 0.0
    assert ttc.min() < 1.5
    assert ttc.min() == pytest.approx(nm.details["min_ttc_s"], abs=0.02)
    assert nm.start_time <= common[np.argmin(ttc)] <= nm.end_time


def test_wrong_way_driver_heads_against_the_lanes():
    sc = scenario("wrong_way")
    ww = only(sc.events, "wrong_way")
    assert ww.lane_id == "3"
    rec = sc.recording
    rows = rows_of(rec, ww.track_ids[0])
    assert np.all(np.cos(rec.yaw[rows]) < -0.99)  # the lanes run along +x
    assert np.all(rec.vx[rows] <= 0.0)
    assert rec.timestamp[rows[0]] == pytest.approx(ww.start_time)
    # it enters at the far (downstream) end of the window
    assert rec.x[rows[0]] > sc.plan.road.fov_end_m - 5.0
    # every other vehicle drives along +x
    others = rec.track != rec.track[rows[0]]
    assert np.all(np.cos(rec.yaw[others]) > 0.0)
    # oncoming drivers get out of its way: no box overlaps the wrong-way car's in any frame
    frame_of = dict(zip(rec.timestamp[rows].tolist(), rows.tolist(), strict=True))
    other = np.flatnonzero(others & np.isin(rec.timestamp, rec.timestamp[rows]))
    w = np.array([frame_of[t] for t in rec.timestamp[other].tolist()])
    dx = np.abs(rec.x[other] - rec.x[w])
    dy = np.abs(rec.y[other] - rec.y[w])
    overlap = (dx < 0.5 * (rec.length[other] + rec.length[w])) & (
        dy < 0.5 * (rec.width[other] + rec.width[w])
    )
    assert not overlap.any()


def test_normal_traffic_has_no_events_and_tracks_cross_the_window():
    sc = scenario("normal")
    assert cared(sc.events) == []
    # ... but for the speeding truth: each true one over 140 km/h (limit 130 + 10) for 2 s
    speeding = [e for e in sc.events if e.type == "speeding" and not e.details.get("dont_care")]
    assert all(e.details["max_speed_kmh"] > 140.0 for e in speeding)
    assert all(e.end_time - e.start_time >= 2.0 - 0.05 for e in speeding)
    assert not [e for e in sc.events if e.type == "standing_vehicle"]  # nobody queues
    absent = set(sc.meta.absent_types)
    assert {"accident", "breakdown", "wrong_way", "traffic_jam", "standing_vehicle"} <= absent
    rec = sc.recording
    road = sc.plan.road
    assert rec.x.min() >= road.fov_start_m and rec.x.max() <= road.fov_end_m
    # tracks enter at the upstream edge and leave at the downstream edge of the window
    first = rec.x[rec.track_offsets[:-1]]
    last = rec.x[rec.track_offsets[1:] - 1]
    crossing = (first < road.fov_start_m + 5.0) & (last > road.fov_end_m - 5.0)
    assert crossing.sum() >= 5
    classes = set(rec.class_name[rec.track_offsets[:-1]])
    assert "CAR" in classes and classes <= {"CAR", "VAN", "TRUCK"}
    # speed limit 130 km/h: no car is much faster (speed factor at most 1.3)
    assert np.hypot(rec.vx, rec.vy).max() < 130 / 3.6 * 1.3 + 0.5


def test_25_hz_steps():
    sc = scenario("rear_end", hz=25)
    t = np.unique(sc.recording.timestamp)
    np.testing.assert_allclose(np.diff(t), 0.04, atol=1e-9)
    assert sc.meta.rate_hz == 25.0
    # the accident, and its wrecks standing in their lanes
    assert [e.type for e in cared(sc.events) if e.type != "standing_vehicle"] == ["accident"]
    (acc,) = [e for e in sc.events if e.type == "accident"]
    wrecks = [e for e in cared(sc.events) if e.type == "standing_vehicle"]
    assert wrecks and all(set(e.track_ids) <= set(acc.track_ids) for e in wrecks)


def test_truth_ids_are_the_ids_in_the_noisy_tracks():
    sc = scenario("pileup", noise="heavy")
    acc = only(sc.events, "accident")
    rec = sc.recording
    names = set(rec.track_names.tolist())
    assert set(acc.track_ids) <= names
    # each truth id is seen between shortly before the impact and the end of the event
    for tid in acc.track_ids:
        t = rec.timestamp[rows_of(rec, tid)]
        assert t.max() >= acc.start_time - 2.0 and t.min() <= acc.end_time
    # every involved vehicle is named at least once
    assert len(acc.track_ids) >= len(acc.details["source_ids"])
    assert sc.meta.counts["ghost_tracks"] > 0


@pytest.mark.parametrize(("kind", "lanes"), [("side_swipe", 2), ("wrong_way", 4)])
def test_two_and_four_lanes(kind, lanes):
    sc = scenario(kind, lanes=lanes)
    assert sorted(sc.lanes.lane_ids) == [*map(str, range(1, lanes + 1)), "shoulder"]
    rec = sc.recording
    # all vehicles on the carriageway: shoulder edge y = 0 to 3.5 + lanes * 3.75
    assert rec.y.min() > 0.0 and rec.y.max() < 3.5 + lanes * 3.75
    expected = "accident" if kind == "side_swipe" else "wrong_way"
    ev = only(sc.events, expected)
    if kind == "wrong_way":
        assert ev.lane_id == str(lanes)
