"""Conflicts (surrogate safety measures): encounters of following vehicles, their TTC, DRAC, MTTC,
PET, TET and TIT, and the conflicts among them (FHWA SSAM's definitions; docs/safety.md), with
the batch function and the live class side by side. The arithmetic is
:mod:`roadwatch.rules.ssm`'s.

An *encounter* is one follower behind one leader in the follower's lane (the lane context's
leader: :mod:`roadwatch.road.context`, the nearest vehicle ahead that overlaps it laterally)
over the frames the pair is seen; a pause of more than ``safety.encounter_gap_s`` starts a new
one (a frame in which another vehicle shows as the leader does not). Gap and closing speed are
smoothed by a least-squares line over ``safety.smooth_s`` centred on each frame of the
encounter (perception noise would otherwise dig false minima). Per frame of an encounter, with
``g`` the bumper-to-bumper gap along the lane (m) and ``dv`` the closing speed (follower's
along-lane speed minus the leader's, m/s):

* **TTC** = ``g / dv`` while closing (``dv > 0``), +inf otherwise (0 once the boxes overlap);
* **DRAC** = ``dv**2 / (2 g)``: the deceleration (m/s2) that would just avoid the collision;
* **MTTC** (Ozbay et al. 2008): the first time the gap closes with both vehicles keeping their
  accelerations, the smallest positive root of ``g = dv t + 0.5 da t**2`` (``da`` follower's
  minus leader's acceleration along their paths);
* **TET** / **TIT** (Minderhoud & Bovy 2001): the time spent with TTC <= ``ttc_max_s`` and the
  integral of ``ttc_max_s - TTC`` over it (s and s2), each frame weighted by the time to the
  encounter's next frame.

**PET** is defined where two paths merge: for an encounter that starts with a lane change,
the time between the leader's rear leaving the merge point and the follower's front reaching
it. The merge point is the leader's rear when it cut in, or the follower's front when it moved
in behind the leader (its lane change the later of the two); positions along the lane,
interpolated between frames, within
``pet_horizon_s`` and ``pet_max_rows`` detections of the lane change. NaN otherwise.

A **conflict** is an encounter whose minimum TTC falls to ``safety.ttc_max_s`` (or whose PET
to ``safety.pet_max_s``) while closing at ``min_closing_mps`` or more, for ``min_duration_s``
at least. Its type is SSAM's: ``lane_change`` when either vehicle changed lanes within
``lane_change_window_s`` before the encounter or their paths differ by
``lane_change_angle_deg``, ``crossing`` when they differ by ``crossing_angle_deg``, otherwise
``rear_end``; its severity comes from the minimum TTC and the maximum DRAC.

The batch function is vectorised over the recording (only the PET of lane-change encounters
loops, a few per minute). The live class folds each frame of an open encounter into the
encounter's minimum, maximum and sums as soon as its smoothing window is complete (half of
``smooth_s`` later), keeping only the frames the windows still need: its memory is bounded by
the number of open encounters, and a conflict is out as soon as its encounter has ended (a
pause of ``encounter_gap_s``) and its PET is known. Both give the same conflicts.

**Near misses** (:mod:`roadwatch.rules.near_miss`) are the frames of an encounter whose smoothed
TTC is at most ``near_miss.ttc_s`` while closing at ``near_miss.min_closing_mps`` or more (for
``near_miss.min_duration_s``): the live class finds them as it folds a frame and leaves them
in ``rows.near_misses`` for the pair stage; the batch function works out, per such frame, the
frame at which the live class folds it (:func:`near_misses`), so that both step the near-miss
assembler at the same frames.

Units: s, m, m/s, m/s2; angles in degrees.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numba import njit

from roadwatch.config import Config, SafetyConfig
from roadwatch.events import Event
from roadwatch.pipeline.events import NO_NEAR_MISSES, NearMisses, Update
from roadwatch.pipeline.stages import BatchRows, LiveRows, TrackTable, segment_age
from roadwatch.recording import Recording
from roadwatch.road.lanes import LaneMap
from roadwatch.rules import near_miss as nm_rules
from roadwatch.rules.features import Features
from roadwatch.rules.ssm import (
    WINDOW_EPS_S,
    Conflict,
    angle_deg,
    classify,
    crossing_time,
    frame_measures,
    frame_measures_1,
    interpolate_crossing,
    is_conflict,
    line_at,
    under_threshold,
)


# ------------------------------------------------------------------------------------- batch
@dataclass(frozen=True, eq=False)
class Encounters:
    """Every encounter of a recording, one entry each (columns of equal length): ``first`` /
    ``last`` (row of the first / last frame, follower side), ``leader_first`` (the leader's row
    in the first frame), ``at_min`` / ``leader_at_min`` (rows of the minimum TTC),
    ``min_ttc_s``, ``max_drac_mps2``, ``min_mttc_s``, ``tet_s``, ``tit_s2``, ``lane_change``
    (either vehicle changed lanes just before), ``moved_in`` (the follower's lane change is the
    later one), and the smoothed ``gap_m`` and ``closing_mps`` at the minimum TTC (the two it is
    computed from)."""

    first: np.ndarray
    last: np.ndarray
    leader_first: np.ndarray
    at_min: np.ndarray
    leader_at_min: np.ndarray
    min_ttc_s: np.ndarray
    max_drac_mps2: np.ndarray
    min_mttc_s: np.ndarray
    tet_s: np.ndarray
    tit_s2: np.ndarray
    lane_change: np.ndarray
    moved_in: np.ndarray
    gap_m: np.ndarray
    closing_mps: np.ndarray

    def __len__(self) -> int:
        return len(self.first)


def _last_lane_change(rec: Recording, lane: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Per row: the time (s) of its track's latest lane change up to this row (the first row in
    a new lane), -inf if none."""
    n = len(lane)
    idx = np.arange(n)
    same = np.zeros(n, dtype=bool)
    same[1:] = rec.track[1:] == rec.track[:-1]
    prev = np.concatenate([[-1], lane[:-1]])
    change = same & (lane != prev) & (lane >= 0) & (prev >= 0)
    start = np.maximum.accumulate(np.where(~same, idx, 0))  # the track's first row
    last = np.maximum.accumulate(np.where(change, idx, start))
    return np.where(change[last], t[last], -np.inf)


