"""Scenarios on curved roads and beside unmapped roads, generated in SUMO (short recordings).

* the same scenario on the straight road and on a bend: the same SUMO run, so the same truth
  (types, track ids, times) with the places bent, the same detections bent, and the detector's
  events the same (types, track ids, times within a frame);
* the lane map written with a curved scenario agrees with the vehicles (lane, offset);
* ``unmapped_beside``: traffic on roads the lane map leaves out skims the inner lane's edge,
  against its direction; no event is true, wrong-way/accident/breakdown are declared absent,
  and the detector raises none of them.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from roadwatch.sim.run import sumo_available

pytestmark = [
    pytest.mark.sim,
    pytest.mark.skipif(not sumo_available(), reason="SUMO (roadwatch[sim]) is not installed"),
]

SEED = 1
DURATION_S = 40.0
ALARMS = ("wrong_way", "accident", "breakdown")
_cache: dict[tuple, object] = {}


#: s: ``unmapped_beside`` needs a minute for slip-road vehicles to sweep past (most meet a
#: vehicle of the inner lane and are left out).
BESIDE_S = 60.0


def scenario(kind: str, noise: str = "clean", **road):
    from roadwatch.sim.network import RoadSpec
    from roadwatch.sim.simulate import simulate

    key = (kind, noise, tuple(sorted(road.items())))
    if key not in _cache:
        duration = BESIDE_S if kind == "unmapped_beside" else DURATION_S
        _cache[key] = simulate(kind, SEED, duration, 10, noise, RoadSpec(**road))
    return _cache[key]


CURVE = {"radius_m": -700.0, "heading_deg": 130.0}


def test_straight_and_curved_give_the_same_truth_and_detections_bent():
    flat, bent = scenario("rear_end"), scenario("rear_end", **CURVE)
    b = bent.plan.road.bend
    assert [(e.type, e.track_ids, e.start_time, e.end_time) for e in flat.events] == [
        (e.type, e.track_ids, e.start_time, e.end_time) for e in bent.events
    ]
    assert "accident" in {e.type for e in bent.events}
    for ef, eb in zip(flat.events, bent.events, strict=True):
        x, y = b.points(np.array([ef.x]), np.array([ef.y]))
        assert (eb.x, eb.y) == pytest.approx((x[0], y[0]), abs=1e-9)
    rf, rb = flat.recording, bent.recording
    assert rf.n_rows == rb.n_rows and list(rf.track_names) == list(rb.track_names)
    x, y = b.points(rf.x, rf.y)
    assert np.abs(rb.x - x).max() < 1e-9 and np.abs(rb.y - y).max() < 1e-9
    # speeds: scaled by 1 - kappa d (d <= 7.4 m from the reference line, |kappa| = 1/700)
    ratio = np.hypot(rb.vx, rb.vy)[rf.vx > 1] / np.hypot(rf.vx, rf.vy)[rf.vx > 1]
    assert np.abs(ratio - 1.0).max() <= 7.4 / 700.0 + 1e-9
    # the road at the FOV's middle heads 130 degrees: a car there drives that way
    mid = np.abs(rf.x - 1200.0) < 5.0
    yaw = np.degrees(np.angle(np.exp(1j * (rb.yaw[mid] - math.radians(130.0)))))
    assert np.abs(yaw).max() < 20.0
    assert bent.meta.extra["road"]["radius_m"] == -700.0
    assert "road" not in flat.meta.extra


def test_straight_and_curved_give_the_same_detector_events():
    from roadwatch.config import load_config
    from roadwatch.pipeline.detect import detect

    cfg = load_config("default")
    flat, bent = scenario("rear_end"), scenario("rear_end", **CURVE)
    ef = [e for e in detect(flat.recording, flat.lanes, cfg) if e.counts]
    eb = [e for e in detect(bent.recording, bent.lanes, cfg) if e.counts]
    assert "accident" in {e.type for e in ef}
    assert [(e.type, e.track_ids) for e in ef] == [(e.type, e.track_ids) for e in eb]
    for a, c in zip(ef, eb, strict=True):
        assert abs(a.start_time - c.start_time) <= 0.1 + 1e-9  # within a frame at 10 Hz
        # speeds differ by the bend's length factor (< 1.1 %), so a hold on a speed threshold
        # may end a frame or two apart
        assert abs(a.detected_time - c.detected_time) <= 0.2 + 1e-9


def test_curved_lane_map_agrees_with_the_vehicles():
    sc = scenario("rear_end", **CURVE)
    tr, road = sc.tracks, sc.plan.road
    m = tr.in_fov & (tr.lane >= 0)
    loc = sc.lanes.locate(tr.x[m], tr.y[m])
    want = np.array([road.lane_id(int(k)) for k in tr.lane[m]], dtype=object)
    assert (sc.lanes.ids_of(loc) == want).mean() == 1.0
    # lateral offset from the lane centre: the straight run's, kept by the transform
    flat = scenario("rear_end").tracks
    mf = flat.in_fov & (flat.lane >= 0)
    centre = np.array([road.lane_centre_y(int(k)) for k in flat.lane[mf]])
    assert loc.d == pytest.approx(flat.y[mf] - centre, abs=0.01)


def test_unmapped_beside_truth_and_geometry():
    from roadwatch.sim.network import UNMAPPED_PREFIX

    sc = scenario("unmapped_beside", **CURVE)
    # normal traffic: speeding truth only, and only of vehicles on the mapped carriageway
    assert {e.type for e in sc.events} <= {"speeding"}
    assert not any(
        s.startswith(UNMAPPED_PREFIX) for e in sc.events for s in e.details["source_ids"]
    )
    assert set(ALARMS) <= set(sc.meta.absent_types)
    assert sc.lanes.lane_ids == ("1", "2", "3", "shoulder")  # the unmapped roads are not in it
    tr = sc.tracks
    vid = tr.vid.astype(str)
    unm = np.char.startswith(vid, UNMAPPED_PREFIX) & tr.in_fov
    slip = np.char.startswith(vid, UNMAPPED_PREFIX + "slip") & tr.in_fov
    assert slip.any() and (unm & ~slip).any()
    loc = sc.lanes.locate(tr.x[unm], tr.y[unm])
    on = loc.lane >= 0
    # only the slip road reaches a mapped lane: lane "3", at most the sweep's depth inside its
    # outer (left) edge, driving against it
    assert set(sc.lanes.ids_of(loc)[on]) == {"3"}
    assert on.any() and slip[unm][on].all()
    depth = 0.5 * 3.75 - loc.d[on]
    sweep = sc.plan.incident["sweeps"][0]
    assert depth.max() == pytest.approx(sweep["depth"], abs=0.05)
    assert depth.max() < sweep["depth"] + 0.05
    against = np.cos(tr.yaw[unm][on] - loc.heading[on])
    assert (against < -0.95).all()
    # the opposite carriageway keeps off the map: its centres lie beyond the slip road
    opp = unm & ~slip
    assert (sc.lanes.locate(tr.x[opp], tr.y[opp]).lane < 0).all()
    # no slip-road vehicle in lane "3" meets one of the lane's own vehicles (overlapping along
    # the lane in the same frame): those slip-road vehicles were left out
    rows = np.flatnonzero(unm)[on]
    own = np.flatnonzero(tr.in_fov & ~np.char.startswith(vid, UNMAPPED_PREFIX) & (tr.lane == 3))
    own_loc = sc.lanes.locate(tr.x[own], tr.y[own])
    for r, s_r in zip(rows, loc.s[on], strict=True):
        same = tr.frame[own] == tr.frame[r]
        gap = np.abs(own_loc.s[same] - s_r) - 0.5 * (tr.length[own][same] + tr.length[r])
        assert (gap > 0).all()
    assert sc.meta.counts["unmapped_dropped"] >= 1


@pytest.mark.parametrize("noise", ["clean", "heavy"])
def test_unmapped_beside_raises_no_wrong_way_accident_or_breakdown(noise):
    from roadwatch.config import load_config
    from roadwatch.pipeline.detect import detect

    sc = scenario("unmapped_beside", noise, **CURVE)
    events = detect(sc.recording, sc.lanes, load_config("default"))
    assert [e for e in events if e.counts and e.type in ALARMS] == []


def test_cli_writes_a_curved_scenario(cli, tmp_path):
    from roadwatch.io.lanes import read_lanes
    from roadwatch.io.table import read_table

    out = tmp_path / "bent"
    res = cli(
        "simulate", out, "--kind", "normal", "--seed", "1", "--duration", "30",
        "--radius", "800", "--heading", "45", "--fov-length", "600",
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    meta = json.loads((out / "meta.json").read_text())
    assert meta["road"] == {
        "n_lanes": 3,
        "radius_m": 800.0,
        "heading_deg": 45.0,
        "fov_start_m": 1000.0,
        "fov_end_m": 1600.0,
        "length_m": 2200.0,
    }
    rec = read_table(out / "tracks.parquet")
    lanes = read_lanes(out / "lanes.geojson")
    loc = lanes.locate(rec.x, rec.y)
    assert (loc.lane >= 0).mean() > 0.99  # every vehicle is on a lane of the written map
    # ... and drives along it
    assert np.median(np.cos(rec.yaw[loc.lane >= 0] - loc.heading[loc.lane >= 0])) > 0.99
