"""Scenario plans, the road network's plain XML and request validation (no SUMO needed)."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from roadwatch.errors import InputError
from roadwatch.sim.network import EDGE_IDS, RoadSpec, plain_xml
from roadwatch.sim.scenarios import (
    KINDS,
    VEHICLE_TYPES,
    WARMUP_S,
    plan_scenario,
    recording_time,
    routes_xml,
    validate_request,
)
from roadwatch.sim.tracks import lane_index, wrap_angle


def test_plan_is_a_function_of_the_seed():
    a = plan_scenario("rear_end", 5, 120.0)
    b = plan_scenario("rear_end", 5, 120.0)
    c = plan_scenario("rear_end", 6, 120.0)
    assert a.to_dict() == b.to_dict()
    assert a.to_dict() != c.to_dict()


@pytest.mark.parametrize("kind", KINDS)
def test_incident_falls_inside_the_recording(kind):
    plan = plan_scenario(kind, 1, 60.0)
    if kind == "jam":
        # the queue head turns red 0..10 % of 60 s in, but at least 6 s after the start
        assert WARMUP_S + 6.0 - 1e-9 <= plan.incident_time <= WARMUP_S + 6.0 + 1e-9
    elif kind == "lane_closure":
        # closed before the recording starts, from 35..60 % along the FOV (1140..1240 m) to 2 m
        # before its end
        assert plan.incident_time == WARMUP_S
        assert 1140.0 <= plan.incident["start_x"] <= 1240.0
        assert plan.incident["end_x"] == 1398.0
        assert 1 <= plan.incident["lane"] <= 3
    else:
        # 15..30 % of 60 s is 9..18 s after the start, i.e. 89..98 s of simulation time
        assert WARMUP_S + 9.0 - 1e-9 <= plan.incident_time <= WARMUP_S + 18.0 + 1e-9
    if kind in ("breakdown_shoulder", "breakdown_lane"):
        road = plan.road
        assert road.fov_start_m < plan.incident["stop_x"] < road.fov_end_m
        assert (plan.incident["lane"] == 0) == (kind == "breakdown_shoulder")


def test_short_recordings_keep_a_lead_time():
    plan = plan_scenario("near_miss", 2, 30.0)
    assert plan.incident_time >= WARMUP_S + 6.0 - 1e-9  # 15 % of 30 s would be only 4.5 s


@pytest.mark.parametrize(
    ("kind", "duration", "hz", "field"),
    [
        ("crash", 60.0, 10, "kind"),
        ("normal", -5.0, 10, "duration"),
        ("normal", 10.0, 10, "duration"),
        ("normal", float("nan"), 10, "duration"),
        ("normal", 60.0, 12, "hz"),
    ],
)
def test_bad_requests(kind, duration, hz, field):
    with pytest.raises(InputError) as err:
        validate_request(kind, duration, hz)
    assert err.value.field == field


def test_recording_time_snaps_to_frames():
    assert recording_time(98.2, 10) == 18.2  # 98.2 - 80 would be 18.200000000000003
    assert recording_time(80.04, 25) == 0.04


def test_network_xml_matches_the_lane_map():
    spec = RoadSpec(n_lanes=3)
    nodes, edges = plain_xml(spec, jam_light=True, wrong_way=True)
    n = ET.fromstring(nodes)
    e = ET.fromstring(edges)
    xs = [float(node.get("x")) for node in n if node.get("id").startswith("n")]
    assert xs == [0.0, 1000.0, 1400.0, 1460.0, 2000.0]
    # the node line is the left edge of the carriageway: 3.5 + 3 * 3.75 = 14.75 m
    assert {float(node.get("y")) for node in n if node.get("id").startswith("n")} == {14.75}
    assert [node.get("type") for node in n][3] == "traffic_light"
    main = [edge for edge in e if edge.get("id") in EDGE_IDS]
    assert [edge.get("id") for edge in main] == list(EDGE_IDS)
    for edge in main:
        lanes = edge.findall("lane")
        assert lanes[0].get("allow") == "emergency authority"
        assert [float(la.get("width")) for la in lanes] == [3.5, 3.75, 3.75, 3.75]
    ww = e.find("edge[@id='ww']")
    assert ww.get("from") == "w0" and ww.get("spreadType") == "center"
    # wrong-way lane on the centreline of lane "3": 3.5 + 2.5 * 3.75 = 12.875
    assert float(n.find("node[@id='w0']").get("y")) == pytest.approx(12.875)
    lm = spec.lane_map()
    for k in range(4):
        lane = lm.lane(lm.index_of(spec.lane_id(k)))
        assert lane.xy[0, 1] == pytest.approx(spec.lane_centre_y(k))
    assert spec.lane_centre_y(0) == 1.75 and spec.lane_centre_y(1) == 5.375


def test_lane_index_by_lateral_position():
    spec = RoadSpec(n_lanes=3)
    y = np.array([-0.1, 0.0, 3.49, 3.5, 7.24, 7.26, 14.7, 14.8])
    np.testing.assert_array_equal(
        lane_index(np.full(y.size, 1200.0), y, spec), [-1, 0, 0, 1, 1, 2, 3, -1]
    )


def test_wrap_angle():
    np.testing.assert_allclose(
        wrap_angle(np.array([0.0, 3 * np.pi / 2, -3 * np.pi / 2, np.pi])),
        [0.0, -np.pi / 2, np.pi / 2, np.pi],
    )


def test_routes_have_one_flow_per_type_with_the_demand():
    plan = plan_scenario("normal", 3, 60.0)
    root = ET.fromstring(routes_xml(plan))
    flows = root.findall("flow")
    assert [f.get("type") for f in flows] == [t.type_id for t in VEHICLE_TYPES]
    total = plan.demand_per_lane * 3 / 3600.0
    rates = [float(f.get("period")[4:-1]) for f in flows]
    assert sum(rates) == pytest.approx(total, rel=1e-5)
    assert root.find("route[@id='ww_route']") is None
    assert root.find("route[@id='ww_route']") is None
    ww = ET.fromstring(routes_xml(plan_scenario("wrong_way", 3, 60.0)))
    assert ww.find("route[@id='ww_route']").get("edges") == "ww"