@njit(cache=True)
def _smooth(tl, v, starts, half, out):  # pragma: no cover - compiled
    """Per row of encounters (rows ``starts[g]`` to ``starts[g + 1]``, in time order): the line
    through ``v`` within ``half`` of its time (:func:`~roadwatch.rules.ssm.line_at`)."""
    for g in range(len(starts) - 1):
        s, e = starts[g], starts[g + 1]
        lo = s
        for i in range(s, e):
            while tl[lo] - tl[i] < -half:
                lo += 1
            hi = i + 1
            while hi < e and tl[hi] - tl[i] <= half:
                hi += 1
            out[i] = line_at(tl[lo:hi], v[lo:hi], tl[i], half)


def _smoothed(v: np.ndarray, tl: np.ndarray, starts: np.ndarray, width_s: float) -> np.ndarray:
    """``v`` smoothed per encounter by the line over ``width_s`` centred on each row (``tl``:
    time within the encounter, s)."""
    out = np.empty(len(v))
    bounds = np.append(starts, len(v)).astype(np.int64)
    _smooth(
        tl, np.ascontiguousarray(v, dtype=np.float64), bounds, 0.5 * width_s + WINDOW_EPS_S, out
    )
    return out


def settled_closing(
    feat: Features, rows: np.ndarray, lead: np.ndarray, age: np.ndarray, cfg: SafetyConfig
) -> np.ndarray:
    """The closing speed (m/s) of follower ``rows`` to their ``lead`` rows, NaN where either
    vehicle's speed is estimated (not the input's) in a track segment younger than
    ``min_track_age_s`` (``age`` per row, s). A frame
    whose closing speed is NaN has no smoothed one either (no line is read off samples on one
    side only)."""
    ok = feat.frames.given_v | (age >= cfg.min_track_age_s)
    settled = ok[rows] & ok[lead]
    return np.where(settled, feat.ctx.closing_mps[rows], np.nan)


@dataclass(frozen=True, eq=False)
class _Rows:
    """The encounter rows of a recording, by pair and time: ``rows`` (follower) and ``lead``,
    ``new`` (an encounter starts), ``starts`` (its first position), ``enc`` (its number), time
    ``t`` and time within the encounter ``tl``, the smoothed ``gap`` and ``dv``, and ``ttc``,
    ``drac``, ``mttc``."""

    rows: np.ndarray
    lead: np.ndarray
    new: np.ndarray
    starts: np.ndarray
    enc: np.ndarray
    t: np.ndarray
    tl: np.ndarray
    gap: np.ndarray
    dv: np.ndarray
    ttc: np.ndarray
    drac: np.ndarray
    mttc: np.ndarray


def _encounter_rows(
    feat: Features, rec: Recording, cfg: SafetyConfig, age: np.ndarray | None = None
) -> _Rows:
    """The encounter rows (:class:`_Rows`); ``age``: the rows' track-segment age (s), worked
    out here if not given."""
    ctx = feat.ctx
    fr = feat.frames
    t_all = fr.t
    rows = np.flatnonzero((ctx.leader >= 0) & feat.is_vehicle)
    # by pair, then time: a frame in which noise shows another leader does not split it
    rows = rows[np.lexsort((t_all[rows], rec.track[ctx.leader[rows]], rec.track[rows]))]
    lead = ctx.leader[rows]
    f_tr = rec.track[rows]
    l_tr = rec.track[lead]
    t = t_all[rows]
    n = len(rows)
    new = np.ones(n, dtype=bool)
    if n > 1:
        new[1:] = (
            (f_tr[1:] != f_tr[:-1])
            | (l_tr[1:] != l_tr[:-1])
            | (t[1:] - t[:-1] > cfg.encounter_gap_s)
        )
    starts = np.flatnonzero(new)
    enc = np.cumsum(new) - 1
    tl = t - t[starts][enc]  # time within the encounter (the live driver's clock too)
    gap = _smoothed(ctx.gap_m[rows], tl, starts, cfg.smooth_s)
    if age is None:
        age = segment_age(t_all, fr.segment_start)
    raw_dv = settled_closing(feat, rows, lead, age, cfg)
    dv = np.where(np.isnan(raw_dv), np.nan, _smoothed(raw_dv, tl, starts, cfg.smooth_s))
    ttc, dr, mt = frame_measures(gap, dv, fr.accel[rows] - fr.accel[lead], cfg.min_closing_mps)
    return _Rows(rows, lead, new, starts, enc, t, tl, gap, dv, ttc, dr, mt)


