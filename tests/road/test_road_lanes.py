from __future__ import annotations

import math

import numpy as np
import pytest

from roadwatch.errors import InputError
from roadwatch.road.lanes import KIND_NAMES, Lane, LaneMap, straight_road

# -- a circular-arc lane: centre (CX, CY), radius R, from angle A0 to A1 ---------------------------
CX, CY, R = 30.0, -20.0, 200.0
A0, A1 = -0.3, 1.2
N_SEG = 1500
DTHETA = (A1 - A0) / N_SEG
WIDTH = 3.6


def arc_lane(ccw: bool, lane_id: str = "arc", radius: float = R, width: float = WIDTH) -> Lane:
    a = np.linspace(A0, A1, N_SEG + 1)
    if not ccw:
        a = a[::-1]
    xy = np.column_stack([CX + radius * np.cos(a), CY + radius * np.sin(a)])
    return Lane(lane_id=lane_id, width=width, xy=xy)


def chord_tolerances(d: float, angle: float) -> tuple[float, float, float]:
    """Bounds of the polyline-vs-circle error (chords of angle DTHETA instead of the arc).

    d: sagitta R*dθ²/8; heading: the chord direction differs from the tangent by <= dθ/2;
    s: chord length is arc*(1 - dθ²/24), and the foot point on a chord differs from the radial
    projection by <= |d|*dθ/2 (+ sagitta effects); doubled for safety.
    """
    tol_d = 2 * (R * DTHETA**2 / 8) + 1e-9
    tol_h = DTHETA / 2 + 1e-9
    tol_s = 2 * (abs(d) * DTHETA / 2 + R * abs(angle) * DTHETA**2 / 24 + R * DTHETA**2 / 8) + 1e-9
    return tol_s, tol_d, tol_h


def wrap(a: np.ndarray | float) -> np.ndarray:
    return np.angle(np.exp(1j * np.asarray(a)))


@pytest.mark.parametrize("ccw", [True, False])
@pytest.mark.parametrize("phi", [A0 + 0.001, -0.1, 0.0, 0.4711, 1.0, A1 - 0.001])
@pytest.mark.parametrize("dr", [-1.7, -0.9, 0.0, 0.35, 1.2, 1.79])
def test_arc_lane_closed_form(ccw, phi, dr):
    lane_map = LaneMap([arc_lane(ccw)])
    r = R + dr
    x, y = CX + r * math.cos(phi), CY + r * math.sin(phi)
    loc = lane_map.locate(np.array([x]), np.array([y]))
    assert loc.lane.tolist() == [0]
    if ccw:
        # counter-clockwise travel: the centre is to the left, so inside (r < R) is d > 0
        s_true, d_true, h_true = R * (phi - A0), R - r, phi + math.pi / 2
    else:
        s_true, d_true, h_true = R * (A1 - phi), r - R, phi - math.pi / 2
    tol_s, tol_d, tol_h = chord_tolerances(d_true, phi - A0)
    assert loc.s[0] == pytest.approx(s_true, abs=tol_s)
    assert loc.d[0] == pytest.approx(d_true, abs=tol_d)
    assert abs(wrap(loc.heading[0] - h_true)) <= tol_h
    lane = lane_map.lane(0)
    assert lane.length == pytest.approx(R * (A1 - A0), rel=DTHETA**2 / 24 * 1.01)
    assert abs(wrap(lane.heading_at(s_true) - h_true)) <= tol_h + 1e-6


@pytest.mark.parametrize("ccw", [True, False])
def test_arc_point_at_inverts_locate(ccw):
    lane = arc_lane(ccw)
    lane_map = LaneMap([lane])
    rng = np.random.default_rng(1)
    s = rng.uniform(0.5, lane.length - 0.5, 2000)
    d = rng.uniform(-WIDTH / 2 * 0.99, WIDTH / 2 * 0.99, 2000)
    x, y = lane.point_at(s, d)
    # the closed form: on the circle at angle A0 + s/R (ccw) the point at radius R - d (ccw)
    phi = A0 + s / R if ccw else A1 - s / R
    r = R - d if ccw else R + d
    tol_s, tol_d, _ = chord_tolerances(WIDTH / 2, A1 - A0)
    np.testing.assert_allclose(np.hypot(x - CX, y - CY), r, atol=tol_d + tol_s * DTHETA)
    np.testing.assert_allclose(wrap(np.arctan2(y - CY, x - CX) - phi), 0.0, atol=tol_s / R)
    loc = lane_map.locate(x, y)
    assert loc.on_lane.all()
    # exact inverse except near a vertex, where the offset point may lie nearer the next chord
    np.testing.assert_allclose(loc.s, s, atol=tol_s)
    np.testing.assert_allclose(loc.d, d, atol=tol_d)
    assert np.mean(np.abs(loc.s - s) < 1e-9) > 0.9


