"""Lane context: leaders, bumper-to-bumper gaps, TTC, headway, fastest ahead — hand-computed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from roadwatch.config import load_config
from roadwatch.road.context import lane_context
from roadwatch.road.lanes import Lane, LaneMap, straight_road
from roadwatch.rules.features import Frames, compute_features

CFG = load_config("default")


def _frames(x, y, vx, vy, length, width=None, cls=None, fkey=None):
    n = len(x)
    f = lambda v: np.asarray(v, dtype=np.float64)  # noqa: E731
    vx, vy = f(vx), f(vy)
    return Frames(
        fkey=np.zeros(n, np.int64) if fkey is None else np.asarray(fkey),
        t=np.zeros(n),
        cls=np.zeros(n, np.int8) if cls is None else np.asarray(cls, np.int8),
        x=f(x),
        y=f(y),
        yaw=np.full(n, np.nan),
        length=f(length),
        width=f(width if width is not None else [1.8] * n),
        vx=vx,
        vy=vy,
        speed=np.sqrt(vx * vx + vy * vy),
        accel=np.zeros(n),
        segment_start=np.zeros(n, dtype=bool),
        given_v=np.ones(n, dtype=bool),
    )


def test_straight_road_gap_ttc_headway_and_other_lane():
    lanes = straight_road(n_lanes=3)  # lane 1 centre y = 3.5 + 1.875, lane 2 y = 9.125
    y1, y2 = 5.375, 9.125
    # A: car at x=100 (4.5 m) 30 m/s; B: truck at x=120 (12 m) 20 m/s; C: lane 2 at x=110
    fr = _frames([100, 120, 110], [y1, y1, y2], [30, 20, 40], [0, 0, 0], [4.5, 12.0, 4.5])
    feat = compute_features(fr, lanes, CFG)
    ctx = feat.ctx
    assert list(ctx.leader) == [1, -1, -1]
    assert list(ctx.follower) == [-1, 0, -1]
    gap = (120 - 6.0) - (100 + 2.25)
    assert ctx.gap_m[0] == pytest.approx(gap)
    assert ctx.closing_mps[0] == pytest.approx(10.0)
    assert ctx.ttc_s[0] == pytest.approx(gap / 10.0)
    assert ctx.headway_s[0] == pytest.approx(gap / 30.0)
    assert math.isinf(ctx.ttc_s[1]) and np.isnan(ctx.gap_m[1])
    fastest = ctx.fastest_ahead(np.array([0, 2]))
    assert fastest[0] == pytest.approx(20.0) and ctx.n_ahead[0] == 1
    assert np.isnan(fastest[1])


def test_opening_gap_has_no_ttc_and_overlap_has_zero_ttc():
    lanes = straight_road(n_lanes=1)
    y = 5.375
    fr = _frames([0, 10, 50, 53], [y] * 4, [20, 25, 30, 10], [0] * 4, [4.5] * 4)
    ctx = compute_features(fr, lanes, CFG).ctx
    assert ctx.gap_m[0] == pytest.approx(5.5)
    assert math.isinf(ctx.ttc_s[0])  # leader faster
    assert ctx.gap_m[2] == pytest.approx(-1.5)
    assert ctx.ttc_s[2] == 0.0
    # fastest ahead of the first: max(25, 30, 10)
    assert ctx.fastest_ahead(np.array([0]))[0] == pytest.approx(30.0)
    assert list(ctx.n_ahead) == [3, 2, 1, 0]


def test_curved_lane_gap_along_arc():
    r = 200.0
    theta = np.linspace(0.0, math.pi / 2, 91)  # a vertex every degree
    xy = np.stack([r * np.sin(theta), r - r * np.cos(theta)], axis=1)
    lanes = LaneMap([Lane(lane_id="c", width=3.75, xy=xy)])
    chord = 2 * r * math.sin(math.radians(1.0) / 2)
    i, j = 10, 40  # vehicles on vertices 10 and 40: s = 10 chords and 40 chords
    px, py = xy[[i, j], 0], xy[[i, j], 1]
    head = theta[[i, j]]
    v = np.array([30.0, 10.0])
    fr = _frames(px, py, v * np.cos(head), v * np.sin(head), [4.0, 6.0])
    ctx = compute_features(fr, lanes, CFG).ctx
    gap = (j - i) * chord - (2.0 + 3.0)
    assert ctx.leader[0] == 1
    assert ctx.gap_m[0] == pytest.approx(gap, rel=1e-9)
    # the straight-line distance would be shorter than the arc
    assert np.hypot(*(xy[j] - xy[i])) - 5.0 < gap
    # at a vertex the lane heading is a chord's: half a degree off the vehicles' tangent
    assert ctx.closing_mps[0] == pytest.approx(20.0 * math.cos(math.radians(0.5)), rel=1e-9)


def test_frames_are_separate_groups():
    g = np.array([0, 0, 1, 1])
    s = np.array([0.0, 10.0, 5.0, 20.0])
    ctx = lane_context(g, s, np.full(4, 4.0), np.ones(4), np.ones(4), np.ones(4, bool))
    assert list(ctx.leader) == [1, -1, 3, -1]


def test_vehicle_beside_in_a_wide_lane_is_no_leader():
    # one 5 m wide group; B is 2.5 m to the left of A (no lateral overlap of 1.8 m cars),
    # C straight ahead: A's leader is C, not the nearer B; B (2.3 m beside C) has none
    g = np.zeros(3, dtype=np.int64)
    s = np.array([0.0, 6.0, 20.0])
    d = np.array([0.0, 2.5, 0.2])
    w = np.full(3, 1.8)
    ctx = lane_context(g, s, np.full(3, 4.5), np.ones(3), np.ones(3), np.ones(3, bool),
                       d=d, width=w)  # fmt: skip
    assert list(ctx.leader) == [2, -1, -1]
    assert ctx.gap_m[0] == pytest.approx(20.0 - 4.5)
    assert list(ctx.ahead) == [1, 2, -1]


def test_pedestrians_are_not_leaders():
    lanes = straight_road(n_lanes=1)
    y = 5.375
    fr = _frames([0, 20], [y, y], [20, 0], [0, 0], [4.5, 0.6], cls=[0, 6])
    ctx = compute_features(fr, lanes, CFG).ctx
    assert list(ctx.leader) == [-1, -1]


def test_follower_is_the_nearest_vehicle_behind_that_follows():
    # one wide lane, s ascending A (0), B (8), D (10, d=2.6), C (25): A follows B, B follows C
    # (D beside B does not overlap laterally); D is 2.5 m > 1.8 m beside C: no leader
    g = np.zeros(4, dtype=np.int64)
    s = np.array([0.0, 8.0, 25.0, 10.0])
    d = np.array([0.0, 0.3, 0.1, 2.6])
    ctx = lane_context(g, s, np.full(4, 4.0), np.ones(4), np.ones(4), np.ones(4, bool),
                       d=d, width=np.full(4, 1.8))  # fmt: skip
    assert list(ctx.leader) == [1, 2, -1, -1]
    assert list(ctx.follower) == [-1, 0, 1, -1]
    # without B, A's leader is C two positions ahead (D beside in between): C's follower is A
    keep = np.array([True, False, True, True])
    ctx = lane_context(g, s, np.full(4, 4.0), np.ones(4), np.ones(4), keep,
                       d=d, width=np.full(4, 1.8))  # fmt: skip
    assert list(ctx.leader) == [2, -1, -1, -1]
    assert list(ctx.follower) == [-1, -1, 0, -1]
    assert ctx.gap_m[0] == pytest.approx(25.0 - 4.0)
