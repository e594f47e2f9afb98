"""The bend transform (curved, rotated roads) by hand-computed numbers, and its lane map.

The straight road's reference line is the carriageway's middle, ``y = 3.5 + 3 * 3.75 / 2 =
7.375`` m; the pivot is the FOV's middle, ``x = 1200`` m (FOV 1000..1400 m); the arc runs 200 m
beyond the FOV on both sides (800..1600 m) unless the bend is too tight for that.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from roadwatch.sim.network import RoadSpec

REF_Y = (3.5 + 3 * 3.75) / 2.0  # 7.375 m
PIVOT = 1200.0


def bend(**road):
    b = RoadSpec(**road).bend
    assert b is not None
    return b


def test_default_road_has_no_transform():
    assert RoadSpec().bend is None
    assert RoadSpec(n_lanes=2).is_default_geometry
    assert not RoadSpec(heading_deg=10.0).is_default_geometry
    assert not RoadSpec.with_fov(1000.0).is_default_geometry
    assert RoadSpec.with_fov(400.0) == RoadSpec()  # 400 m: the default road exactly


def test_left_bend_heading_north_by_hand():
    # R = 500 m bending left, heading north (90 deg) at the pivot: the centre of the circle is
    # 500 m to the west of the pivot, (700, 7.375). 500 * pi / 6 m past the pivot the road has
    # turned by 30 degrees (heading 120 deg); a point 2 m left of the reference line (towards the
    # centre) is 498 m from the centre in direction (sin 120, -cos 120) = (0.8660, 0.5).
    b = bend(radius_m=500.0, heading_deg=90.0)
    assert (b.s_a, b.s_b) == (800.0, 1600.0)
    s = PIVOT + 500.0 * math.pi / 6.0
    x, y = b.points(np.array([s]), np.array([REF_Y + 2.0]))
    assert x[0] == pytest.approx(700.0 + 498.0 * math.sqrt(3.0) / 2.0, abs=1e-9)  # 1131.277
    assert y[0] == pytest.approx(REF_Y + 498.0 * 0.5, abs=1e-9)  # 256.375
    assert math.degrees(float(b.heading(np.array([s]))[0])) == pytest.approx(120.0)
    # the pivot itself stays where it is, heading north
    x0, y0 = b.points(np.array([PIVOT]), np.array([REF_Y]))
    assert (x0[0], y0[0]) == pytest.approx((PIVOT, REF_Y))
    # velocity along the road (10 m/s) 2 m inside the bend: 0.996 of it, pointing at 120 deg
    vx, vy = b.velocities(np.array([s]), np.array([REF_Y + 2.0]), np.array([10.0]), np.zeros(1))
    assert (vx[0], vy[0]) == pytest.approx((9.96 * -0.5, 9.96 * math.sqrt(3.0) / 2.0))
    # across the road (1 m/s to the left) it is not scaled: 1 m/s at 210 deg
    vx, vy = b.velocities(np.array([s]), np.array([REF_Y + 2.0]), np.zeros(1), np.array([1.0]))
    assert (vx[0], vy[0]) == pytest.approx((-math.sqrt(3.0) / 2.0, -0.5))


def test_right_bend_heading_east_by_hand():
    # R = 500 m bending right from heading east: 30 degrees on, the reference line is at
    # x = 1200 + 500 sin 30 = 1450, y = 7.375 - 500 (1 - cos 30) = -59.62.
    b = bend(radius_m=-500.0)
    x, y = b.points(np.array([PIVOT + 500.0 * math.pi / 6.0]), np.array([REF_Y]))
    assert x[0] == pytest.approx(1450.0, abs=1e-9)
    assert y[0] == pytest.approx(REF_Y - 500.0 * (1.0 - math.sqrt(3.0) / 2.0), abs=1e-9)


def test_beyond_the_arc_the_road_runs_straight_on_the_end_tangent():
    # R = 500 left, heading east: the arc ends 400 m past the pivot, turned by 0.8 rad; 50 m on
    # the road is straight along that heading.
    b = bend(radius_m=500.0)
    end = 0.8
    ex, ey = PIVOT + 500.0 * math.sin(end), REF_Y + 500.0 * (1.0 - math.cos(end))
    x, y = b.points(np.array([1650.0]), np.array([REF_Y]))
    assert (x[0], y[0]) == pytest.approx((ex + 50.0 * math.cos(end), ey + 50.0 * math.sin(end)))
    # off the arc the speed is not scaled
    vx, vy = b.velocities(np.array([1650.0]), np.array([REF_Y + 3.0]), np.ones(1), np.zeros(1))
    assert math.hypot(vx[0], vy[0]) == pytest.approx(1.0)


def test_rotated_straight_road_by_hand():
    b = bend(heading_deg=90.0)  # no bend, heading north: +x becomes +y, +y becomes -x
    x, y = b.points(np.array([1300.0]), np.array([REF_Y + 1.0]))
    assert (x[0], y[0]) == pytest.approx((PIVOT - 1.0, REF_Y + 100.0))


def test_tight_bend_shortens_the_arc_to_half_a_circle():
    # FOV 1000 m (1000..2000) on R = 400: half a circle is 1256.6 m, so 128.3 m each side
    b = bend(radius_m=400.0, fov_end_m=2000.0, length_m=2600.0)
    margin = (math.pi * 400.0 - 1000.0) / 2.0
    assert (b.s_a, b.s_b) == pytest.approx((1000.0 - margin, 2000.0 + margin))


def test_bent_lane_map_agrees_with_bent_positions():
    road = RoadSpec(radius_m=-600.0, heading_deg=130.0)
    lanes = road.lane_map()
    b = road.bend
    assert lanes.lane_ids == ("1", "2", "3", "shoulder")
    # lane centres of the straight frame, all along the FOV, land on their lane, on its centre
    xs = np.linspace(1000.0, 1400.0, 41)
    for k in range(4):
        x, y = b.points(xs, np.full(xs.size, road.lane_centre_y(k)))
        loc = lanes.locate(x, y)
        assert set(lanes.ids_of(loc)) == {road.lane_id(k)}
        assert np.abs(loc.d).max() < 0.01  # chord error of 5 m vertices on R ~ 600: < 1 cm
        # lateral offsets survive: 1 m left of the centre is d = +1
        x1, y1 = b.points(xs, np.full(xs.size, road.lane_centre_y(k) + 1.0))
        assert lanes.locate(x1, y1).d == pytest.approx(np.ones(xs.size), abs=0.01)
    # lane lengths: the arc (800 m of the reference line) is (1 - kappa d) as long at offset d;
    # kappa = -1/600; lane "1" is 2 m right of the reference line (d = -2): 2000 - 800 * 2/600
    assert lanes.lengths[0] == pytest.approx(2000.0 - 800.0 * 2.0 / 600.0, abs=0.01)
    assert lanes.lengths[2] == pytest.approx(2000.0 + 800.0 * 5.5 / 600.0, abs=0.01)


def test_bend_tracks_turns_heading_and_scales_speed():
    from roadwatch.sim.tracks import SimTracks, bend_tracks

    n = 2
    tr = SimTracks(
        t=np.zeros(n),
        frame=np.zeros(n, dtype=np.int64),
        vid=np.array(["a", "b"], dtype=object),
        cls=np.zeros(n, dtype=np.int8),
        x=np.array([PIVOT, PIVOT + 500.0 * math.pi / 6.0]),
        y=np.array([REF_Y, REF_Y + 2.0]),
        front_x=np.zeros(n),
        yaw=np.zeros(n),
        speed=np.array([20.0, 10.0]),
        length=np.full(n, 4.6),
        width=np.full(n, 1.85),
        height=np.full(n, 1.5),
        lane=np.array([2, 2]),
        in_fov=np.ones(n, dtype=bool),
    )
    out = bend_tracks(tr, bend(radius_m=500.0, heading_deg=90.0))
    assert np.degrees(out.yaw) == pytest.approx([90.0, 120.0])
    assert out.speed == pytest.approx([20.0, 9.96])
    assert (out.length == tr.length).all() and (out.lane == tr.lane).all()
    assert bend_tracks(tr, None) is tr


@pytest.mark.parametrize(
    ("road", "message"),
    [
        ({"radius_m": 150.0}, "radius must be 0"),
        ({"radius_m": 250.0, "fov_end_m": 1900.0}, "more than half a circle"),
        ({"heading_deg": 720.0}, "heading must be"),
        ({"radius_m": float("inf")}, "finite"),
    ],
)
def test_bad_geometry_is_refused(road, message):
    with pytest.raises(ValueError, match=message):
        RoadSpec(**road)


def test_curved_road_variant_is_drawn_from_kind_and_seed():
    from roadwatch.errors import InputError
    from roadwatch.sim.scenarios import road_for

    a = road_for("curved", "jam", 2)
    assert a == road_for("curved", "jam", 2)  # seeded
    draws = [road_for("curved", k, s) for k in ("jam", "normal") for s in range(2, 8)]
    assert all(400.0 <= abs(r.radius_m) <= 3000.0 for r in draws)
    assert all(400.0 <= r.fov_length_m <= 1000.0 for r in draws)
    assert len({r.heading_deg for r in draws}) == len(draws)
    assert road_for("straight", "jam", 2) == RoadSpec()
    with pytest.raises(InputError, match="unknown road 'bent'"):
        road_for("bent", "jam", 2)


def test_unmapped_vehicles_that_would_meet_mapped_traffic_are_left_out():
    from roadwatch.sim.tracks import SimTracks, drop_unmapped_conflicts

    # frame 0: slip car "um_a" at x = 100 (its centre 1.125 m right of lane 3's car's), 4 m
    # along from the lane-3 car "m": bounds overlap (4 < 4.6 + 0.5, 1.125 < 1.85 + 0.5).
    # "um_b" passes 10 m away (10 > 4.6 + 0.5): kept; so is the mapped car.
    vid = np.array(["m", "um_a", "um_b", "m", "um_b"], dtype=object)
    n = vid.size
    tr = SimTracks(
        t=np.array([0.0, 0.0, 0.0, 0.1, 0.1]),
        frame=np.array([0, 0, 0, 1, 1]),
        vid=vid,
        cls=np.zeros(n, dtype=np.int8),
        x=np.array([104.0, 100.0, 114.0, 107.0, 113.0]),
        y=np.array([12.875, 14.0, 14.0, 12.875, 14.0]),
        front_x=np.zeros(n),
        yaw=np.array([0.0, np.pi, np.pi, 0.0, np.pi]),
        speed=np.full(n, 10.0),
        length=np.full(n, 4.6),
        width=np.full(n, 1.85),
        height=np.full(n, 1.5),
        lane=np.array([3, 3, 3, 3, 3]),
        in_fov=np.ones(n, dtype=bool),
    )
    out, dropped = drop_unmapped_conflicts(tr, "um_", edge_y=14.75, clearance_m=0.5)
    assert dropped == 1 and list(out.vid) == ["m", "um_b", "m", "um_b"]
    # frame 1: um_b is 6 m from the car (6 > 5.1): no conflict; at 5 m it would be one
    tr2 = SimTracks(
        **{**{f: getattr(tr, f) for f in tr.__dataclass_fields__}, "x": tr.x - [0, 0, 0, 0, 1.0]}
    )
    assert drop_unmapped_conflicts(tr2, "um_", edge_y=14.75, clearance_m=0.5)[1] == 2