@pytest.mark.parametrize("ccw", [True, False])
@pytest.mark.parametrize(
    ("phi", "dr"),
    [
        (0.5, WIDTH / 2 + 0.01),  # just outside the edge
        (0.5, -(WIDTH / 2 + 0.01)),
        (0.5, 25.0),
        (A0 - 0.002, 0.0),  # before/after the lane ends (0.4 m beyond)
        (A1 + 0.002, 0.0),
        (A0 - 0.5, 0.3),
    ],
)
def test_arc_off_lane(ccw, phi, dr):
    lane_map = LaneMap([arc_lane(ccw)])
    r = R + dr
    loc = lane_map.locate([CX + r * math.cos(phi)], [CY + r * math.sin(phi)])
    assert loc.lane.tolist() == [-1]
    assert np.isnan(loc.s).all() and np.isnan(loc.d).all() and np.isnan(loc.heading).all()
    assert not loc.on_lane.any()


def test_straight_road_ids_kinds_widths():
    m = straight_road(n_lanes=3, lane_width=3.75, shoulder_width=3.5, length=500.0)
    assert m.lane_ids == ("1", "2", "3", "shoulder")
    assert m.kinds == ("driving", "driving", "driving", "shoulder")
    assert [KIND_NAMES[k] for k in m.kind_codes] == list(m.kinds)
    assert m.is_shoulder.tolist() == [False, False, False, True]
    assert m.is_driving.tolist() == [True, True, True, False]
    np.testing.assert_array_equal(m.widths, [3.75, 3.75, 3.75, 3.5])
    np.testing.assert_array_equal(m.speed_limits, [130.0] * 4)
    np.testing.assert_array_equal(m.lengths, [500.0] * 4)
    assert m.roads == ("main",) * 4 and m.road_names == ("main",)
    assert m.index_of("2") == 1 and m.index_of(2) == 1
    with pytest.raises(KeyError):
        m.index_of("9")
    # centrelines: shoulder at y = 1.75, lane k at 3.5 + (k - 0.5) * 3.75
    np.testing.assert_allclose(m.lane(3).xy, [[0.0, 1.75], [500.0, 1.75]])
    np.testing.assert_allclose(m.lane(0).xy[:, 1], [5.375, 5.375])
    np.testing.assert_allclose(m.lane(2).xy[:, 1], [12.875, 12.875])
    # vertices padded by half the widest lane there (3.75 / 2) in every direction
    assert m.bounds == pytest.approx((-1.875, 0.0, 501.875, 14.75))
    # neighbours: left is the faster lane (higher number)
    assert m.neighbours(0) == (1, 3)
    assert m.neighbours(1) == (2, 0)
    assert m.neighbours(2) == (-1, 1)
    assert m.neighbours(3) == (0, -1)


@pytest.mark.parametrize(
    ("x", "y", "lane_id", "s", "d"),
    [
        (10.0, 1.75, "shoulder", 10.0, 0.0),
        (10.0, 0.2, "shoulder", 10.0, -1.55),
        (250.0, 3.6, "1", 250.0, -1.775),  # just past the shoulder edge (3.5)
        (250.0, 5.375 + 1.8, "1", 250.0, 1.8),
        (499.0, 9.0, "2", 499.0, -0.125),
        (0.5, 14.7, "3", 0.5, 1.825),
        (500.0, 12.875, "3", 500.0, 0.0),  # exactly at the end vertex
    ],
)
def test_straight_road_hand_placed(x, y, lane_id, s, d):
    m = straight_road(n_lanes=3, length=500.0)
    loc = m.locate([x], [y])
    assert m.lane_ids[loc.lane[0]] == lane_id
    assert loc.s[0] == pytest.approx(s)
    assert loc.d[0] == pytest.approx(d)
    assert loc.heading[0] == pytest.approx(0.0)


