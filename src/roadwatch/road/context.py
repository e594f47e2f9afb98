"""Lane context per frame: leader and follower in the lane, bumper-to-bumper gap, closing speed,
time-to-collision, time headway and the fastest vehicle ahead in the lane.

Vectorised over any number of frames at once: rows carry a group key (frame index x number of
lanes + lane) and are sorted by (group, s) once, so the cost is O(n log n) and one frame or a
whole recording go through the same code. Along-lane quantities use the lane's arc length ``s``,
so leaders are right on curves too. Units: m, m/s, s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

#: How many vehicles ahead in the lane are checked for lateral overlap when finding a leader.
LEADER_LOOKAHEAD = 3


@dataclass(frozen=True, eq=False, kw_only=True)
class LaneContext:
    """Per row (input order). ``leader``/``follower``: row index of the nearest vehicle ahead /
    behind in the same lane and frame (-1: none). ``gap_m``: leader's rear minus own front along
    the lane (negative when the boxes overlap). ``closing_mps``: own along-lane speed minus the
    leader's. ``ttc_s``: gap / closing while closing (0 when already overlapping), +inf otherwise.
    ``headway_s``: gap / own along-lane speed (+inf when not moving forward). ``n_ahead``: how
    many vehicles are ahead in the lane; :meth:`fastest_ahead` the highest speed among them.
    ``ahead``: the next vehicle ahead in the lane whether it overlaps laterally or not (-1:
    none), ``ahead_gap_m`` the gap to it. NaN gap/closing where there is no leader.
    """

    leader: np.ndarray
    follower: np.ndarray
    gap_m: np.ndarray
    closing_mps: np.ndarray
    ttc_s: np.ndarray
    headway_s: np.ndarray
    n_ahead: np.ndarray
    ahead: np.ndarray
    ahead_gap_m: np.ndarray
    speed: np.ndarray
    order: np.ndarray  # eligible rows sorted by (group, s)
    pos: np.ndarray  # per row: its position in ``order`` (-1: not eligible)

    def fastest_ahead(self, rows: np.ndarray) -> np.ndarray:
        """Per row of ``rows``: the highest known speed (m/s) among the vehicles ahead of it in
        its lane (paper's rule 3); NaN when none is ahead, -inf when none ahead has a known
        speed. Computed on demand (rules need it for few rows)."""
        out = np.full(len(rows), np.nan)
        sp_sorted = self.speed[self.order]
        for k, r in enumerate(np.asarray(rows).tolist()):
            n = int(self.n_ahead[r])
            if n <= 0:
                continue
            p = int(self.pos[r])
            seg = sp_sorted[p + 1 : p + 1 + n]
            seg = seg[np.isfinite(seg)]
            out[k] = seg.max() if len(seg) else -np.inf
        return out


def _sorted_order(group: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Indices sorting by (group, s), ties kept in input order (= ``np.lexsort((s, group))``):
    a stable sort by ``s``, then a stable (radix) sort by the integer group."""
    o1 = np.argsort(s, kind="stable")
    o2 = np.argsort(group[o1], kind="stable")
    return o1[o2]


def lane_context(
    group: np.ndarray,
    s: np.ndarray,
    length: np.ndarray,
    speed: np.ndarray,
    v_along: np.ndarray,
    eligible: np.ndarray,
    max_gap_m: float = np.inf,
    d: np.ndarray | None = None,
    width: np.ndarray | None = None,
    lateral_margin_m: float = 0.0,
) -> LaneContext:
    """Leader/follower relations of ``eligible`` rows within each ``group`` (int64 key).

    ``s`` m along the lane (vehicle centre), ``length`` m, ``speed`` m/s (magnitude),
    ``v_along`` m/s (velocity along the lane's direction). Ties in ``s`` keep input order.
    With ``d`` (lateral offset, m) and ``width`` (m), the leader is the nearest vehicle ahead
    among the next :data:`LEADER_LOOKAHEAD` that overlaps laterally (``|d_i - d_j| <=
    (w_i + w_j) / 2 + lateral_margin_m``): a vehicle beside one in a wide lane is no leader.
    Leaders farther than ``max_gap_m`` (bumper to bumper) are dropped.
    """
    n = len(s)
    # the output columns, allocated together (rows of three blocks)
    leader, follower, ahead, pos_of = np.full((4, n), -1, dtype=np.int64)
    gap, closing, ahead_gap = np.full((3, n), np.nan)
    ttc, headway = np.full((2, n), np.inf)
    n_ahead = np.zeros(n, dtype=np.int64)
    rows = eligible.nonzero()[0]
    order = rows[_sorted_order(group[rows], s[rows])] if len(rows) else rows
    lateral = d is not None and width is not None
    _relate(
        order, group, s, length, v_along, d if lateral else s, width if lateral else s, lateral,
        float(max_gap_m), float(lateral_margin_m), LEADER_LOOKAHEAD, leader, follower, ahead,
        pos_of, gap, closing, ahead_gap, ttc, headway, n_ahead,
    )  # fmt: skip
    return LaneContext(
        leader=leader, follower=follower, gap_m=gap, closing_mps=closing, ttc_s=ttc,
        headway_s=headway, n_ahead=n_ahead, ahead=ahead, ahead_gap_m=ahead_gap, speed=speed,
        order=order, pos=pos_of,
    )  # fmt: skip


@njit(cache=True)
def _relate(
    order,
    group,
    s,
    length,
    v_along,
    d,
    width,
    lateral,
    max_gap_m,
    lateral_margin_m,
    lookahead,
    leader,
    follower,
    ahead,
    pos_of,
    gap,
    closing,
    ahead_gap,
    ttc,
    headway,
    n_ahead,
):  # pragma: no cover - compiled
    """Fill the :class:`LaneContext` columns from the rows sorted by (group, s)."""
    m = len(order)
    end = m  # one past the last position of the current group, scanning backwards
    for p in range(m - 1, -1, -1):
        r = order[p]
        pos_of[r] = p
        if p + 1 < m and group[order[p + 1]] != group[r]:
            end = p + 1
        n_ahead[r] = end - 1 - p
        if p + 1 < end:
            q = order[p + 1]
            ahead[r] = q
            ahead_gap[r] = (s[q] - 0.5 * length[q]) - (s[r] + 0.5 * length[r])
    for p in range(m):
        r = order[p]
        for k in range(1, lookahead + 1):
            if p + k >= m or group[order[p + k]] != group[r]:
                break
            q = order[p + k]
            if lateral and abs(d[r] - d[q]) > 0.5 * (width[r] + width[q]) + lateral_margin_m:
                continue
            g_m = (s[q] - 0.5 * length[q]) - (s[r] + 0.5 * length[r])
            if g_m <= max_gap_m:
                leader[r] = q
                follower[q] = r  # positions ascend: the last one is the nearest behind
                gap[r] = g_m
                c = v_along[r] - v_along[q]
                closing[r] = c
                if c > 0:
                    ttc[r] = g_m / c if g_m > 0 else 0.0
                va = v_along[r]
                if va > 0:
                    headway[r] = max(g_m, 0.0) / va
            break