def encounters(feat: Features, rec: Recording, cfg: SafetyConfig) -> Encounters:
    """All encounters of a recording whose rows ``feat`` describes (rows sorted by track and
    time, as :class:`~roadwatch.recording.Recording` keeps them)."""
    er = _encounter_rows(feat, rec, cfg)
    rows, lead, new, starts, t, ttc = er.rows, er.lead, er.new, er.starts, er.t, er.ttc
    n = len(rows)
    # each frame stands for the time to the encounter's next frame (its last: the one before)
    dt = np.zeros(n)
    if n > 1:
        step = t[1:] - t[:-1]
        cont = ~new[1:]
        dt[:-1] = np.where(cont, step, 0.0)
        back = np.concatenate([[0.0], np.where(cont, step, 0.0)])
        dt = np.where(dt > 0, dt, back)
    tet_f, tit_f = under_threshold(ttc, dt, cfg)
    tet = np.add.reduceat(tet_f, starts) if n else np.zeros(0)
    tit = np.add.reduceat(tit_f, starts) if n else np.zeros(0)
    order = np.lexsort((ttc, er.enc))  # by encounter, then TTC: the first of each is its minimum
    at_min_local = order[np.searchsorted(er.enc[order], np.arange(len(starts)))]
    last_local = np.append(starts[1:], n) - 1
    lc = _last_lane_change(rec, feat.lane, feat.frames.t)
    t0 = t[starts]
    window = cfg.lane_change_window_s
    lc_f, lc_l = lc[rows[starts]], lc[lead[starts]]
    changed = (t0 - lc_f <= window) | (t0 - lc_l <= window)
    return Encounters(
        first=rows[starts],
        last=rows[last_local],
        leader_first=lead[starts],
        at_min=rows[at_min_local],
        leader_at_min=lead[at_min_local],
        min_ttc_s=ttc[at_min_local],
        max_drac_mps2=np.maximum.reduceat(er.drac, starts) if n else np.zeros(0),
        min_mttc_s=np.minimum.reduceat(er.mttc, starts) if n else np.zeros(0),
        tet_s=tet,
        tit_s2=tit,
        lane_change=changed,
        moved_in=lc_f > lc_l,
        gap_m=er.gap[at_min_local],
        closing_mps=er.dv[at_min_local],
    )


def _first_frame(
    ft: np.ndarray, guess: np.ndarray, ok: Callable[[np.ndarray], np.ndarray]
) -> np.ndarray:
    """Per item: the first frame index ``k`` (into the frame times ``ft``) at which ``ok(k)``
    holds, ``ok`` monotone in ``k``; ``len(ft)`` if none; ``guess`` within a step or two of it
    (the same float expression as the live driver's, so not a rounded equivalent)."""
    n = len(ft)
    k = np.clip(guess, 0, n)

    def holds(k: np.ndarray) -> np.ndarray:
        return (k < n) & ok(np.minimum(k, n - 1))

    while True:  # back while the frame before holds too
        back = (k > 0) & holds(k - 1)
        if not back.any():
            break
        k = k - back
    while True:  # on while it does not hold
        on = (k < n) & ~holds(k)
        if not on.any():
            break
        k = k + on
    return k


def near_misses(
    feat: Features, rec: Recording, cfg: Config, age: np.ndarray | None = None
) -> NearMisses:
    """The near-miss hits of a recording and the frame at which each is known: the first frame
    at which its smoothing window is complete (``safety.smooth_s / 2`` after it, the live
    driver's fold) or its encounter has ended (``encounter_gap_s`` after its last frame); a hit
    known after the last frame is dropped (the live driver does not step past the end).
    ``age``: the rows' track-segment age (s; the batch driver has it), worked out if not given."""
    nm, s = cfg.near_miss, cfg.safety
    ft = rec.frame_times
    if not nm.enabled or not len(ft):
        return NO_NEAR_MISSES
    er = _encounter_rows(feat, rec, s, age)
    ok = nm_rules.eligible(feat, nm)[er.rows] & (er.ttc <= nm.ttc_s) & (er.dv >= nm.min_closing_mps)
    # runs of such frames within each encounter: a hit once its run is min_duration_s old
    idx = np.arange(len(ok))
    run_start = ok.copy()
    run_start[1:] &= ~ok[:-1] | er.new[1:]
    first = np.maximum.accumulate(np.where(run_start, idx, 0))
    ok &= er.tl - er.tl[first] >= nm.min_duration_s
    j = np.flatnonzero(ok)
    if not len(j):
        return NO_NEAR_MISSES
    g = er.enc[j]
    t0 = er.t[er.starts[g]]
    tl = er.tl[j]
    half = 0.5 * s.smooth_s + WINDOW_EPS_S
    last_pos = np.append(er.starts[1:], len(er.rows)) - 1
    t_last = er.t[last_pos[g]]
    window = _first_frame(ft, np.searchsorted(ft, t0 + tl + half),
                          lambda k: (ft[k] - t0) - tl >= half)  # fmt: skip
    ended = _first_frame(ft, np.searchsorted(ft, t_last + s.encounter_gap_s),
                         lambda k: ft[k] - t_last > s.encounter_gap_s)  # fmt: skip
    known = np.minimum(window, ended)
    keep = known < len(ft)
    j, known = j[keep], known[keep]
    r, lr = er.rows[j], er.lead[j]
    fr = feat.frames
    names = rec.track_names
    return NearMisses(
        frame=known.astype(np.int64),
        follower=names[rec.track[r]].astype(object),
        leader=names[rec.track[lr]].astype(object),
        x=0.5 * (fr.x[r] + fr.x[lr]),
        y=0.5 * (fr.y[r] + fr.y[lr]),
        lane=feat.lane[r].astype(np.int64),
        t=er.t[j],
        start=er.t[first[j]],
        speed=fr.speed[r],
        lead_speed=fr.speed[lr],
        gap=er.gap[j],
        ttc=er.ttc[j],
    )