@pytest.mark.parametrize(
    ("x", "y"),
    [(10.0, -0.01), (10.0, 14.76), (10.0, 100.0), (-0.01, 5.0), (500.01, 9.0), (np.nan, 5.0)],
)
def test_straight_road_off_road_and_beyond_ends(x, y):
    m = straight_road(n_lanes=3, length=500.0)
    loc = m.locate([x], [y])
    assert loc.lane[0] == -1 and np.isnan(loc.s[0])


def test_straight_road_rotated_both_directions():
    heading = math.radians(30.0)
    m = straight_road(
        n_lanes=2, lane_width=3.5, shoulder_width=3.0, length=100.0, heading=heading,
        origin=(5.0, -7.0), both_directions=True,
    )  # fmt: skip
    assert m.lane_ids == ("1", "2", "shoulder", "1_b", "2_b", "shoulder_b")
    assert m.roads == ("main_a",) * 3 + ("main_b",) * 3
    assert m.road_index.tolist() == [0, 0, 0, 1, 1, 1]
    u = np.array([math.cos(heading), math.sin(heading)])
    n = np.array([-u[1], u[0]])  # left of the travel direction of road a
    o = np.array([5.0, -7.0])
    # road a: lane 2 centre at 3 + 1.5 * 3.5 = 8.25 left of the reference line; road b is the
    # mirror image about offset 10 (total width), so its lane 2 is at 11.75, lane 1 at 15.25.
    cases = [
        (o + 40 * u + 8.25 * n, "2", 40.0, 0.0, heading),
        (o + 40 * u + 9.0 * n, "2", 40.0, 0.75, heading),
        (o + 40 * u + 11.0 * n, "2_b", 60.0, 0.75, heading - math.pi),
        (o + 40 * u + 15.0 * n, "1_b", 60.0, 0.25, heading - math.pi),
        (o + 40 * u + 19.0 * n, "shoulder_b", 60.0, -0.5, heading - math.pi),
    ]
    pts = np.array([c[0] for c in cases])
    loc = m.locate(pts[:, 0], pts[:, 1])
    for k, (_, lane_id, s, d, h) in enumerate(cases):
        assert m.lane_ids[loc.lane[k]] == lane_id
        assert loc.s[k] == pytest.approx(s, abs=1e-9)
        assert loc.d[k] == pytest.approx(d, abs=1e-9)
        assert abs(wrap(loc.heading[k] - h)) < 1e-12
    # neighbours never cross to the opposite carriageway
    assert m.neighbours(1) == (-1, 0)
    assert m.neighbours(4) == (-1, 3)


def test_overlapping_lanes_nearest_centreline_wins():
    # a ramp merging into lane "1" at a shallow angle: both 4 m wide, they overlap near the merge
    main = Lane(lane_id="1", width=4.0, xy=[[0.0, 0.0], [200.0, 0.0]])
    ramp = Lane(lane_id="r", width=4.0, kind="ramp", xy=[[0.0, -6.0], [100.0, -1.0]])
    m = LaneMap([main, ramp])
    # at x = 80 the ramp centreline is at y = -2.0 (slope 0.05): y = -1.2 is 1.2 m from lane 1
    # and 0.8 m (times cos) from the ramp, so the ramp wins; y = -0.8 is nearer lane 1.
    loc = m.locate([80.0, 80.0, 150.0, 10.0], [-1.2, -0.8, -1.2, -4.0])
    assert loc.lane.tolist() == [1, 0, 0, 1]
    slope = 0.05
    assert loc.d[0] == pytest.approx(0.8 / math.sqrt(1 + slope**2))
    assert loc.d[1] == pytest.approx(-0.8)
    assert loc.heading[0] == pytest.approx(math.atan(slope))


def test_point_at_and_heading_at_polyline():
    lane = Lane(lane_id="L", width=3.0, xy=[[0, 0], [10, 0], [10, 0], [10, 10]])
    assert lane.length == 20.0
    x, y = lane.point_at(np.array([0.0, 5.0, 10.0, 15.0, 20.0]), 1.0)
    np.testing.assert_allclose(x, [0.0, 5.0, 9.0, 9.0, 9.0])
    np.testing.assert_allclose(y, [1.0, 1.0, 0.0, 5.0, 10.0])
    np.testing.assert_allclose(lane.heading_at([2.0, 12.0]), [0.0, math.pi / 2])
    # the repeated vertex is kept in xy (written back as given)
    assert lane.xy.shape == (4, 2)


