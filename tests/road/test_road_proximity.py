"""Near pairs (grid == exhaustive) and the oriented-box overlap test."""

from __future__ import annotations

import math

import numpy as np
import pytest

from roadwatch.road.proximity import boxes_overlap, near_pairs


def _ov(x2, y2, yaw2, margin=0.0, yaw1=0.0):
    one = lambda v: np.array([float(v)])  # noqa: E731
    return bool(
        boxes_overlap(
            one(0), one(0), one(math.cos(yaw1)), one(math.sin(yaw1)), one(4.0), one(2.0),
            one(x2), one(y2), one(math.cos(yaw2)), one(math.sin(yaw2)), one(4.0), one(2.0),
            margin,
        )[0]
    )  # fmt: skip


def test_axis_aligned_boxes():
    assert _ov(3.9, 0, 0)  # 4 m long boxes: overlap below 4 m apart
    assert not _ov(4.1, 0, 0)
    assert _ov(4.1, 0, 0, margin=0.1)  # grown by 0.1 each: reach 4.2
    assert not _ov(3.9, 0, 0, margin=-0.1)  # shrunk: reach 3.8
    assert _ov(0, 1.9, 0) and not _ov(0, 2.1, 0)


def test_rotated_box_corner():
    # second box turned 90 degrees: its half extents along x become 1 m
    assert _ov(2.9, 0, math.pi / 2)
    assert not _ov(3.1, 0, math.pi / 2)
    # 45 degrees: corner reaches sqrt(2^2+1^2)*cos(45-atan(1/2)) along x ~= 2.121
    reach = math.hypot(2, 1) * math.cos(math.pi / 4 - math.atan(0.5))
    assert _ov(2 + reach - 0.01, 0, math.pi / 4)
    assert not _ov(2 + reach + 0.01, 0, math.pi / 4)


@pytest.mark.parametrize(("n", "groups", "spread_m"), [(600, 4, 300.0), (400, 2, 12.0)])
def test_grid_equals_exhaustive(n: int, groups: int, spread_m: float) -> None:
    """The grid finds exactly the pairs of a test of every pair, each once, sorted by (i, j):
    sparse rows, and rows crowded into a few cells."""
    rng = np.random.default_rng(3)
    group = rng.integers(0, groups, n)
    x = rng.uniform(0, spread_m, n)
    y = rng.uniform(0, 30, n)
    reach = rng.uniform(1, 4, n)
    i, j = near_pairs(group, x, y, reach)
    dx, dy = x[None, :] - x[:, None], y[None, :] - y[:, None]
    r = reach[:, None] + reach[None, :]
    want = (dx * dx + dy * dy <= r * r) & (group[:, None] == group[None, :])
    wi, wj = np.nonzero(np.triu(want, 1))
    np.testing.assert_array_equal(i, wi)  # np.nonzero's order: by (i, j)
    np.testing.assert_array_equal(j, wj)
