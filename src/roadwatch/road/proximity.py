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
# boxes_overlap, per axis u1, v1, u2, v2: the other box's long and short half extent (rows of
# a1, b1, a2, b2) and which of |cos|, |sin| (rows of c, s) multiplies each
_OTHER_LONG = np.array([2, 2, 0, 0])
_OTHER_SHORT = np.array([3, 3, 1, 1])
_LONG_FACTOR = np.array([0, 1, 0, 1])
_SHORT_FACTOR = np.array([1, 0, 1, 0])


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
    # rows = the four axes u1, v1, u2, v2: projections of the centre offset on them
    p = np.abs(dx * np.array([ux1, -uy1, ux2, -uy2]) + dy * np.array([uy1, ux1, uy2, ux2]))
    # half extents a1, b1, a2, b2; the reach on axis k is its own box's half extent plus the
    # other box's projected: a1 + a2 c + b2 s, b1 + a2 s + b2 c, a2 + a1 c + b1 s, b2 + a1 s + b1 c
    half = 0.5 * np.array([len1, wid1, len2, wid2])
    cs = np.array([c, s])
    f_long, f_short = cs[_LONG_FACTOR], cs[_SHORT_FACTOR]
    m_all = np.asarray(margins, dtype=np.float64)[:, None, None]
    shrink = m_all[:, 0, 0] < 0
    out = np.empty((len(margins), len(dx)), dtype=bool)
    if shrink.any():  # shrinking: no half extent below 0 (exact form)
        hm = np.maximum(half + m_all[shrink], 0.0)
        reach = hm + hm[:, _OTHER_LONG] * f_long + hm[:, _OTHER_SHORT] * f_short
        out[shrink] = ~(p > reach).any(axis=1)
    if not shrink.all():  # growing: the reach grows linearly, base + margin * slope
        base = half + half[_OTHER_LONG] * f_long + half[_OTHER_SHORT] * f_short
        grow = m_all[~shrink] * (1.0 + c + s)
        out[~shrink] = ~(p > base + grow).any(axis=1)
    return tuple(out) if isinstance(margin, tuple) else out[0]