def test_locate_many_points_matches_brute_force():
    """A curvy multi-lane map: the grid-indexed answer equals a brute-force all-segments answer."""
    rng = np.random.default_rng(7)
    t = np.linspace(0, 300, 301)
    base = np.column_stack([t, 15 * np.sin(t / 40)])
    tang = np.gradient(base, axis=0)
    tang /= np.linalg.norm(tang, axis=1)[:, None]
    nrm = np.column_stack([-tang[:, 1], tang[:, 0]])
    lanes = [Lane(lane_id=str(k), width=3.5, xy=base + (k * 3.5) * nrm) for k in range(4)]
    m = LaneMap(lanes)
    x = rng.uniform(-10, 310, 20000)
    y = rng.uniform(-30, 45, 20000)
    loc = m.locate(x, y)
    # brute force, lane by lane and segment by segment
    best = np.full(len(x), np.inf)
    lane_bf = np.full(len(x), -1)
    for i, lane in enumerate(lanes):
        a, b = lane.xy[:-1], lane.xy[1:]
        ab = b - a
        L = np.linalg.norm(ab, axis=1)
        px = x[:, None] - a[None, :, 0]
        py = y[:, None] - a[None, :, 1]
        tt = (px * ab[:, 0] + py * ab[:, 1]) / L
        dist = np.hypot(
            px - np.clip(tt, 0, L) * ab[:, 0] / L, py - np.clip(tt, 0, L) * ab[:, 1] / L
        )
        k = dist.argmin(axis=1)
        dmin = dist[np.arange(len(x)), k]
        tk = tt[np.arange(len(x)), k]
        inside = (dmin <= 1.75) & ~((k == 0) & (tk < -1e-3)) & ~((k == len(L) - 1) & (tk > L[-1]))
        better = inside & (dmin < best)
        best[better] = dmin[better]
        lane_bf[better] = i
    assert (lane_bf >= 0).sum() > 2000
    np.testing.assert_array_equal(loc.lane, lane_bf)
    np.testing.assert_allclose(np.abs(loc.d[lane_bf >= 0]), best[lane_bf >= 0], atol=1e-9)


def test_locate_shapes_and_empty():
    m = straight_road()
    loc = m.locate(np.empty(0), np.empty(0))
    assert len(loc) == 0 and loc.lane.dtype == np.int32
    loc = m.locate(5.0, 5.0)
    assert loc.lane.tolist() == [0]
    with pytest.raises(ValueError):
        m.locate([1.0, 2.0], [1.0])


def test_margin_widens_lanes():
    m = straight_road(n_lanes=1, shoulder_width=0.0, lane_width=4.0)
    assert m.locate([10.0], [4.05]).lane[0] == -1
    assert m.locate([10.0], [4.05], margin=0.1).lane[0] == 0


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"lane_id": "a", "width": 0.0, "xy": [[0, 0], [1, 0]]}, "width"),
        ({"lane_id": "a", "width": -3.0, "xy": [[0, 0], [1, 0]]}, "width"),
        ({"lane_id": "a", "width": float("nan"), "xy": [[0, 0], [1, 0]]}, "width"),
        ({"lane_id": "a", "width": "3.5", "xy": [[0, 0], [1, 0]]}, "width"),
        ({"lane_id": "a", "width": 3.0, "kind": "bus", "xy": [[0, 0], [1, 0]]}, "kind"),
        ({"lane_id": "", "width": 3.0, "xy": [[0, 0], [1, 0]]}, "lane_id"),
        ({"lane_id": 1.5, "width": 3.0, "xy": [[0, 0], [1, 0]]}, "lane_id"),
        ({"lane_id": "a", "width": 3.0, "xy": [[0, 0], [0, 0]]}, "geometry"),
        ({"lane_id": "a", "width": 3.0, "xy": [[0, 0]]}, "geometry"),
        ({"lane_id": "a", "width": 3.0, "xy": [0, 1, 2]}, "geometry"),
        ({"lane_id": "a", "width": 3.0, "xy": [[0, 0], [np.inf, 1]]}, "geometry"),
        ({"lane_id": "a", "width": 3.0}, "geometry"),
        ({"lane_id": "a", "width": 3.0, "speed_limit": -5, "xy": [[0, 0], [1, 0]]}, "speed_limit"),
    ],
)
def test_lane_validation(kwargs, field):
    with pytest.raises(InputError) as info:
        Lane(**kwargs)
    assert info.value.field == field
    assert f"field '{field}'" in str(info.value)


