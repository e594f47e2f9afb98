"""Blocked points: where a lane is closed or blocked by something the sensors do not see.

A road operator tells a closed lane from the traffic: vehicles in that lane stop one after
another at the same place and leave it by changing lanes, nobody drives through it. The
detector keeps that evidence per lane as *head exits*: a vehicle that, at its previous sample,
was slow (known speed below ``standing.queue_speed_kmh``) in a driving/ramp lane with no slow
vehicle ahead of it within ``standing.queue_gap_m`` (the head of whatever stands there), and
at this sample is in another lane of the same carriageway (the same track segment). The exit's
place is the lane position ``s`` (m) of that previous sample, its time this sample's (s).

Each lane remembers its ``standing.block_exits`` latest head exits (bounded memory, ordered by
time, then ``s``). A stop at ``s`` in a lane is explained by a blocked point when one of them
happened strictly before this frame, at most ``standing.block_memory_s`` ago, and lies from
``standing.block_behind_m`` behind to ``standing.queue_gap_m`` ahead of it: the vehicle waits
where the ones before it waited and left. A broken-down vehicle or a wreck is not explained by
its own queue: the vehicles behind it leave with it ahead of them (no head exit), and behind it
(``block_behind_m`` is less than a car's length plus the gap a queue keeps).

:func:`head_exits` finds the exits of rows given their previous samples (both drivers),
:func:`blocked_batch` answers a whole recording at once (vectorised per lane), and
:class:`BlockedState` the same frame by frame (O(objects) per frame, one table per lane).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from roadwatch.config import StandingConfig
from roadwatch.rules.features import Features
from roadwatch.rules.standing import KMH


def enabled(cfg: StandingConfig) -> bool:
    """Whether blocked points explain stops (``block_memory_s`` and ``block_exits`` > 0, and
    queues explain stops at all)."""
    return cfg.block_memory_s > 0 and cfg.block_exits > 0 and cfg.queue_gap_m > 0


def slow_head(feat: Features, cfg: StandingConfig) -> np.ndarray:
    """Per row: slow (known speed below ``queue_speed_kmh``) in a driving/ramp lane with no slow
    vehicle ahead in the lane within ``queue_gap_m``."""
    sp = feat.frames.speed
    slow = sp * KMH < cfg.queue_speed_kmh  # NaN: not known, not slow
    ahead = feat.ctx.ahead
    a = np.maximum(ahead, 0)
    queued = (ahead >= 0) & slow[a] & (feat.ctx.ahead_gap_m <= cfg.queue_gap_m)
    return slow & ~queued & feat.on_road_lane & feat.is_vehicle


def head_exits(
    lane: np.ndarray, road: np.ndarray, prev_lane: np.ndarray, prev_road: np.ndarray,
    prev_head: np.ndarray, segment_start: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """Rows that are a head exit (see the module docstring): the previous sample (``prev_*``,
    lane -1 where there is none) was a slow head in lane ``prev_lane`` and this one is in another
    lane of the same road, within the same track segment."""
    return (
        (prev_lane >= 0)
        & (lane >= 0)
        & (lane != prev_lane)
        & (road == prev_road)
        & prev_head
        & ~segment_start
    )


def _match(
    s: np.ndarray, t: np.ndarray, ex_s: np.ndarray, ex_t: np.ndarray, cfg: StandingConfig
) -> np.ndarray:
    """Per query (``s``, ``t``; rows of ``ex_*``: its lane's remembered exits, NaN none): a
    remembered exit within ``block_memory_s`` before ``t``, from ``block_behind_m`` behind to
    ``queue_gap_m`` ahead of ``s``."""
    ds = ex_s - s[:, None]
    age = t[:, None] - ex_t
    ok = (age > 0) & (age <= cfg.block_memory_s)
    ok &= (ds >= -cfg.block_behind_m) & (ds <= cfg.queue_gap_m)
    return ok.any(axis=1)


def exits_batch(
    feat: Features, key: np.ndarray, cfg: StandingConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Batch (rows sorted by track ``key``, time): every head exit's lane, lane position (m) and
    time (s), sorted by (lane, time, position); empty where blocked points are off."""
    n = len(key)
    if not enabled(cfg) or not n:
        return np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0)
    head = slow_head(feat, cfg)
    same = np.zeros(n, dtype=bool)
    same[1:] = key[1:] == key[:-1]
    prev = np.maximum(np.arange(n) - 1, 0)
    prev_lane = np.where(same, feat.lane[prev], -1)
    exit_ = head_exits(
        feat.lane, feat.road, prev_lane, feat.road[prev], head[prev] & same,
        feat.frames.segment_start,
    )  # fmt: skip
    ex = np.flatnonzero(exit_)
    ex_lane, ex_s, ex_t = prev_lane[ex].astype(np.int64), feat.s[prev[ex]], feat.frames.t[ex]
    order = np.lexsort((ex_s, ex_t, ex_lane))
    return ex_lane[order], ex_s[order], ex_t[order]


