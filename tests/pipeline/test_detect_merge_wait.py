"""A car waiting for a gap at the end of an acceleration lane is no incident; one that breaks
down there still is (issue 25). The map: a 3-lane carriageway (1 km) with a 400-m acceleration
lane on its right that ends beside lane 1; traffic on lane 1 passes every 3 s at 25 m/s."""

from __future__ import annotations

import numpy as np
import pytest

from roadwatch.config import load_config
from roadwatch.pipeline.detect import detect, run_stream
from roadwatch.recording import Recording
from roadwatch.road.lanes import Lane, LaneMap, straight_road

LANE1_Y, RAMP_Y = 5.375, 1.75
HZ = 10.0


def _map() -> LaneMap:
    main = [ln for ln in straight_road() if ln.kind == "driving"]
    ramp = Lane(
        lane_id="ramp",
        width=3.5,
        kind="ramp",
        road=main[0].road,
        speed_limit=80.0,
        xy=np.array([[0.0, RAMP_Y], [400.0, RAMP_Y]]),
    )
    return LaneMap([*main, ramp])


def _recording(
    stops: dict[str, tuple[float, float, float]],
    duration: float,
    y: float = RAMP_Y,
    traffic_y: float = LANE1_Y,
) -> Recording:
    """``stops``: id -> (x m, from s, until s) of a car (1.8 m wide) standing at ``y`` (the
    ramp's centreline), then driving on at 20 m/s; plus the lane-1 traffic at ``traffic_y``."""
    t = np.round(np.arange(0.0, duration, 1.0 / HZ), 6)
    ts, ids, xs, ys, vs = [], [], [], [], []
    for k in range(-14, int(duration / 3.0) + 12):  # lane 1: one car every 3 s, from t = 0 on
        x = -300.0 + 25.0 * (t - 3.0 * k)
        m = (x >= 0) & (x <= 1000)
        ts.append(t[m]), ids.append(np.full(m.sum(), f"c{k}")), xs.append(x[m])
        ys.append(np.full(m.sum(), traffic_y)), vs.append(np.full(m.sum(), 25.0))
    for tid, (x0, t0, t1) in stops.items():
        m = t >= t0
        x = np.where(t[m] < t1, x0, x0 + 20.0 * (t[m] - t1))
        keep = x <= 1000
        ts.append(t[m][keep]), ids.append(np.full(keep.sum(), tid)), xs.append(x[keep])
        ys.append(np.full(keep.sum(), y))
        vs.append(np.where(t[m][keep] < t1, 0.0, 20.0))
    n = sum(len(a) for a in ts)
    return Recording.from_columns(
        np.concatenate(ts), np.concatenate(ids), np.concatenate(xs), np.concatenate(ys),
        classes=np.full(n, "CAR"), vx=np.concatenate(vs), vy=np.zeros(n),
        width=np.full(n, 1.8), length=np.full(n, 4.5),
    )  # fmt: skip


def _alarms(rec, lanes, cfg, tid):
    events = detect(rec, lanes, cfg)
    live = run_stream(rec, lanes, cfg)
    assert [e.to_dict() for e in events] == [e.to_dict() for e in live]  # live = batch
    return {
        e.type
        for e in events
        if tid in e.track_ids and e.counts and e.type in ("standing_vehicle", "breakdown")
    }


def test_the_map_knows_the_ramp_merges_into_lane_1():
    lanes = _map()
    assert lanes.merge_targets[lanes.index_of("ramp")] == lanes.index_of("1")
    assert (np.delete(lanes.merge_targets, lanes.index_of("ramp")) == -1).all()


@pytest.mark.parametrize("wait_s", [5.0, 25.0])
def test_a_merge_wait_raises_no_alarm(wait_s):
    lanes = _map()
    rec = _recording({"w": (385.0, 2.0, 2.0 + wait_s)}, 60.0)
    assert _alarms(rec, lanes, load_config(), "w") == set()
    # the paper preset has no such rule: the same wait is a standing vehicle there
    assert "standing_vehicle" in _alarms(rec, lanes, load_config("paper"), "w")


def test_a_stop_far_from_the_end_is_still_a_standing_vehicle():
    lanes = _map()
    rec = _recording({"s": (200.0, 2.0, 27.0)}, 60.0)
    assert "standing_vehicle" in _alarms(rec, lanes, load_config(), "s")


def test_a_breakdown_at_the_ramp_end_is_still_a_breakdown():
    lanes = _map()
    cfg = load_config()
    stand = cfg.breakdown.min_s + cfg.standing.merge_wait_max_s + 30.0
    rec = _recording({"b": (385.0, 2.0, 2.0 + stand)}, stand + 20.0)
    assert "breakdown" in _alarms(rec, lanes, cfg, "b")


@pytest.mark.parametrize(
    ("x", "y", "alarm"),
    [
        (385.0, 4.2, set()),  # centre in lane 1, box 0.6 m over the ramp: halfway through its merge
        (300.0, 4.2, set()),  # the same 100 m before the ramp's end
        (385.0, 4.8, set()),  # box 0.4 m clear of the ramp's end: letting a merger in
        (300.0, 4.8, {"standing_vehicle"}),  # the same 100 m before the end: a stop in lane 1
    ],
)
def test_a_car_halfway_over_or_beside_the_end_still_waits(x, y, alarm):
    """Lane 1's traffic passes it on the lane's far side (its boxes clear of the car's)."""
    lanes = _map()
    assert lanes.locate(x, y).lane[0] == lanes.index_of("1")
    rec = _recording({"h": (x, 2.0, 22.0)}, 60.0, y=y, traffic_y=LANE1_Y + 1.5)
    assert _alarms(rec, lanes, load_config(), "h") == alarm
