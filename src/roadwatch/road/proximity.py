"""Nearby pairs of objects in the same frame and oriented-box contact tests.

:func:`near_pairs` finds every pair of rows in the same group (frame) whose centres are closer
than the sum of their per-row reach radii; small groups are checked exhaustively, larger inputs
through a uniform grid (cells at least as large as the largest possible reach), so the result is
the same set either way. :func:`boxes_overlap` is the separating-axis test for oriented
rectangles, with a margin that grows (or, negative, shrinks) both boxes. Units: m.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: Rows up to which :func:`near_pairs` tests all pairs of one group directly.
EXHAUSTIVE_MAX = 256


def near_pairs(
    group: np.ndarray, x: np.ndarray, y: np.ndarray, reach: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Pairs ``(i, j)``, ``i < j`` row indices, of the same ``group`` with centre distance
    ``<= reach[i] + reach[j]`` (m). Returned sorted by (i, j)."""
    n = len(x)
    if n < 2:
        e = np.empty(0, dtype=np.int64)
        return e, e
    if n <= EXHAUSTIVE_MAX and (group[0] == group).all():
        return _all_pairs(x, y, np.ascontiguousarray(reach, dtype=np.float64))
    i, j = _grid_pairs(group, x, y, np.ascontiguousarray(reach, dtype=np.float64))
    order = np.lexsort((j, i))
    return i[order], j[order]