def test_lane_map_duplicate_ids_and_empty():
    a = Lane(lane_id="a", width=3.0, xy=[[0, 0], [1, 0]])
    b = Lane(lane_id="a", width=3.0, xy=[[0, 5], [1, 5]])
    with pytest.raises(InputError) as info:
        LaneMap([a, b])
    assert info.value.field == "lane_id" and info.value.row == 1
    with pytest.raises(InputError):
        LaneMap([])


def test_lane_kind_normalised_and_int_id():
    lane = Lane(lane_id=7, width=3.0, kind=" Shoulder", xy=[[0, 0], [1, 0]])
    assert lane.lane_id == "7" and lane.kind == "shoulder" and lane.kind_code == 1


# -- real data: NGSIM US-101 ------------------------------------------------------------------

NGSIM = ["USA_US101-6_1_T-1", "USA_US101-22_1_T-1"]
#: m: the NGSIM lane widths are per-lane means, so a few detections fall in slivers between two
#: lanes; they are at most this far beyond a lane edge.
NGSIM_SLIVER_M = 0.05
MAX_HEADING_DIFF = math.radians(30.0)


@pytest.mark.parametrize("scenario", NGSIM)
def test_ngsim_detections_on_lanes_along_their_heading(shared_data, scenario):
    import shapely

    from roadwatch.io.lanes import read_lanes
    from roadwatch.io.table import read_table

    folder = shared_data / "ngsim" / scenario
    lane_map = read_lanes(folder / "lanes.geojson")
    rec = read_table(folder / "tracks.csv")
    loc = lane_map.locate(rec.x, rec.y)
    on = loc.on_lane
    assert on.mean() > 0.999
    # the few off-lane ones sit in slivers between lanes: within NGSIM_SLIVER_M of a lane edge,
    # checked independently with shapely
    lines = [shapely.LineString(lane.xy) for lane in lane_map]
    for k in np.flatnonzero(~on):
        p = shapely.Point(rec.x[k], rec.y[k])
        gap = min(
            line.distance(p) - lane.width / 2 for line, lane in zip(lines, lane_map, strict=True)
        )
        assert 0 < gap < NGSIM_SLIVER_M
    assert lane_map.locate(rec.x, rec.y, margin=NGSIM_SLIVER_M).on_lane.all()
    # these vehicles drive along their lanes
    diff = np.abs(wrap(rec.yaw[on] - loc.heading[on]))
    assert diff.max() < MAX_HEADING_DIFF
    # s and |d| agree with shapely's projection onto the assigned lane
    sample = np.flatnonzero(on)[:: max(1, on.sum() // 200)]
    for k in sample:
        p = shapely.Point(rec.x[k], rec.y[k])
        line = lines[loc.lane[k]]
        assert loc.s[k] == pytest.approx(line.project(p), abs=1e-6)
        assert abs(loc.d[k]) == pytest.approx(line.distance(p), abs=1e-6)


def test_sparse_grid_index_gives_the_same_answer(monkeypatch):
    """Large maps use a sorted table of occupied cells instead of a dense grid: same results."""
    import roadwatch.road.lanes as lanes_module

    rng = np.random.default_rng(3)
    # far from the origin (UTM-like coordinates) and rotated
    dense_map = straight_road(n_lanes=4, heading=2.2, origin=(690_123.4, 5_334_567.8))
    dense_map.locate([0.0], [0.0])  # the index is built on the first call
    monkeypatch.setattr(lanes_module, "DENSE_GRID_MAX_CELLS", 0)
    sparse_map = straight_road(n_lanes=4, heading=2.2, origin=(690_123.4, 5_334_567.8))
    x0, y0, x1, y1 = dense_map.bounds
    x = rng.uniform(x0 - 20, x1 + 20, 50_000)
    y = rng.uniform(y0 - 20, y1 + 20, 50_000)
    a = dense_map.locate(x, y)
    b = sparse_map.locate(x, y)
    assert dense_map._grid(0.0).dense is True
    assert sparse_map._grid(0.0).dense is False
    assert a.on_lane.sum() > 100
    np.testing.assert_array_equal(a.lane, b.lane)
    np.testing.assert_array_equal(a.s, b.s)
    np.testing.assert_array_equal(a.d, b.d)
    # and the answers are right: lane k's centre line is at offset 3.5 + (k - 0.5) * 3.75
    u = np.array([math.cos(2.2), math.sin(2.2)])
    left = np.array([-u[1], u[0]])
    rel = np.column_stack([x - 690_123.4, y - 5_334_567.8])
    along, off = rel @ u, rel @ left
    for k, lane_id in enumerate(("1", "2", "3", "4")):
        centre = 3.5 + (k + 0.5) * 3.75
        on_k = a.lane == dense_map.index_of(lane_id)
        np.testing.assert_allclose(a.d[on_k], off[on_k] - centre, atol=1e-6)
        np.testing.assert_allclose(a.s[on_k], along[on_k], atol=1e-6)
        inside = (np.abs(off - centre) < 1.87) & (along > 0.01) & (along < 999.99)
        assert on_k[inside].all()


def test_ids_of():
    m = straight_road(n_lanes=2, length=100.0)
    loc = m.locate([10.0, 10.0, 10.0, 10.0], [1.0, 5.0, 9.0, 50.0])
    assert m.ids_of(loc).tolist() == ["shoulder", "1", "2", None]
    assert m.ids_of(np.array([1, -1])).tolist() == ["2", None]


def _curvy_map() -> LaneMap:
    t = np.linspace(0, 300, 61)
    base = np.column_stack([t, 15 * np.sin(t / 40)])
    tang = np.gradient(base, axis=0)
    tang /= np.linalg.norm(tang, axis=1)[:, None]
    nrm = np.column_stack([-tang[:, 1], tang[:, 0]])
    return LaneMap([Lane(lane_id=str(k), width=3.5, xy=base + (k * 3.5) * nrm) for k in range(3)])


@pytest.mark.parametrize("margin", [0.0, 0.3])
def test_locate_matches_a_brute_force_reference(margin):
    """Against shapely distances to every lane's whole polyline on a curvy map (many segments
    per lane, points near the ends, between lanes and off the map)."""
    from shapely.geometry import LineString, Point

    m = _curvy_map()
    rng = np.random.default_rng(11)
    x = np.concatenate([rng.uniform(-10, 310, 400), [0.0, 300.0, np.nan]])
    y = np.concatenate([rng.uniform(-5, 15, 400), [1.75, 0.0, 0.0]])
    loc = m.locate(x, y, margin=margin)
    lines = [LineString(m.lane(k).xy) for k in range(len(m))]
    checked = 0
    for i in range(len(x) - 1):
        p = Point(x[i], y[i])
        dist = np.array([ln.distance(p) for ln in lines])
        s = np.array([ln.project(p) for ln in lines])
        # on a lane: within half its width (+ margin), foot point not at (beyond) its ends
        inside = (
            (dist <= 1.75 + margin)
            & (s > 1e-6)
            & (s < np.array([ln.length for ln in lines]) - 1e-6)
        )
        ranked = np.sort(np.where(inside, dist, np.inf))
        if (ranked[0] < np.inf and ranked[1] - ranked[0] < 1e-6) or np.any(
            np.abs(dist - 1.75 - margin) < 1e-6
        ):
            continue  # a tie or an edge case: either answer is right
        want = int(np.argmin(np.where(inside, dist, np.inf))) if inside.any() else -1
        assert loc.lane[i] == want, i
        if want >= 0:
            checked += 1
            assert loc.s[i] == pytest.approx(s[want], abs=1e-9)
            assert abs(loc.d[i]) == pytest.approx(dist[want], abs=1e-9)
    assert checked > 50
    assert loc.lane[-1] == -1 and np.isnan(loc.s[-1])


def test_locate_of_one_point_equals_its_answer_in_a_batch():
    """The live driver locates one frame, the batch whole recordings: bit-identical answers."""
    m = _curvy_map()
    rng = np.random.default_rng(12)
    x, y = rng.uniform(-10, 310, 300), rng.uniform(-5, 15, 300)
    whole = m.locate(x, y, margin=0.3)
    for i in range(0, 300, 7):
        one = m.locate(x[i : i + 1], y[i : i + 1], margin=0.3)
        for a, b in zip(
            (one.lane, one.s, one.d, one.heading),
            (whole.lane, whole.s, whole.d, whole.heading),
            strict=True,
        ):
            np.testing.assert_array_equal(a, b[i : i + 1])
