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
    m = len(rows)
    if m == 0:
        return LaneContext(
            leader, follower, gap, closing, ttc, headway, n_ahead, ahead, ahead_gap, speed,
            rows, pos_of,
        )  # fmt: skip
    order = rows[_sorted_order(group[rows], s[rows])]
    pos_of[order] = np.arange(m)
    gs = group[order]
    so = s[order]
    lo = length[order]
    rear = so - 0.5 * lo  # along the lane, sorted positions
    front = so + 0.5 * lo
    same_next = np.zeros(m, dtype=bool)
    same_next[:-1] = gs[1:] == gs[:-1]
    # vehicles ahead in the group: distance to the group's end
    new = np.ones(m, dtype=bool)
    new[1:] = ~same_next[:-1]
    gstart = new.nonzero()[0]
    gend = np.append(gstart[1:], m)
    n_ahead[order] = np.repeat(gend - 1, gend - gstart) - np.arange(m)
    nx_pos = same_next.nonzero()[0]
    a_cur, a_nxt = order[nx_pos], order[nx_pos + 1]
    ahead[a_cur] = a_nxt
    ahead_gap[a_cur] = rear[nx_pos + 1] - front[nx_pos]

    if d is None or width is None:
        cur_p, nxt_p = nx_pos, nx_pos + 1
    else:
        do = d[order]
        wo = width[order]
        cur_l, nxt_l = [], []
        todo = nx_pos  # positions still looking for a leader (with someone ahead)
        for k in range(1, LEADER_LOOKAHEAD + 1):
            cand = todo + k
            if k > 1:  # the next one (k = 1) exists and is in the group: todo is nx_pos
                ok = cand < m
                todo, cand = todo[ok], cand[ok]
                ok = gs[cand] == gs[todo]
                todo, cand = todo[ok], cand[ok]
            over = np.abs(do[todo] - do[cand]) <= 0.5 * (wo[todo] + wo[cand]) + lateral_margin_m
            cur_l.append(todo[over])
            nxt_l.append(cand[over])
            todo = todo[~over]
            if not len(todo):
                break
        cur_p = np.concatenate(cur_l)
        nxt_p = np.concatenate(nxt_l)
    g_m = rear[nxt_p] - front[cur_p]
    keep = g_m <= max_gap_m
    cur, nxt, g_m = order[cur_p[keep]], order[nxt_p[keep]], g_m[keep]
    leader[cur] = nxt
    follower[nxt] = cur
    gap[cur] = g_m
    c = v_along[cur] - v_along[nxt]
    closing[cur] = c
    with np.errstate(divide="ignore", invalid="ignore"):
        closing_in = c > 0
        t_c = np.where(
            closing_in, np.where(g_m > 0, g_m / np.where(closing_in, c, 1.0), 0.0), np.inf
        )
        va = v_along[cur]
        forward = va > 0
        h = np.where(forward, np.maximum(g_m, 0.0) / np.where(forward, va, 1.0), np.inf)
    ttc[cur] = t_c
    headway[cur] = h
    return LaneContext(
        leader, follower, gap, closing, ttc, headway, n_ahead, ahead, ahead_gap, speed,
        order, pos_of,
    )  # fmt: skip