def batch(rows: BatchRows) -> list[Event]:
    """The conflicts stage in the batch driver: sets ``rows.near_misses`` (the conflicts
    themselves are :func:`conflicts`, asked for on their own); no events."""
    rows.near_misses = near_misses(rows.feat, rows.rec, rows.cfg, rows.segment_age)
    return []


def _lane_run(
    rec: Recording, feat: Features, row: int, lane: int, forward: bool, cfg: SafetyConfig
) -> np.ndarray:
    """The rows of ``row``'s track in ``lane`` without a break, from ``row`` on (``forward``)
    or up to it, in time order, within ``pet_horizon_s`` and ``pet_max_rows`` of ``row``."""
    tr = int(rec.track[row])
    lo, hi = int(rec.track_offsets[tr]), int(rec.track_offsets[tr + 1])
    rows = np.arange(row, hi) if forward else np.arange(row, lo - 1, -1)
    off = np.flatnonzero(feat.lane[rows] != lane)
    rows = rows[: off[0]] if len(off) else rows
    rows = rows[: cfg.pet_max_rows]
    t = feat.frames.t
    rows = rows[np.abs(t[rows] - t[row]) <= cfg.pet_horizon_s]
    return rows if forward else rows[::-1]


def pet(
    feat: Features, rec: Recording, follower_row: int, leader_row: int, moved_in: bool,
    cfg: SafetyConfig,
) -> float:  # fmt: skip
    """PET (s) of an encounter that starts with a lane change (module docstring): rows of the
    follower and the leader in its first frame; ``moved_in``: the follower changed lanes, not
    the leader."""
    fr = feat.frames
    lane = int(feat.lane[follower_row])
    t0 = float(fr.t[follower_row])
    if moved_in:  # merge point: the follower's front; when did the leader's rear leave it?
        run = _lane_run(rec, feat, leader_row, lane, False, cfg)
        rear = feat.s[run] - 0.5 * fr.length[run]
        front = float(feat.s[follower_row] + 0.5 * fr.length[follower_row])
        return t0 - crossing_time(fr.t[run], rear, front)
    # the leader cut in: merge point its rear; when does the follower's front reach it?
    run = _lane_run(rec, feat, follower_row, lane, True, cfg)
    front = feat.s[run] + 0.5 * fr.length[run]
    rear = float(feat.s[leader_row] - 0.5 * fr.length[leader_row])
    return crossing_time(fr.t[run], front, rear) - t0


def conflicts(feat: Features, rec: Recording, cfg: SafetyConfig) -> list[Conflict]:
    """The conflicts of a recording (module docstring), in time order of their minimum TTC."""
    enc = encounters(feat, rec, cfg)
    pets = np.full(len(enc), np.nan)
    for k in np.flatnonzero(enc.lane_change).tolist():
        f, ld, moved = int(enc.first[k]), int(enc.leader_first[k]), bool(enc.moved_in[k])
        pets[k] = pet(feat, rec, f, ld, moved, cfg)
    fr = feat.frames
    lane_ids = feat.lanes.ids_of(feat.lane)
    out: list[Conflict] = []
    for k in range(len(enc)):
        ttc = float(enc.min_ttc_s[k])
        if not is_conflict(ttc, float(enc.tet_s[k]), float(pets[k]), cfg):
            continue
        r, lr = int(enc.at_min[k]), int(enc.leader_at_min[k])
        if not math.isfinite(ttc):  # a PET conflict without a closing: at its first frame
            r, lr = int(enc.first[k]), int(enc.leader_first[k])
        angle = float(angle_deg(feat.ux[r], feat.uy[r], feat.ux[lr], feat.uy[lr]))
        dr = float(enc.max_drac_mps2[k])
        kind, severity = classify(angle, bool(enc.lane_change[k]), ttc, dr, cfg)
        out.append(
            Conflict(
                type=kind,
                severity=severity,
                follower=str(rec.track_names[rec.track[r]]),
                leader=str(rec.track_names[rec.track[lr]]),
                time=float(fr.t[r]),
                x=float(0.5 * (fr.x[r] + fr.x[lr])),
                y=float(0.5 * (fr.y[r] + fr.y[lr])),
                lane_id=str(lane_ids[r]),
                min_ttc_s=ttc,
                pet_s=float(pets[k]),
                max_drac_mps2=dr,
                mttc_s=float(enc.min_mttc_s[k]),
                tet_s=float(enc.tet_s[k]),
                tit_s2=float(enc.tit_s2[k]),
                gap_m=float(enc.gap_m[k]),
                closing_mps=float(enc.closing_mps[k]),
                start_s=float(fr.t[enc.first[k]]),
                end_s=float(fr.t[enc.last[k]]),
            )
        )
    out.sort(key=lambda c: (c.time, c.follower, c.leader))
    return out


