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
    i, j = _grid_candidates(group, x, y, 2.0 * float(reach.max()))
    dx = x[j] - x[i]
    dy = y[j] - y[i]
    r = reach[i] + reach[j]
    ok = dx * dx + dy * dy <= r * r
    i, j = i[ok], j[ok]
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


def _grid_candidates(
    group: np.ndarray, x: np.ndarray, y: np.ndarray, cell: float
) -> tuple[np.ndarray, np.ndarray]:
    """Candidate pairs from a grid with cells of side ``cell``: same or adjacent cells."""
    cell = max(cell, 1e-6)
    cx = np.floor((x - x.min()) / cell).astype(np.int64)
    cy = np.floor((y - y.min()) / cell).astype(np.int64) + 1
    ny = int(cy.max()) + 2
    nx = int(cx.max()) + 2
    g = np.unique(group, return_inverse=True)[1].reshape(-1).astype(np.int64)
    key = (g * nx + cx) * ny + cy
    order = np.argsort(key, kind="stable")
    sk = key[order]
    out_i = []
    out_j = []
    for dcx, dcy in ((0, 0), (0, 1), (1, -1), (1, 0), (1, 1)):
        target = sk + dcx * ny + dcy
        lo = np.searchsorted(sk, target, side="left")
        hi = np.searchsorted(sk, target, side="right")
        if dcx == 0 and dcy == 0:
            lo = np.maximum(lo, np.arange(len(sk)) + 1)
        cnt = np.maximum(hi - lo, 0)
        total = int(cnt.sum())
        if total == 0:
            continue
        src = np.repeat(np.arange(len(sk)), cnt)
        first = np.cumsum(cnt) - cnt
        dst = lo[src] + (np.arange(total) - first[src])
        out_i.append(order[src])
        out_j.append(order[dst])
    if not out_i:
        e = np.empty(0, dtype=np.int64)
        return e, e
    a = np.concatenate(out_i)
    b = np.concatenate(out_j)
    return np.minimum(a, b), np.maximum(a, b)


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