@njit(cache=True)
def _all_pairs(x, y, reach):  # pragma: no cover - compiled
    """Every near pair of one small group, tested directly; sorted by (i, j)."""
    n = len(x)
    count = 0
    ii = np.empty(n * (n - 1) // 2, dtype=np.int64)
    jj = np.empty_like(ii)
    for i in range(n):
        for j in range(i + 1, n):
            dx = x[j] - x[i]
            dy = y[j] - y[i]
            r = reach[i] + reach[j]
            if dx * dx + dy * dy <= r * r:
                ii[count] = i
                jj[count] = j
                count += 1
    return ii[:count], jj[:count]


#: Neighbour cells (dx, dy) a grid cell is paired with: itself and half of its 8 neighbours,
#: so that every pair of adjacent cells is visited once.
_HALF_NEIGHBOURHOOD = np.array([(0, 0), (0, 1), (1, -1), (1, 0), (1, 1)], dtype=np.int64)


def _grid_pairs(
    group: np.ndarray, x: np.ndarray, y: np.ndarray, reach: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Near pairs ``(min, max)`` from a grid whose cells are as large as the largest possible
    reach sum: only objects of the same or adjacent cells of one group are tested."""
    cell = max(2.0 * float(reach.max()), 1e-6)
    cx = np.floor((x - x.min()) / cell).astype(np.int64)
    cy = np.floor((y - y.min()) / cell).astype(np.int64) + 1
    ny = int(cy.max()) + 2
    nx = int(cx.max()) + 2
    g = np.unique(group, return_inverse=True)[1].reshape(-1).astype(np.int64)
    key = (g * nx + cx) * ny + cy
    del cx, cy, g
    order = np.argsort(key, kind="stable")
    return _cell_pairs(key[order], order, ny, x, y, reach, _HALF_NEIGHBOURHOOD)


@njit(cache=True)
def _cell_pairs(sk, order, ny, x, y, reach, offsets):  # pragma: no cover - compiled
    """The near pairs among rows sorted by cell key ``sk`` (``order``: their row indices):
    each row against the later rows of its own cell and every row of the neighbour cells
    ``offsets``; two passes (count, then fill), so only the pairs found are stored."""
    n = len(sk)
    total = 0
    ii = np.empty(0, dtype=np.int64)
    jj = np.empty(0, dtype=np.int64)
    for fill in range(2):
        if fill:
            ii = np.empty(total, dtype=np.int64)
            jj = np.empty(total, dtype=np.int64)
        count = 0
        for p in range(n):
            a = order[p]
            for k in range(len(offsets)):
                target = sk[p] + offsets[k, 0] * ny + offsets[k, 1]
                lo = np.searchsorted(sk, target)
                if k == 0:
                    lo = p + 1
                q = lo
                while q < n and sk[q] == target:
                    b = order[q]
                    i, j = min(a, b), max(a, b)
                    dx = x[j] - x[i]
                    dy = y[j] - y[i]
                    r = reach[i] + reach[j]
                    if dx * dx + dy * dy <= r * r:
                        if fill:
                            ii[count] = i
                            jj[count] = j
                        count += 1
                    q += 1
        total = count
    return ii, jj


def boxes_overlap(
    x1: np.ndarray,
    y1: np.ndarray,
    ux1: np.ndarray,
    uy1: np.ndarray,
    len1: np.ndarray,
    wid1: np.ndarray,
    x2: np.ndarray,
    y2: np.ndarray,
    ux2: np.ndarray,
    uy2: np.ndarray,
    len2: np.ndarray,
    wid2: np.ndarray,
    margin: float | tuple[float, ...] = 0.0,
) -> np.ndarray | tuple[np.ndarray, ...]:
    """Whether oriented rectangles overlap (separating-axis test), vectorised over pairs.

    Box k: centre ``(xk, yk)``, unit heading ``(uxk, uyk)``, full ``lenk`` along it and ``widk``
    across. ``margin`` m is added to every half extent (negative shrinks; a half extent never
    goes below 0). Touching counts. With a tuple of margins, one result per margin.
    """
    margins = np.asarray(margin if isinstance(margin, tuple) else (margin,), dtype=np.float64)
    f = lambda a: np.ascontiguousarray(a, dtype=np.float64)  # noqa: E731
    out = np.empty((len(margins), len(np.atleast_1d(x1))), dtype=np.bool_)
    _overlap(
        f(x1), f(y1), f(ux1), f(uy1), f(len1), f(wid1),
        f(x2), f(y2), f(ux2), f(uy2), f(len2), f(wid2), margins, out,
    )  # fmt: skip
    return tuple(out) if isinstance(margin, tuple) else out[0]


@njit(cache=True)
def _overlap(
    x1, y1, ux1, uy1, len1, wid1, x2, y2, ux2, uy2, len2, wid2, margins, out
):  # pragma: no cover - compiled
    """:func:`boxes_overlap` per pair and margin. On the four axes u1, v1, u2, v2 the centre
    offset's projection must not exceed the reach: the axis box's half extent plus the other
    box's projected, a1 + a2 c + b2 s, b1 + a2 s + b2 c, a2 + a1 c + b1 s, b2 + a1 s + b1 c
    (c = |u1.u2|, s = |u1.v2|)."""
    for k in range(len(x1)):
        dx = x2[k] - x1[k]
        dy = y2[k] - y1[k]
        c = abs(ux1[k] * ux2[k] + uy1[k] * uy2[k])
        s = abs(ux1[k] * uy2[k] - uy1[k] * ux2[k])
        p0 = abs(dx * ux1[k] + dy * uy1[k])
        p1 = abs(dx * -uy1[k] + dy * ux1[k])
        p2 = abs(dx * ux2[k] + dy * uy2[k])
        p3 = abs(dx * -uy2[k] + dy * ux2[k])
        for m in range(len(margins)):
            g = margins[m]
            if g < 0:  # shrinking: no half extent below 0
                a1 = max(0.5 * len1[k] + g, 0.0)
                b1 = max(0.5 * wid1[k] + g, 0.0)
                a2 = max(0.5 * len2[k] + g, 0.0)
                b2 = max(0.5 * wid2[k] + g, 0.0)
                grow = 0.0
            else:  # growing: the reach grows linearly, base + margin * slope
                a1, b1, a2, b2 = 0.5 * len1[k], 0.5 * wid1[k], 0.5 * len2[k], 0.5 * wid2[k]
                grow = g * (1.0 + c + s)
            out[m, k] = not (
                p0 > a1 + a2 * c + b2 * s + grow
                or p1 > b1 + a2 * s + b2 * c + grow
                or p2 > a2 + a1 * c + b1 * s + grow
                or p3 > b2 + a1 * s + b1 * c + grow
            )
