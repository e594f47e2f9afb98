"""Nearby pairs of objects in the same frame and oriented-box contact tests.

:func:`near_pairs` finds every pair of rows in the same group (frame) whose centres are closer
than the sum of their per-row reach radii; small groups are checked exhaustively, larger inputs
through a uniform grid (cells at least as large as the largest possible reach), so the result is
the same set either way. :func:`boxes_overlap` is the separating-axis test for oriented
rectangles, with a margin that grows (or, negative, shrinks) both boxes. Units: m.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

#: Rows up to which :func:`near_pairs` tests all pairs of one group directly.
EXHAUSTIVE_MAX = 256


@lru_cache(maxsize=64)
def _triu(n: int) -> tuple[np.ndarray, np.ndarray]:
    i, j = np.triu_indices(n, k=1)
    return i.astype(np.int64), j.astype(np.int64)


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
        i, j = _triu(n)
    else:
        i, j = _grid_candidates(group, x, y, 2.0 * float(reach.max()))
    dx = x[j] - x[i]
    dy = y[j] - y[i]
    r = reach[i] + reach[j]
    ok = dx * dx + dy * dy <= r * r
    i, j = i[ok], j[ok]
    order = np.lexsort((j, i))
    return i[order], j[order]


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
    margins = margin if isinstance(margin, tuple) else (margin,)
    dx = x2 - x1
    dy = y2 - y1
    c = np.abs(ux1 * ux2 + uy1 * uy2)  # |u1.u2| = |v1.v2|
    s = np.abs(ux1 * uy2 - uy1 * ux2)  # |u1.v2| = |v1.u2|
    # projections of the centre offset on the four axes u1, v1, u2, v2
    p = (
        np.abs(dx * ux1 + dy * uy1),
        np.abs(-dx * uy1 + dy * ux1),
        np.abs(dx * ux2 + dy * uy2),
        np.abs(-dx * uy2 + dy * ux2),
    )
    # the reach on each axis grows linearly with the margin: base + margin * slope
    a1, b1, a2, b2 = 0.5 * len1, 0.5 * wid1, 0.5 * len2, 0.5 * wid2
    base = (a1 + a2 * c + b2 * s, b1 + a2 * s + b2 * c, a2 + a1 * c + b1 * s, b2 + a1 * s + b1 * c)
    slope = 1.0 + c + s
    out = []
    for m in margins:
        if m < 0:  # shrinking: no half extent below 0 (exact form)
            a1m, b1m = np.maximum(a1 + m, 0.0), np.maximum(b1 + m, 0.0)
            a2m, b2m = np.maximum(a2 + m, 0.0), np.maximum(b2 + m, 0.0)
            sep = p[0] > a1m + a2m * c + b2m * s
            sep |= p[1] > b1m + a2m * s + b2m * c
            sep |= p[2] > a2m + a1m * c + b1m * s
            sep |= p[3] > b2m + a1m * s + b1m * c
        else:
            grow = m * slope
            sep = p[0] > base[0] + grow
            sep |= p[1] > base[1] + grow
            sep |= p[2] > base[2] + grow
            sep |= p[3] > base[3] + grow
        out.append(~sep)
    return tuple(out) if isinstance(margin, tuple) else out[0]