# -------------------------------------------------------------------------------------- live
#: Columns of an open encounter's ring (one row per frame): time within the encounter and on the
#: data clock, raw gap and closing speed, relative acceleration, the midpoint, the angle of the
#: two paths, the follower's lane, whether the pair may be a near miss
#: (:func:`roadwatch.rules.near_miss.eligible`), the follower's and the leader's speed.
_TL, _T, _GAP, _DV, _RA, _MX, _MY, _ANG, _LANE, _NM_OK, _SPD, _LSPD = range(12)
_RING_COLUMNS = 12
#: Columns of an open encounter: frames in and folded, first and last time, lane-change flag,
#: PET, the first frame's place, the running minimum TTC with its frame, the maximum DRAC,
#: minimum MTTC, TET and TIT, and the last folded frame (its time within the encounter, its TTC,
#: the time to the frame before it, whether its TET weight waits for the next frame), and where
#: the current run of near-miss frames began (time within the encounter and on the data clock;
#: NaN: none).
(
    _N, _DONE, _T0, _LAST, _LC, _PET, _F_MX, _F_MY, _F_ANG, _F_LANE,
    _MIN_TTC, _AT_T, _AT_MX, _AT_MY, _AT_ANG, _AT_LANE, _AT_GAP, _AT_DV,
    _MAX_DRAC, _MIN_MTTC, _TET, _TIT, _P_TL, _P_TTC, _P_BACK, _P_WAIT, _NM_TL, _NM_T,
) = range(28)  # fmt: skip
_ENC_COLUMNS = 28
#: A fresh encounter's row.
_ENC_FRESH = np.zeros(_ENC_COLUMNS)
_ENC_FRESH[[_MIN_TTC, _MIN_MTTC]] = np.inf
_ENC_FRESH[_MAX_DRAC] = -np.inf
_ENC_FRESH[[_PET, _NM_TL, _NM_T]] = np.nan
#: Initial open-encounter slots and frames per ring (both grow by doubling).
_INITIAL_ENCOUNTERS = 32
_INITIAL_RING = 32
#: Columns of a near-miss hit found by :func:`_fold`: encounter slot, the frame's ring place,
#: its smoothed TTC and gap, when its run of near-miss frames began (s).
_H_E, _H_P, _H_TTC, _H_GAP, _H_START = range(5)


@njit(cache=True)
def _weigh(enc, e, dt, ttc_max):  # pragma: no cover - compiled
    """Add the last folded frame of encounter ``e``, standing for ``dt`` s, to its TET and TIT."""
    ttc = enc[e, _P_TTC]
    if ttc <= ttc_max:
        enc[e, _TET] += dt
        enc[e, _TIT] += (ttc_max - ttc) * dt
    enc[e, _P_WAIT] = 0.0


@njit(cache=True)
def _fold(
    es,
    enc,
    ring,
    t_now,
    half,
    ttc_max,
    min_closing,
    ended,
    nm_ttc,
    nm_closing,
    nm_hold,
    hits,
):  # pragma: no cover - compiled
    """Fold the frames of the encounters ``es`` whose smoothing windows are complete at
    ``t_now`` (``ended``: all their frames) into their running figures; the same arithmetic as
    the batch driver's, summed in the same order. A frame's TET weight (the time to the
    encounter's next frame; the last frame: the time from the one before) is added once that is
    known. Near-miss hits (an eligible frame with TTC <= ``nm_ttc`` while closing at
    ``nm_closing`` or more, in a run of such frames begun ``nm_hold`` s before or earlier) go
    into ``hits`` (rows: :data:`_H_E` ...); returns them and how many."""
    k = ring.shape[1]
    tl = np.empty(k)
    gap = np.empty(k)
    dv = np.empty(k)
    n_hits = 0
    for e in es:
        n = int(enc[e, _N])
        first = max(n - k, 0)
        while True:
            i = int(enc[e, _DONE])
            if enc[e, _P_WAIT] > 0.0 and i < n:  # the next frame of the last folded one is in
                _weigh(enc, e, ring[e, i % k, _TL] - enc[e, _P_TL], ttc_max)
            if i >= n:
                break
            tc = ring[e, i % k, _TL]
            if not ended and (t_now - enc[e, _T0]) - tc < half:
                break
            m = 0
            for j in range(first, n):
                p = j % k
                tl[m], gap[m], dv[m] = ring[e, p, _TL], ring[e, p, _GAP], ring[e, p, _DV]
                m += 1
            g = line_at(tl[:m], gap[:m], tc, half)
            p = i % k
            c = line_at(tl[:m], dv[:m], tc, half) if np.isfinite(ring[e, p, _DV]) else np.nan
            ttc, dr, mt = frame_measures_1(g, c, ring[e, p, _RA], min_closing)
            enc[e, _P_BACK] = tc - enc[e, _P_TL] if i > 0 else 0.0
            enc[e, _P_TL] = tc
            enc[e, _P_TTC] = ttc
            enc[e, _P_WAIT] = 1.0
            if i == 0 or ttc < enc[e, _MIN_TTC]:
                enc[e, _MIN_TTC] = ttc
                enc[e, _AT_T] = ring[e, p, _T]
                enc[e, _AT_MX] = ring[e, p, _MX]
                enc[e, _AT_MY] = ring[e, p, _MY]
                enc[e, _AT_ANG] = ring[e, p, _ANG]
                enc[e, _AT_LANE] = ring[e, p, _LANE]
                enc[e, _AT_GAP] = g
                enc[e, _AT_DV] = c
            enc[e, _MAX_DRAC] = max(enc[e, _MAX_DRAC], dr)
            enc[e, _MIN_MTTC] = min(enc[e, _MIN_MTTC], mt)
            if not (ring[e, p, _NM_OK] > 0.0 and ttc <= nm_ttc and c >= nm_closing):
                enc[e, _NM_TL] = np.nan
            elif np.isnan(enc[e, _NM_TL]):
                enc[e, _NM_TL] = tc
                enc[e, _NM_T] = ring[e, p, _T]
            if not np.isnan(enc[e, _NM_TL]) and tc - enc[e, _NM_TL] >= nm_hold:
                if n_hits == hits.shape[0]:
                    grown = np.empty((2 * n_hits + 4, hits.shape[1]))
                    grown[:n_hits] = hits[:n_hits]
                    hits = grown
                hits[n_hits, _H_E] = e
                hits[n_hits, _H_P] = p
                hits[n_hits, _H_TTC] = ttc
                hits[n_hits, _H_GAP] = g
                hits[n_hits, _H_START] = enc[e, _NM_T]
                n_hits += 1
            enc[e, _DONE] = i + 1
        if ended and enc[e, _P_WAIT] > 0.0:
            _weigh(enc, e, enc[e, _P_BACK], ttc_max)
    return hits, n_hits


