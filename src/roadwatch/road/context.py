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

#: How many vehicles ahead in the lane are checked for lateral overlap when finding a leader.
LEADER_LOOKAHEAD = 3


@dataclass(frozen=True, eq=False)
class LaneContext:
    """Per row (input order). ``leader``/``follower``: row index of the nearest vehicle ahead /
    behind in the same lane and frame (-1: none). ``gap_m``: leader's rear minus own front along
    the lane (negative when the boxes overlap). ``closing_mps``: own along-lane speed minus the
    leader's. ``ttc_s``: gap / closing while closing (0 when already overlapping), +inf otherwise.
    ``headway_s``: gap / own along-lane speed (+inf when not moving forward). ``max_speed_ahead``:
    the highest speed among all vehicles ahead in the lane (NaN: none ahead; -inf: only vehicles
    of unknown speed), ``n_ahead``: how many are ahead. ``ahead``: the next vehicle ahead in the
    lane whether it overlaps laterally or not (-1: none), ``ahead_gap_m`` the gap to it. NaN
    gap/closing where there is no leader.
    """

    leader: np.ndarray
    follower: np.ndarray
    gap_m: np.ndarray
    closing_mps: np.ndarray
    ttc_s: np.ndarray
    headway_s: np.ndarray
    max_speed_ahead: np.ndarray
    n_ahead: np.ndarray
    ahead: np.ndarray
    ahead_gap_m: np.ndarray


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
    leader = np.full(n, -1, dtype=np.int64)
    follower = np.full(n, -1, dtype=np.int64)
    gap = np.full(n, np.nan)
    closing = np.full(n, np.nan)
    ttc = np.full(n, np.inf)
    headway = np.full(n, np.inf)
    max_ahead = np.full(n, np.nan)
    n_ahead = np.zeros(n, dtype=np.int64)
    ahead = np.full(n, -1, dtype=np.int64)
    ahead_gap = np.full(n, np.nan)
    rows = np.flatnonzero(eligible)
    if len(rows) == 0:
        return LaneContext(
            leader, follower, gap, closing, ttc, headway, max_ahead, n_ahead, ahead, ahead_gap
        )
    g = group[rows]
    order = rows[np.lexsort((s[rows], g))]
    gs = group[order]
    m = len(order)
    same_next = np.zeros(m, dtype=bool)
    same_next[:-1] = gs[1:] == gs[:-1]
    # position of each row within its group and the group's size
    new = np.ones(m, dtype=bool)
    new[1:] = ~same_next[:-1]
    gid = np.cumsum(new) - 1
    gstart = np.flatnonzero(new)
    gend = np.append(gstart[1:], m)
    rank_in_group = np.arange(m) - gstart[gid]
    n_ahead[order] = (gend[gid] - gstart[gid]) - rank_in_group - 1
    nx_pos = np.flatnonzero(same_next)
    a_cur, a_nxt = order[nx_pos], order[nx_pos + 1]
    ahead[a_cur] = a_nxt
    ahead_gap[a_cur] = (s[a_nxt] - 0.5 * length[a_nxt]) - (s[a_cur] + 0.5 * length[a_cur])

    if d is None or width is None:
        has = same_next.copy()
        has[-1] = False
        cur = order[has]
        nxt = order[np.flatnonzero(has) + 1]
    else:
        pos = np.arange(m)
        found = np.full(m, -1, dtype=np.int64)
        for k in range(1, LEADER_LOOKAHEAD + 1):
            cand = np.minimum(pos + k, m - 1)
            ok = (pos + k < m) & (gs[cand] == gs) & (found < 0)
            a, b = order, order[cand]
            ok &= np.abs(d[a] - d[b]) <= 0.5 * (width[a] + width[b]) + lateral_margin_m
            found = np.where(ok, cand, found)
        cur = order[found >= 0]
        nxt = order[found[found >= 0]]
    g_m = (s[nxt] - 0.5 * length[nxt]) - (s[cur] + 0.5 * length[cur])
    keep = g_m <= max_gap_m
    cur, nxt, g_m = cur[keep], nxt[keep], g_m[keep]
    leader[cur] = nxt
    follower[nxt] = cur
    gap[cur] = g_m
    c = v_along[cur] - v_along[nxt]
    closing[cur] = c
    with np.errstate(divide="ignore", invalid="ignore"):
        t_c = np.where(c > 0, np.where(g_m > 0, g_m / np.where(c > 0, c, 1.0), 0.0), np.inf)
        va = v_along[cur]
        h = np.where(va > 0, np.maximum(g_m, 0.0) / np.where(va > 0, va, 1.0), np.inf)
    ttc[cur] = t_c
    headway[cur] = h

    # fastest vehicle ahead in the lane: segmented suffix maximum of exact dense speed ranks
    sp = speed[order]
    known = np.isfinite(sp)
    uniq, inv = np.unique(sp[known], return_inverse=True)
    rank = np.full(m, -1, dtype=np.int64)
    rank[known] = inv.reshape(-1)
    span = len(uniq) + 2
    n_groups = int(gid[-1]) + 1
    lift = (n_groups - 1 - gid[::-1]) * span
    incl_rev = np.maximum.accumulate(rank[::-1] + 1 + lift) - lift  # 0: unknown speed
    incl = incl_rev[::-1]
    excl = np.zeros(m, dtype=np.int64)
    excl[:-1] = np.where(same_next[:-1], incl[1:], -1)
    excl[-1] = -1
    values = np.concatenate([[-np.inf], uniq])
    out = np.where(excl < 0, np.nan, values[np.maximum(excl, 0)])
    max_ahead[order] = out
    return LaneContext(
        leader, follower, gap, closing, ttc, headway, max_ahead, n_ahead, ahead, ahead_gap
    )
