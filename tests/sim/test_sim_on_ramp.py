"""The on-ramp scenes (issue 25): an acceleration lane in the shoulder's place, its vehicles
waiting at its end for a gap in heavy traffic (``on_ramp``), or one of them broken down on it
while the others merge past (``breakdown_ramp``). The network and lane map are checked without
SUMO; the scenes (one SUMO run each) with it, and the detector on them."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from roadwatch.sim.network import (
    MERGED_EDGE,
    RAMP_EDGE,
    RAMP_LANE_ID,
    RAMP_PREFIX,
    RoadSpec,
    connections_xml,
    plain_xml,
)
from roadwatch.sim.run import sumo_available
from roadwatch.sim.scenarios import RAMP_LENGTH_M, plan_scenario, routes_xml
from roadwatch.sim.tracks import lane_index

RAMP_END = 1150.0


def test_the_acceleration_lane_takes_the_shoulders_place():
    spec = RoadSpec(n_lanes=3, ramp_end_m=RAMP_END)
    assert spec.node_x == (0.0, 1000.0, RAMP_END, 1400.0, 1460.0, 2000.0)
    assert spec.edge_ids == ("up", "fov", MERGED_EDGE, "down", "tail")
    assert spec.edges["fov"] == (1000.0, RAMP_END)
    _, edges = plain_xml(spec, jam_light=False, wrong_way=False)
    e = ET.fromstring(edges)
    first_lane = {edge.get("id"): edge.find("lane") for edge in e if edge.find("lane") is not None}
    assert first_lane["fov"].get("allow") is None  # the acceleration lane: open to all
    for eid in ("up", MERGED_EDGE, "down", "tail"):
        assert first_lane[eid].get("allow") == "emergency authority"  # the shoulder
    ramp = e.find(f"edge[@id='{RAMP_EDGE}']")
    assert ramp.get("to") == "n1" and ramp.get("numLanes") == "1"
    # the ramp's shape ends on the acceleration lane's centreline at the FOV's start
    assert ramp.get("shape").split()[-1] == "1000.000,1.750"
    con = ET.fromstring(connections_xml(spec))
    into = [(c.get("from"), c.get("fromLane"), c.get("toLane"), c.get("pass")) for c in con]
    assert (RAMP_EDGE, "0", "0", "true") in into
    assert [(f, a, b) for f, a, b, _ in into if f == "up"] == [
        ("up", str(k), str(k)) for k in range(4)
    ]
    assert connections_xml(RoadSpec()) is None


def test_lane_map_and_lane_index():
    spec = RoadSpec(n_lanes=3, ramp_end_m=RAMP_END)
    lm = spec.lane_map()
    ramp = lm.index_of(RAMP_LANE_ID)
    assert lm.lane(ramp).kind == "ramp"
    assert lm.lane(ramp).length == pytest.approx(RAMP_END - 1000.0)
    assert lm.merge_targets[ramp] == lm.index_of("1")
    shoulder = lm.lane(lm.index_of("shoulder"))
    assert shoulder.xy[0, 0] == pytest.approx(RAMP_END)  # the shoulder goes on beyond its end
    assert (
        spec.ramp_index == 4 and spec.lane_id(4) == RAMP_LANE_ID and spec.lane_id(0) == "shoulder"
    )
    x = np.array([990.0, 1000.0, 1149.0, 1150.0, 1100.0, 1100.0])
    y = np.array([1.75, 1.75, 1.75, 1.75, 5.0, -0.5])
    np.testing.assert_array_equal(lane_index(x, y, spec), [0, 4, 4, 0, 1, -1])
    assert not spec.is_default_geometry and spec.geometry_dict()["ramp_end_m"] == RAMP_END
    with pytest.raises(ValueError, match="ramp_end_m"):
        RoadSpec(ramp_end_m=1380.0)  # ends less than 50 m before the FOV's end


def test_plan_draws_the_ramp():
    plan = plan_scenario("on_ramp", 11, 300.0, 10)
    road = plan.road
    assert RAMP_LENGTH_M[0] <= road.ramp_end_m - road.fov_start_m <= RAMP_LENGTH_M[1]
    assert plan.incident["lane"] == road.ramp_index and plan.incident["ramp"] > 0
    routes = ET.fromstring(routes_xml(plan))
    ramp_route = routes.find("route[@id='ramp_route']").get("edges").split()
    assert ramp_route == [RAMP_EDGE, *road.edge_ids[1:]]
    assert any(f.get("id").startswith(RAMP_PREFIX) for f in routes.findall("flow"))
    bd = plan_scenario("breakdown_ramp", 11, 300.0, 10)
    assert bd.road.fov_start_m < bd.incident["stop_x"] < bd.road.ramp_end_m


sim = pytest.mark.skipif(not sumo_available(), reason="SUMO (roadwatch[sim]) is not installed")
_cache: dict[str, object] = {}


def scene(kind: str, duration: float):
    from roadwatch.sim.simulate import simulate

    if kind not in _cache:
        _cache[kind] = simulate(kind, 1, duration, 10, "clean")
    return _cache[kind]


def _alarms(sc, types=("accident", "breakdown", "standing_vehicle", "standing_shoulder")):
    from roadwatch.config import load_config
    from roadwatch.pipeline.detect import detect, run_stream

    cfg = load_config()
    events = detect(sc.recording, sc.lanes, cfg)
    live = run_stream(sc.recording, sc.lanes, cfg)
    assert [e.to_dict() for e in events] == [e.to_dict() for e in live]  # live = batch
    return [e for e in events if e.type in types]


@pytest.mark.sim
@sim
def test_merge_waits_raise_no_alarm():
    sc = scene("on_ramp", 150.0)
    tr, road = sc.tracks, sc.plan.road
    # vehicles from the ramp stand at the acceleration lane's end, the longest for >= 5 s
    waiting = (tr.lane == road.ramp_index) & (tr.speed < 0.1) & tr.in_fov
    waiting &= road.ramp_end_m - tr.front_x <= 30.0
    vids, rows = np.unique(tr.vid[waiting], return_counts=True)
    assert all(str(v).startswith(RAMP_PREFIX) for v in vids)
    assert rows.max() / sc.plan.rate_hz >= 5.0
    assert not [e for e in sc.events if e.type in ("standing_vehicle", "breakdown")]
    assert "accident" in sc.meta.absent_types
    # the detector: no alarm at all (nothing happens on this road)
    alarms = _alarms(sc)
    assert not alarms, [(e.type, e.start_time, e.lane_id) for e in alarms]


@pytest.mark.sim
@sim
def test_a_breakdown_on_the_ramp_is_found():
    sc = scene("breakdown_ramp", 200.0)
    true = [e for e in sc.events if e.type == "breakdown"]
    assert len(true) == 1 and true[0].lane_id == RAMP_LANE_ID
    found = [e for e in _alarms(sc, ("breakdown",)) if e.lane_id == RAMP_LANE_ID]
    assert len(found) == 1
    assert set(found[0].track_ids) == set(true[0].track_ids)
    assert abs(found[0].start_time - true[0].start_time) <= 1.0