@dataclass(eq=False)
class _CutIn:
    """A cut-in's PET under way: when does the follower's front reach ``target`` (the leader's
    rear at ``t0``) in ``lane``? ``pos`` is the front so far (non-decreasing), at ``t``."""

    follower: str
    lane: int
    target: float
    t0: float
    t: float
    pos: float
    rows: int = 1


class Live:
    """The live conflicts: open encounters keyed by (follower, leader), their frames in a ring
    per encounter (only the frames their smoothing windows still need), folded as the windows
    complete; per track, its previous lane, last lane change and the recent frames of its lane
    run (for PET)."""

    def __init__(self, lanes: LaneMap, cfg: Config, table: TrackTable) -> None:
        self.cfg = s = cfg.safety
        self.near_miss = cfg.near_miss
        self.lanes = lanes
        self.half = 0.5 * s.smooth_s + WINDOW_EPS_S
        k = s.pet_max_rows
        table.add(
            [
                ("ssm_lane", "i8", -1),  # the previous detection's lane (-1: none, off the lanes)
                ("ssm_lc_t", "f8", -np.inf),  # last lane change (s)
                ("ssm_run_n", "i8", 0),  # detections in the current lane run
                ("ssm_run_t", ("f8", (k,)), np.nan),  # ... their times (ring)
                ("ssm_run_rear", ("f8", (k,)), np.nan),  # ... and rear positions along the lane
            ]
        )
        self.table = table
        self._open: dict[tuple[str, str], int] = {}
        self._names: list[tuple[str, str]] = [("", "")] * _INITIAL_ENCOUNTERS
        self._enc = np.zeros((_INITIAL_ENCOUNTERS, _ENC_COLUMNS))
        self._ring = np.full((_INITIAL_ENCOUNTERS, _INITIAL_RING, _RING_COLUMNS), np.nan)
        self._free = list(range(_INITIAL_ENCOUNTERS - 1, -1, -1))
        self._cut_ins: dict[int, _CutIn] = {}  # by encounter slot
        self._waiting: set[int] = set()  # ended encounters waiting for their PET
        self._out: list[Conflict] = []
        self._hit_buf = np.empty((8, 5))
        self._hits: list[NearMisses] = []  # this frame's near-miss hits

    # ------------------------------------------------------------------ storage
    def _new_slot(self, key: tuple[str, str]) -> int:
        if not self._free:
            cap = len(self._enc)
            self._enc = np.concatenate([self._enc, np.zeros_like(self._enc)])
            self._ring = np.concatenate([self._ring, np.full_like(self._ring, np.nan)])
            self._names.extend([("", "")] * cap)
            self._free.extend(range(2 * cap - 1, cap - 1, -1))
        e = self._free.pop()
        self._enc[e] = _ENC_FRESH
        self._ring[e, :, _TL] = np.nan
        self._names[e] = key
        return e

    def _widen_ring(self) -> None:
        """Twice the frames per ring, each frame moved to its place in the wider ring."""
        old = self._ring
        k = old.shape[1]
        n = self._enc[:, _N].astype(np.int64)[:, None]
        p = np.arange(k)[None, :]
        j = n - 1 - ((n - 1 - p) % k)  # the frame number each place holds (< 0: none)
        ring = np.full((old.shape[0], 2 * k, _RING_COLUMNS), np.nan)
        e, q = np.nonzero(j >= 0)
        ring[e, j[e, q] % (2 * k)] = old[e, q]
        self._ring = ring

    def _open_slots(self) -> np.ndarray:
        return np.fromiter(self._open.values(), dtype=np.int64, count=len(self._open))

    def _fold(self, es: np.ndarray, t: float, ended: bool) -> None:
        """Fold what is ready (:func:`_fold`); near-miss hits found at a frame's time ``t`` are
        kept for this frame (none at the end of input, ``t`` = inf)."""
        s, nm = self.cfg, self.near_miss
        nm_ttc = nm.ttc_s if nm.enabled and math.isfinite(t) else -math.inf
        self._hit_buf, n = _fold(
            es, self._enc, self._ring, t, self.half, s.ttc_max_s, s.min_closing_mps, ended,
            nm_ttc, nm.min_closing_mps, nm.min_duration_s, self._hit_buf,
        )  # fmt: skip
        if n:
            self._hits.append(self._near_misses(self._hit_buf[:n]))

    def _near_misses(self, h: np.ndarray) -> NearMisses:
        """The near-miss hits ``h`` (:func:`_fold`'s rows) as columns, read from the rings."""
        e = h[:, _H_E].astype(np.int64)
        v = self._ring[e, h[:, _H_P].astype(np.int64)]
        names = [self._names[j] for j in e.tolist()]
        return NearMisses(
            frame=np.zeros(len(e), dtype=np.int64),
            follower=np.array([f for f, _ in names], dtype=object),
            leader=np.array([ld for _, ld in names], dtype=object),
            x=v[:, _MX],
            y=v[:, _MY],
            lane=v[:, _LANE].astype(np.int64),
            t=v[:, _T],
            start=h[:, _H_START],
            speed=v[:, _SPD],
            lead_speed=v[:, _LSPD],
            gap=h[:, _H_GAP],
            ttc=h[:, _H_TTC],
        )

    def _end(self, es: list[int], t: float) -> None:
        """The encounters ``es`` have ended: fold their remaining frames; out as conflicts when
        their PET is known."""
        for e in es:
            del self._open[self._names[e]]
        self._fold(np.asarray(es, dtype=np.int64), t, True)
        for e in es:
            if e in self._cut_ins:
                self._waiting.add(e)
            else:
                self._emit(e)

    def _emit(self, e: int) -> None:
        row = self._enc[e]
        s = self.cfg
        ttc, pet_s, dr = float(row[_MIN_TTC]), float(row[_PET]), float(row[_MAX_DRAC])
        if is_conflict(ttc, float(row[_TET]), pet_s, s):
            at = math.isfinite(ttc)  # else a PET conflict: at its first frame
            mx, my, ang, lane = (
                row[[_AT_MX, _AT_MY, _AT_ANG, _AT_LANE]]
                if at
                else row[[_F_MX, _F_MY, _F_ANG, _F_LANE]]
            )
            kind, severity = classify(float(ang), bool(row[_LC]), ttc, dr, s)
            follower, leader = self._names[e]
            self._out.append(
                Conflict(
                    type=kind,
                    severity=severity,
                    follower=follower,
                    leader=leader,
                    time=float(row[_AT_T] if at else row[_T0]),
                    x=float(mx),
                    y=float(my),
                    lane_id=str(self.lanes.ids_of(np.array([int(lane)]))[0]),
                    min_ttc_s=ttc,
                    pet_s=pet_s,
                    max_drac_mps2=dr,
                    mttc_s=float(row[_MIN_MTTC]),
                    tet_s=float(row[_TET]),
                    tit_s2=float(row[_TIT]),
                    gap_m=float(row[_AT_GAP]),
                    closing_mps=float(row[_AT_DV]),
                    start_s=float(row[_T0]),
                    end_s=float(row[_LAST]),
                )
            )
        self._names[e] = ("", "")
        self._free.append(e)

    def _set_pet(self, e: int, value: float) -> None:
        self._enc[e, _PET] = value
        self._cut_ins.pop(e, None)
        if e in self._waiting:
            self._waiting.discard(e)
            self._emit(e)

    # ------------------------------------------------------------------ PET
    def _moved_in_pet(self, leader_slot: int, lane: int, front: float, t0: float) -> float:
        """PET of a follower that moved in behind the leader: ``t0`` minus when the leader's
        rear left ``front`` (the leader's lane run up to ``t0``, from its ring)."""
        d = self.table.data
        if int(d["ssm_lane"][leader_slot]) != lane:
            return math.nan
        k = self.cfg.pet_max_rows
        n = int(d["ssm_run_n"][leader_slot])
        places = np.arange(max(n - k, 0), n) % k
        t = d["ssm_run_t"][leader_slot, places]
        rear = d["ssm_run_rear"][leader_slot, places]
        near = t0 - t <= self.cfg.pet_horizon_s
        return t0 - crossing_time(t[near], rear[near], front)

    def _step_cut_ins(self, rows: LiveRows, front: np.ndarray) -> None:
        """Advance the cut-ins under way by this frame's follower detections."""
        if not self._cut_ins:
            return
        at = {name: k for k, name in enumerate(rows.names.tolist())}
        lane = rows.feat.lane
        s = self.cfg
        for e, c in list(self._cut_ins.items()):
            k = at.get(c.follower)
            if rows.t - c.t0 > s.pet_horizon_s:
                self._set_pet(e, math.nan)
            elif k is None:
                continue
            elif int(lane[k]) != c.lane:
                self._set_pet(e, math.nan)
            else:
                pos = max(c.pos, float(front[k]))
                if pos >= c.target:
                    t = interpolate_crossing(c.t, c.pos, rows.t, pos, c.target)
                    self._set_pet(e, t - c.t0)
                else:
                    c.rows += 1
                    c.t, c.pos = rows.t, pos
                    if c.rows >= s.pet_max_rows:
                        self._set_pet(e, math.nan)

    def _start_pet(self, e: int, rows: LiveRows, r: int, lr: int, moved_in: bool) -> None:
        """The PET of a lane-change encounter starting at this frame (follower row ``r``, leader
        row ``lr``): at once where the follower moved in, under way where the leader cut in."""
        feat, fr = rows.feat, rows.feat.frames
        lane = int(feat.lane[r])
        front = float(feat.s[r] + 0.5 * fr.length[r])
        if moved_in:
            self._enc[e, _PET] = self._moved_in_pet(int(rows.slots[lr]), lane, front, rows.t)
            return
        target = float(feat.s[lr] - 0.5 * fr.length[lr])
        if front >= target or self.cfg.pet_max_rows <= 1:
            self._enc[e, _PET] = math.nan
            return
        self._cut_ins[e] = _CutIn(
            follower=str(rows.names[r]), lane=lane, target=target, t0=rows.t, t=rows.t, pos=front
        )

    # ------------------------------------------------------------------ step
    def step(self, rows: LiveRows) -> list[Update]:
        """One frame: track lanes and lane runs, end the encounters that paused, start and feed
        the encounters of this frame, fold what is ready; sets ``rows.near_misses`` (the hits of
        the frames folded now). Conflicts are no updates: they are taken with :meth:`take`."""
        self._hits = []
        feat, fr, s, t = rows.feat, rows.feat.frames, self.cfg, rows.t
        d = self.table.data
        slots = rows.slots
        lane = feat.lane.astype(np.int64)
        prev = d["ssm_lane"][slots]
        change = (prev >= 0) & (lane >= 0) & (lane != prev)
        if change.any():
            d["ssm_lc_t"][slots[change]] = t
        run = np.where(lane != prev, 0, d["ssm_run_n"][slots])
        place = run % s.pet_max_rows
        d["ssm_run_t"][slots, place] = t
        d["ssm_run_rear"][slots, place] = feat.s - 0.5 * fr.length
        d["ssm_run_n"][slots] = run + 1
        d["ssm_lane"][slots] = lane
        self._step_cut_ins(rows, feat.s + 0.5 * fr.length)
        if self._open:
            es = self._open_slots()
            paused = es[t - self._enc[es, _LAST] > s.encounter_gap_s]
            if len(paused):
                self._end(paused.tolist(), t)
        ctx = feat.ctx
        sel = np.flatnonzero((ctx.leader >= 0) & feat.is_vehicle)
        if len(sel):
            self._feed(rows, sel, ctx.leader[sel])
        if self._open:
            self._fold(self._open_slots(), t, False)
        rows.near_misses = NearMisses.concat(self._hits)
        return []

    def _feed(self, rows: LiveRows, sel: np.ndarray, lead: np.ndarray) -> None:
        """This frame's pairs into their encounters (new ones started)."""
        feat, fr, t = rows.feat, rows.feat.frames, rows.t
        es = np.empty(len(sel), dtype=np.int64)
        fresh = []
        opened, names = self._open, rows.names
        for j, key in enumerate(zip(names[sel].tolist(), names[lead].tolist(), strict=True)):
            e = opened.get(key)
            if e is None:
                e = opened[key] = self._new_slot(key)
                fresh.append(j)
            es[j] = e
        vals = np.empty((len(sel), _RING_COLUMNS))
        vals[:, _T] = t
        vals[:, _GAP] = feat.ctx.gap_m[sel]
        vals[:, _DV] = settled_closing(feat, sel, lead, rows.segment_age, self.cfg)
        vals[:, _RA] = fr.accel[sel] - fr.accel[lead]
        vals[:, _MX] = 0.5 * (fr.x[sel] + fr.x[lead])
        vals[:, _MY] = 0.5 * (fr.y[sel] + fr.y[lead])
        vals[:, _ANG] = angle_deg(feat.ux[sel], feat.uy[sel], feat.ux[lead], feat.uy[lead])
        vals[:, _LANE] = feat.lane[sel]
        vals[:, _NM_OK] = nm_rules.eligible(feat, self.near_miss)[sel]
        vals[:, _SPD] = fr.speed[sel]
        vals[:, _LSPD] = fr.speed[lead]
        enc = self._enc
        if fresh:
            self._start(rows, es, sel, lead, np.asarray(fresh), vals)
        k = self._ring.shape[1]
        n = enc[es, _N].astype(np.int64)
        wraps = n >= k
        if wraps.any():  # the frame overwrites its ring's oldest: widen when a window needs it
            full = es[wraps]
            ring = self._ring
            need_from = ring[full, enc[full, _DONE].astype(np.int64) % k, _TL] - self.half
            oldest = ring[full, n[wraps] % k, _TL]  # frames are in time order: all newer ones too
            if (oldest >= need_from).any():
                self._widen_ring()
                k = self._ring.shape[1]
        vals[:, _TL] = t - enc[es, _T0]
        self._ring[es, n % k] = vals
        enc[es, _N] = n + 1
        enc[es, _LAST] = t

    def _start(
        self, rows: LiveRows, es: np.ndarray, sel: np.ndarray, lead: np.ndarray,
        fresh: np.ndarray, vals: np.ndarray,
    ) -> None:  # fmt: skip
        """Encounters starting at this frame: their first place, their lane-change flag and
        PET."""
        t, enc = rows.t, self._enc
        ef, rf, lf = es[fresh], sel[fresh], lead[fresh]
        enc[ef, _T0] = t
        enc[ef, _F_MX] = vals[fresh, _MX]
        enc[ef, _F_MY] = vals[fresh, _MY]
        enc[ef, _F_ANG] = vals[fresh, _ANG]
        enc[ef, _F_LANE] = vals[fresh, _LANE]
        lc = self.table.data["ssm_lc_t"]
        lc_f, lc_l = lc[rows.slots[rf]], lc[rows.slots[lf]]
        w = self.cfg.lane_change_window_s
        changed = (t - lc_f <= w) | (t - lc_l <= w)
        enc[ef, _LC] = changed
        for j in np.flatnonzero(changed).tolist():
            self._start_pet(int(ef[j]), rows, int(rf[j]), int(lf[j]), bool(lc_f[j] > lc_l[j]))

    def take(self) -> list[Conflict]:
        """The conflicts out since the last call (in the order their encounters ended)."""
        out, self._out = self._out, []
        return out

    def finish(self) -> None:
        """End of input: every encounter ends, every PET under way is NaN (their conflicts
        are then taken with :meth:`take`)."""
        self._end(list(self._open.values()), math.inf)
        for e in list(self._cut_ins):
            self._set_pet(e, math.nan)
