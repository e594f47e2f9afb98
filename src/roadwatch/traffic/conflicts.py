"""Surrogate safety measures: encounters of following vehicles, their TTC, DRAC, MTTC, PET,
TET and TIT, and the conflicts among them (FHWA SSAM's definitions; see docs/safety.md).

An *encounter* is one follower behind one leader in the follower's lane (the lane context's
leader: :mod:`roadwatch.road.context`, the nearest vehicle ahead that overlaps it laterally)
over the frames the pair is seen; a pause of more than ``safety.encounter_gap_s`` starts a new
one (a frame in which another vehicle shows as the leader does not). Gap and closing speed are
smoothed by a least-squares line over ``safety.smooth_s`` centred on each frame of the
encounter (perception noise would otherwise dig false minima). Per frame of an encounter, with ``g`` the bumper-to-bumper gap along the lane
(m) and ``dv`` the closing speed (follower's along-lane speed minus the leader's, m/s):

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
in behind the leader; positions along the lane, interpolated between frames. NaN otherwise.

A **conflict** is an encounter whose minimum TTC falls to ``safety.ttc_max_s`` (or whose PET
to ``safety.pet_max_s``) while closing at ``min_closing_mps`` or more, for ``min_duration_s``
at least. Its type is SSAM's: ``lane_change`` when either vehicle changed lanes within
``lane_change_window_s`` before the encounter or their paths differ by
``lane_change_angle_deg``, ``crossing`` when they differ by ``crossing_angle_deg``, otherwise
``rear_end``; its severity comes from the minimum TTC and the maximum DRAC. Everything is
vectorised over the recording; only the PET of lane-change encounters loops (a few per minute).

Units: s, m, m/s, m/s2; angles in degrees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from roadwatch.config import Config, SafetyConfig
from roadwatch.pipeline.batch import recording_features, usable_rows
from roadwatch.recording import Recording
from roadwatch.road.lanes import LaneMap
from roadwatch.rules.features import Features

#: Conflict types (SSAM).
CONFLICT_TYPES: tuple[str, ...] = ("rear_end", "lane_change", "crossing")
#: Severity classes, mildest first.
SEVERITIES: tuple[str, ...] = ("low", "medium", "high")
#: Relative accelerations (m/s2) below this count as none in the MTTC.
_DA_EPS = 1e-6


@dataclass(frozen=True, kw_only=True)
class Conflict:
    """One conflict (one pair and encounter). ``time`` s, ``x, y`` m (midway between the two
    vehicles at the minimum TTC), ``lane_id`` the follower's lane there; ``start_s`` /
    ``end_s`` the encounter's first and last frame; ``pet_s``, ``mttc_s`` NaN where not
    defined; ``tet_s`` s, ``tit_s2`` s2; ``gap_m`` and ``closing_mps`` at the minimum TTC, smoothed
    as the TTC is (``min_ttc_s`` = ``gap_m / closing_mps`` while closing)."""

    type: str
    severity: str
    follower: str
    leader: str
    time: float
    x: float
    y: float
    lane_id: str
    min_ttc_s: float
    pet_s: float
    max_drac_mps2: float
    mttc_s: float
    tet_s: float
    tit_s2: float
    gap_m: float
    closing_mps: float
    start_s: float
    end_s: float


@dataclass(frozen=True, eq=False)
class Encounters:
    """Every encounter of a recording, one entry each (columns of equal length): ``follower``,
    ``leader`` (row indices of their first frame), ``first`` / ``last`` (row of the first /
    last frame, follower side), ``at_min`` (row of the minimum TTC), ``min_ttc_s``,
    ``max_drac_mps2``, ``min_mttc_s``, ``tet_s``, ``tit_s2``, ``lane_change`` (either
    vehicle changed lanes just before), and the smoothed ``gap_m`` and ``closing_mps`` at the
    minimum TTC (the two it is computed from)."""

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
    gap_m: np.ndarray
    closing_mps: np.ndarray

    def __len__(self) -> int:
        return len(self.first)


def drac(gap_m: np.ndarray, closing_mps: np.ndarray) -> np.ndarray:
    """Deceleration rate to avoid the crash, m/s2: ``closing**2 / (2 gap)`` while closing with a
    positive gap, 0 when not closing, +inf once the boxes touch while closing."""
    g = np.asarray(gap_m, dtype=np.float64)
    dv = np.asarray(closing_mps, dtype=np.float64)
    closing = dv > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(g > 0, dv * dv / (2.0 * g), np.inf)
    return np.where(closing & np.isfinite(g), out, 0.0)


def mttc(gap_m: np.ndarray, closing_mps: np.ndarray, rel_accel_mps2: np.ndarray) -> np.ndarray:
    """Modified TTC, s: the smallest positive ``t`` with ``gap = closing t + 0.5 da t**2``
    (``da`` the follower's acceleration minus the leader's); +inf where the gap never closes,
    0 where it is closed already; with no known ``da`` (NaN) the plain TTC."""
    g = np.asarray(gap_m, dtype=np.float64)
    dv = np.asarray(closing_mps, dtype=np.float64)
    da = np.nan_to_num(np.asarray(rel_accel_mps2, dtype=np.float64), nan=0.0)
    out = np.full(np.broadcast(g, dv, da).shape, np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        flat = np.abs(da) < _DA_EPS
        out = np.where(flat & (dv > 0), g / dv, out)
        disc = dv * dv + 2.0 * da * g
        root = np.sqrt(np.maximum(disc, 0.0))
        r1 = (-dv + root) / da
        r2 = (-dv - root) / da
        r1 = np.where(r1 > 0, r1, np.inf)
        r2 = np.where(r2 > 0, r2, np.inf)
        curved = ~flat & (disc >= 0)
        out = np.where(curved, np.minimum(r1, r2), out)
    out = np.where(np.isfinite(g) & (g <= 0), 0.0, out)
    return np.where(np.isfinite(g) & np.isfinite(dv), out, np.inf)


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


def _local_linear(v: np.ndarray, t: np.ndarray, group: np.ndarray, width_s: float) -> np.ndarray:
    """Per row: the least-squares line through ``v`` over the rows of its group (contiguous,
    in time order) within ``width_s / 2`` of its time, read at its time (a centred mean that
    stays unbiased on a trend and at the ends of a group); ``v`` itself when ``width_s`` is 0."""
    if width_s <= 0 or len(v) == 0:
        return v
    first = np.maximum.accumulate(np.where(np.diff(group, prepend=-1) != 0, np.arange(len(t)), 0))
    tl = t - t[first]  # time within the group (small: sums keep their precision)
    span = float(tl.max()) + 2.0 * width_s + 1.0
    key = group * span + tl  # one increasing key: groups far apart
    half = 0.5 * width_s + 1e-9
    lo = np.searchsorted(key, key - half, side="left")
    hi = np.searchsorted(key, key + half, side="right")

    def window_sum(a: np.ndarray) -> np.ndarray:
        c = np.concatenate([[0.0], np.cumsum(a)])
        return c[hi] - c[lo]

    n = (hi - lo).astype(np.float64)
    st, sv = window_sum(tl), window_sum(v)
    stt, stv = window_sum(tl * tl), window_sum(tl * v)
    den = n * stt - st * st
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = np.where(den > 1e-12 * np.maximum(n * stt, 1.0), (n * stv - st * sv) / den, 0.0)
    return sv / n + slope * (tl - st / n)


def encounters(feat: Features, rec: Recording, cfg: SafetyConfig) -> Encounters:
    """All encounters of a recording whose rows ``feat`` describes (rows sorted by track and
    time, as :class:`~roadwatch.recording.Recording` keeps them)."""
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
    gap = _local_linear(ctx.gap_m[rows], t, enc, cfg.smooth_s)
    dv = _local_linear(ctx.closing_mps[rows], t, enc, cfg.smooth_s)
    closing = dv >= max(cfg.min_closing_mps, np.finfo(float).tiny)
    with np.errstate(divide="ignore", invalid="ignore"):
        ttc = np.where(closing, np.maximum(gap, 0.0) / dv, np.inf)
    dr = drac(gap, np.where(closing, dv, 0.0))
    rel_a = fr.accel[rows] - fr.accel[lead]
    mt = np.where(closing, mttc(gap, dv, rel_a), np.inf)
    # each frame stands for the time to the encounter's next frame (its last: the one before)
    dt = np.zeros(n)
    if n > 1:
        step = t[1:] - t[:-1]
        cont = ~new[1:]
        dt[:-1] = np.where(cont, step, 0.0)
        back = np.concatenate([[0.0], np.where(cont, step, 0.0)])
        dt = np.where(dt > 0, dt, back)
    under = ttc <= cfg.ttc_max_s
    tet = np.add.reduceat(np.where(under, dt, 0.0), starts) if n else np.zeros(0)
    short = np.where(under, cfg.ttc_max_s - np.where(under, ttc, 0.0), 0.0)
    tit = np.add.reduceat(short * dt, starts) if n else np.zeros(0)
    order = np.lexsort((ttc, enc))  # by encounter, then TTC: the first of each is its minimum
    at_min_local = order[np.searchsorted(enc[order], np.arange(len(starts)))]
    last_local = np.append(starts[1:], n) - 1
    lc = _last_lane_change(rec, feat.lane, t_all)
    t0 = t[starts]
    window = cfg.lane_change_window_s
    changed = (t0 - lc[rows[starts]] <= window) | (t0 - lc[lead[starts]] <= window)
    return Encounters(
        first=rows[starts],
        last=rows[last_local],
        leader_first=lead[starts],
        at_min=rows[at_min_local],
        leader_at_min=lead[at_min_local],
        min_ttc_s=ttc[at_min_local],
        max_drac_mps2=np.maximum.reduceat(dr, starts) if n else np.zeros(0),
        min_mttc_s=np.minimum.reduceat(mt, starts) if n else np.zeros(0),
        tet_s=tet,
        tit_s2=tit,
        lane_change=changed,
        gap_m=gap[at_min_local],
        closing_mps=dv[at_min_local],
    )


def _crossing_time(t: np.ndarray, pos: np.ndarray, p: float) -> float:
    """The time (s) ``pos`` first reaches ``p``, interpolated between rows (``pos`` made
    non-decreasing first: noise may step it back); NaN if it never does or starts beyond it."""
    pos = np.maximum.accumulate(pos)
    k = int(np.searchsorted(pos, p, side="left"))
    if k == 0 or k >= len(pos):
        return math.nan
    p0, p1 = pos[k - 1], pos[k]
    w = (p - p0) / (p1 - p0) if p1 > p0 else 1.0
    return float(t[k - 1] + w * (t[k] - t[k - 1]))


def _lane_run(rec: Recording, feat: Features, row: int, lane: int, forward: bool) -> np.ndarray:
    """The rows of ``row``'s track in ``lane`` without a break, from ``row`` on (``forward``)
    or up to it, in time order."""
    tr = int(rec.track[row])
    lo, hi = int(rec.track_offsets[tr]), int(rec.track_offsets[tr + 1])
    rows = np.arange(row, hi) if forward else np.arange(row, lo - 1, -1)
    off = np.flatnonzero(feat.lane[rows] != lane)
    rows = rows[: off[0]] if len(off) else rows
    return rows if forward else rows[::-1]


def pet(feat: Features, rec: Recording, follower_row: int, leader_row: int) -> float:
    """PET (s) of an encounter that starts with a lane change (module docstring): rows of the
    follower and the leader in its first frame."""
    fr = feat.frames
    lane = int(feat.lane[follower_row])
    t0 = float(fr.t[follower_row])
    before = follower_row - 1
    follower_moved = (
        before >= 0
        and rec.track[before] == rec.track[follower_row]
        and int(feat.lane[before]) != lane
    )
    if follower_moved:  # merge point: the follower's front; when did the leader's rear leave it?
        run = _lane_run(rec, feat, leader_row, lane, forward=False)
        rear = feat.s[run] - 0.5 * fr.length[run]
        front = float(feat.s[follower_row] + 0.5 * fr.length[follower_row])
        return t0 - _crossing_time(fr.t[run], rear, front)
    # the leader cut in: merge point its rear; when does the follower's front reach it?
    run = _lane_run(rec, feat, follower_row, lane, forward=True)
    front = feat.s[run] + 0.5 * fr.length[run]
    rear = float(feat.s[leader_row] - 0.5 * fr.length[leader_row])
    return _crossing_time(fr.t[run], front, rear) - t0


def _angle_deg(feat: Features, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    dot = feat.ux[a] * feat.ux[b] + feat.uy[a] * feat.uy[b]
    return np.degrees(np.arccos(np.clip(dot, -1.0, 1.0)))


def conflicts(feat: Features, rec: Recording, cfg: SafetyConfig) -> list[Conflict]:
    """The conflicts of a recording (module docstring), in time order of their minimum TTC."""
    enc = encounters(feat, rec, cfg)
    pets = np.full(len(enc), np.nan)
    for k in np.flatnonzero(enc.lane_change).tolist():
        pets[k] = pet(feat, rec, int(enc.first[k]), int(enc.leader_first[k]))
    by_ttc = enc.min_ttc_s <= cfg.ttc_max_s
    if cfg.min_duration_s > 0:
        by_ttc &= enc.tet_s >= cfg.min_duration_s
    keep = np.flatnonzero(by_ttc | (pets <= cfg.pet_max_s))
    fr = feat.frames
    lane_ids = feat.lanes.ids_of(feat.lane)
    out: list[Conflict] = []
    for k in keep.tolist():
        r, lr = int(enc.at_min[k]), int(enc.leader_at_min[k])
        ttc = float(enc.min_ttc_s[k])
        if not math.isfinite(ttc):  # a PET conflict without a closing: at its first frame
            r, lr = int(enc.first[k]), int(enc.leader_first[k])
        angle = float(_angle_deg(feat, np.array([r]), np.array([lr]))[0])
        if angle >= cfg.crossing_angle_deg:
            kind = "crossing"
        elif enc.lane_change[k] or angle >= cfg.lane_change_angle_deg:
            kind = "lane_change"
        else:
            kind = "rear_end"
        dr = float(enc.max_drac_mps2[k])
        if ttc <= cfg.high_ttc_s or dr >= cfg.high_drac_mps2:
            severity = "high"
        elif ttc <= cfg.medium_ttc_s:
            severity = "medium"
        else:
            severity = "low"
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


def recording_conflicts(rec: Recording, lanes: LaneMap, cfg: Config) -> list[Conflict]:
    """The conflicts of a whole recording: its usable detections (``input.min_score``), their
    features, :func:`conflicts` with ``cfg.safety``."""
    rec = usable_rows(rec, cfg)
    feat, _ = recording_features(rec, lanes, cfg)
    return conflicts(feat, rec, cfg.safety)