def blocked_batch(
    feat: Features, stand: np.ndarray, exits: tuple[np.ndarray, ...], cfg: StandingConfig
) -> np.ndarray:
    """Batch: the standing rows in a driving/ramp lane with a blocked point just ahead (see the
    module docstring), from the recording's head ``exits`` (:func:`exits_batch`)."""
    out = np.zeros(len(stand), dtype=bool)
    ex_lane, ex_s, ex_t = exits
    if not len(ex_lane) or not stand.any():
        return out
    q = np.flatnonzero(stand & feat.on_road_lane)
    k = cfg.block_exits
    for ln in np.unique(ex_lane):
        sel = ex_lane == ln
        ls, lt = ex_s[sel], ex_t[sel]
        rows = q[feat.lane[q] == ln]
        if not len(rows):
            continue
        tq = feat.frames.t[rows]
        end = np.searchsorted(lt, tq, side="left")  # exits strictly before the frame
        idx = end[:, None] - np.arange(1, k + 1)[None, :]  # the k latest of them
        valid = idx >= 0
        j = np.maximum(idx, 0)
        cs = np.where(valid, ls[j], np.nan)
        ct = np.where(valid, lt[j], np.nan)
        out[rows] = _match(feat.s[rows], tq, cs, ct, cfg)
    return out


def latest_exits(
    exits: tuple[np.ndarray, ...], lane_road: np.ndarray
) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """Batch: a function of (road, time s) samples giving the time of the latest head exit on a
    lane of that road at or before it (-inf: none), from the recording's ``exits``."""
    ex_lane, _, ex_t = exits
    ex_road = lane_road[ex_lane]
    by_road = {int(r): np.sort(ex_t[ex_road == r]) for r in np.unique(ex_road)}

    def latest(road: np.ndarray, t: np.ndarray) -> np.ndarray:
        out = np.full(len(t), -np.inf)
        for r, times in by_road.items():
            sel = np.flatnonzero(road == r)
            pos = np.searchsorted(times, t[sel], side="right")
            out[sel] = np.where(pos > 0, times[np.maximum(pos - 1, 0)], -np.inf)
        return out

    return latest


class BlockedState:
    """Live :func:`blocked_batch`: per slot its previous sample (lane, road, slow head), per lane
    its latest ``block_exits`` head exits (time s, lane position m)."""

    def __init__(self, cfg: StandingConfig, n_lanes: int, cap: int) -> None:
        self.cfg = cfg
        self.on = enabled(cfg)
        k = max(cfg.block_exits, 1)
        self._ex_t = np.full((n_lanes, k), np.nan)
        self._ex_s = np.full((n_lanes, k), np.nan)
        self._lane = np.full(cap, -1, dtype=np.int64)
        self._road = np.full(cap, -1, dtype=np.int64)
        self._s = np.full(cap, np.nan)
        self._head = np.zeros(cap, dtype=bool)

    def grow(self, cap: int) -> None:
        """Room for ``cap`` slots."""
        extra = cap - len(self._lane)
        self._lane = np.concatenate([self._lane, np.full(extra, -1, dtype=np.int64)])
        self._road = np.concatenate([self._road, np.full(extra, -1, dtype=np.int64)])
        self._s = np.concatenate([self._s, np.full(extra, np.nan)])
        self._head = np.concatenate([self._head, np.zeros(extra, dtype=bool)])

    def reset(self, slots: np.ndarray) -> None:
        """Forget the previous samples of ``slots`` (new tracks)."""
        self._lane[slots] = -1
        self._head[slots] = False

    def step(self, t: float, slots: np.ndarray, feat: Features, stand: np.ndarray) -> np.ndarray:
        """This frame's rows (``slots``): the standing ones with a blocked point just ahead; then
        remembers this frame's head exits and samples."""
        if not self.on:
            return np.zeros(len(slots), dtype=bool)
        cfg = self.cfg
        q = np.flatnonzero(stand & feat.on_road_lane)
        out = np.zeros(len(slots), dtype=bool)
        if len(q):
            ln = feat.lane[q]
            tq = np.full(len(q), t)
            out[q] = _match(feat.s[q], tq, self._ex_s[ln], self._ex_t[ln], cfg)
        prev_lane = self._lane[slots]
        exit_ = head_exits(
            feat.lane, feat.road, prev_lane, self._road[slots], self._head[slots],
            feat.frames.segment_start,
        )  # fmt: skip
        ex = np.flatnonzero(exit_)
        if len(ex):
            ex_lane, ex_s = prev_lane[ex], self._s[slots[ex]]
            for r in np.lexsort((ex_s, ex_lane)):  # few per frame; as the batch orders them
                self._push(int(ex_lane[r]), t, float(ex_s[r]))
        self._lane[slots] = feat.lane
        self._road[slots] = feat.road
        self._s[slots] = feat.s
        self._head[slots] = slow_head(feat, cfg)
        return out

    def latest(self, lane_road: np.ndarray, n_roads: int) -> np.ndarray:
        """Per road: the time of the latest head exit on one of its lanes so far, this frame's
        included (-inf: none)."""
        out = np.full(n_roads, -np.inf)
        last = self._ex_t[:, -1]
        known = np.isfinite(last)
        np.maximum.at(out, lane_road[known], last[known])
        return out

    def _push(self, lane: int, t: float, s: float) -> None:
        self._ex_t[lane, :-1] = self._ex_t[lane, 1:]
        self._ex_s[lane, :-1] = self._ex_s[lane, 1:]
        self._ex_t[lane, -1] = t
        self._ex_s[lane, -1] = s
