"""Which simulated vehicles stand in a queue: the truth's own notion of "queued".

A vehicle is *queued* in a frame when it drives slowly in a driving lane and its slowness is
explained by what is ahead of it: a chain of slow vehicles, each at most :data:`QUEUE_GAP_M`
(bumper to bumper) behind the next in the same lane, that leads to a *blocker*. The truth knows
the blockers from the scripted incident (never from the sensors' view): the wrecks of a crash
and a broken-down vehicle once they stand in a driving lane, the wrong-way driver, the jam's
signal (out of sight past the field of view), and the start of a closed lane. A slow vehicle near
a blocker in any lane (from :data:`MERGE_ZONE_M` before it to :data:`PASS_ZONE_M` past its
front: the vehicles beside and behind a blockage that wait to merge or to pass) is explained too
and heads a chain of its own. Blockers themselves are never queued.

Rows are those of :class:`~roadwatch.sim.tracks.SimTracks` (all of the road, not only the FOV:
a queue's head may stand out of sight). Positions along the road are the box centre's ``x``
(the simulated carriageway runs along +x) with the box spanning ``x ± length / 2``.
Units: m, m/s, s.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from roadwatch.sim.tracks import SimTracks

#: m/s: a vehicle slower than this may be queued (20 km/h, a crawling queue included).
QUEUE_SPEED_MPS = 20.0 / 3.6
#: m: a queued vehicle is at most this far (bumper to bumper) behind the next in its lane (the
#: larger gaps of vehicles that wait to merge included).
QUEUE_GAP_M = 40.0
#: m: a slow vehicle whose front is up to this far before a blocker's rear, in any lane, ...
MERGE_ZONE_M = 120.0
#: m: ... or at most this far past the blocker's front, is explained by the blocker.
PASS_ZONE_M = 10.0


@dataclass(frozen=True)
class PlaceBlocker:
    """A blocker that is a place, not a vehicle: where a closed lane begins (``lane``: its SUMO
    index) or a signal stands (``lane`` ``None``: it stops every lane), ``x_m`` along the road,
    from ``t0`` to ``t1`` s (recording clock)."""

    x_m: float
    lane: int | None = None
    t0: float = -np.inf
    t1: float = np.inf


def _along(tr: SimTracks) -> tuple[np.ndarray, np.ndarray]:
    """(rear, front) of each row's box along the road, m."""
    half = 0.5 * tr.length
    return tr.x - half, tr.x + half


def queued_mask(
    tr: SimTracks, blocker_rows: np.ndarray, places: Sequence[PlaceBlocker] = ()
) -> np.ndarray:
    """Per row of ``tr``: whether the vehicle is queued (module docstring).

    ``blocker_rows``: bool per row, the rows in which a vehicle blocks the road (a wreck or a
    broken-down vehicle standing in a driving lane, the wrong-way driver); ``places``: the blocked
    places (a signal, a closed lane).
    """
    n = len(tr.t)
    out = np.zeros(n, dtype=bool)
    if n == 0:
        return out
    rear, front = _along(tr)
    driving = tr.lane >= 1
    slow = driving & (tr.speed < QUEUE_SPEED_MPS) & ~blocker_rows
    block = blocker_rows & driving
    # explained by a blocker in any lane: the zone around each blocker of the same frame
    head = np.zeros(n, dtype=bool)
    b_rows = np.flatnonzero(block)
    if b_rows.size:
        order = np.argsort(tr.frame[b_rows], kind="stable")
        b_rows = b_rows[order]
        b_frame = tr.frame[b_rows]
        cand = np.flatnonzero(slow)
        lo = np.searchsorted(b_frame, tr.frame[cand], side="left")
        hi = np.searchsorted(b_frame, tr.frame[cand], side="right")
        counts = hi - lo
        rep = np.repeat(cand, counts)
        idx = np.repeat(lo, counts) + (
            np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        )
        br = b_rows[idx]
        near = (front[rep] >= rear[br] - MERGE_ZONE_M) & (front[rep] <= front[br] + PASS_ZONE_M)
        head[rep[near]] = True
    for p in places:
        # a signal (every lane) explains the queue just before it; a closed lane the vehicles of
        # every lane before it (those in it merge, the others let them in)
        reach = QUEUE_GAP_M if p.lane is None else MERGE_ZONE_M
        near = (front >= p.x_m - reach) & (front <= p.x_m + PASS_ZONE_M)
        head |= slow & (tr.t >= p.t0) & (tr.t <= p.t1) & near
    # chains: per (frame, lane), front-most first; a link holds when the follower is slow and
    # close behind a slow (or blocking) leader
    rows = np.flatnonzero((driving & (np.cos(tr.yaw) > 0.0)) | block)
    order = rows[np.lexsort((-front[rows], tr.lane[rows], tr.frame[rows]))]
    same = np.zeros(order.size, dtype=bool)
    same[1:] = (tr.frame[order[1:]] == tr.frame[order[:-1]]) & (
        tr.lane[order[1:]] == tr.lane[order[:-1]]
    )
    leader = np.r_[order[0], order[:-1]]
    gap = rear[leader] - front[order]
    link = same & slow[order] & (gap <= QUEUE_GAP_M) & (slow[leader] | block[leader])
    ok = head[order] | block[order]
    # ok[i] = ok[i] or (link[i] and ok[i - 1]): within each run of links, ok spreads backwards
    seg_start = np.maximum.accumulate(np.where(~link, np.arange(order.size), 0))
    last_ok = np.maximum.accumulate(np.where(ok, np.arange(order.size), -1))
    chained = last_ok >= seg_start
    out[order] = chained & slow[order]
    return out


def stop_intervals(
    tr: SimTracks, mask: np.ndarray, merge_s: float, min_s: float
) -> list[tuple[str, np.ndarray]]:
    """Per vehicle, the runs of rows where ``mask`` holds (runs less than ``merge_s`` s apart
    are one), lasting at least ``min_s`` s: ``(vehicle, rows of the run)``, by start time."""
    rows = np.flatnonzero(mask)
    if rows.size == 0:
        return []
    vid = tr.vid[rows].astype(str)
    order = np.lexsort((tr.t[rows], vid))
    rows, vid = rows[order], vid[order]
    t = tr.t[rows]
    new = np.ones(rows.size, dtype=bool)
    new[1:] = (vid[1:] != vid[:-1]) | (np.diff(t) > merge_s)
    starts = np.flatnonzero(new)
    ends = np.r_[starts[1:], rows.size]
    out = [
        (str(vid[a]), rows[a:b])
        for a, b in zip(starts, ends, strict=True)
        if t[b - 1] - t[a] >= min_s
    ]
    out.sort(key=lambda item: (float(tr.t[item[1][0]]), item[0]))
    return out
