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

Units: s, m, m/s, m/s2; angles in degrees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from roadwatch.config import Config, SafetyConfig
from roadwatch.pipeline.stages import LiveRows, TrackTable
from roadwatch.recording import Recording
from roadwatch.road.lanes import LaneMap
from roadwatch.rules.features import Features
from roadwatch.rules.ssm import (
    WINDOW_EPS_S,
    Conflict,
    angle_deg,
    classify,
    crossing_time,
    frame_measures,
    interpolate_crossing,
    is_conflict,
    line_value,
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


def _local_linear(v: np.ndarray, t: np.ndarray, group: np.ndarray, width_s: float) -> np.ndarray:
    """Per row: the least-squares line through the finite values of ``v`` over the rows of its
    group (contiguous, in time order) within ``width_s / 2`` of its time, read at its time (a
    centred mean that stays unbiased on a trend and at the ends of a group); NaN where the
    window holds no finite value; ``v`` itself when ``width_s`` is 0."""
    if width_s <= 0 or len(v) == 0:
        return v
    first = np.maximum.accumulate(np.where(np.diff(group, prepend=-1) != 0, np.arange(len(t)), 0))
    tl = t - t[first]  # time within the group (small: sums keep their precision)
    span = float(tl.max()) + 2.0 * width_s + 1.0
    key = group * span + tl  # one increasing key: groups far apart
    half = 0.5 * width_s + WINDOW_EPS_S
    lo = np.searchsorted(key, key - half, side="left")
    hi = np.searchsorted(key, key + half, side="right")

    def window_sum(a: np.ndarray) -> np.ndarray:
        c = np.concatenate([[0.0], np.cumsum(a)])
        return c[hi] - c[lo]

    ok = np.isfinite(v)
    w = ok.astype(np.float64)
    vz = np.where(ok, v, 0.0)
    tw = tl * w
    return line_value(
        window_sum(w), window_sum(tw), window_sum(tl * tw), window_sum(vz), window_sum(tl * vz), tl
    )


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
    ttc, dr, mt = frame_measures(gap, dv, fr.accel[rows] - fr.accel[lead], cfg)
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
    order = np.lexsort((ttc, enc))  # by encounter, then TTC: the first of each is its minimum
    at_min_local = order[np.searchsorted(enc[order], np.arange(len(starts)))]
    last_local = np.append(starts[1:], n) - 1
    lc = _last_lane_change(rec, feat.lane, t_all)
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
        max_drac_mps2=np.maximum.reduceat(dr, starts) if n else np.zeros(0),
        min_mttc_s=np.minimum.reduceat(mt, starts) if n else np.zeros(0),
        tet_s=tet,
        tit_s2=tit,
        lane_change=changed,
        moved_in=lc_f > lc_l,
        gap_m=gap[at_min_local],
        closing_mps=dv[at_min_local],
    )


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
#: Per frame of an open encounter (the ring): time within the encounter and on the data clock,
#: raw gap and closing speed, relative acceleration, the midpoint, the angle of the two paths
#: and the follower's lane.
_RING = np.dtype(
    [(n, "f8") for n in ("tl", "t", "gap", "dv", "ra", "mx", "my", "angle")] + [("lane", "i8")]
)
#: Per open encounter: frames in and folded, first and last time, the first frame's place, the
#: lane-change flag and PET, and the running minimum (with its frame), maximum and sums.
_ENC = np.dtype(
    [("n", "i8"), ("done", "i8"), ("t0", "f8"), ("last", "f8"), ("lane_change", "?"), ("pet", "f8")]
    + [(f"first_{n}", "f8") for n in ("mx", "my", "angle")]
    + [("first_lane", "i8"), ("at_lane", "i8")]
    + [(f"at_{n}", "f8") for n in ("t", "mx", "my", "angle", "gap", "dv")]
    + [(n, "f8") for n in ("min_ttc", "max_drac", "min_mttc", "tet", "tit")]
)
_ENC_FRESH = {"min_ttc": np.inf, "max_drac": -np.inf, "min_mttc": np.inf, "pet": np.nan}
#: Initial open-encounter slots and frames per ring (both grow by doubling).
_INITIAL_ENCOUNTERS = 32
_INITIAL_RING = 32


@dataclass(eq=False)
class _CutIn:
    """A cut-in's PET under way: when does the follower's front reach ``target`` (the leader's
    rear at ``t0``) in ``lane``? ``pos`` is the front so far (non-decreasing), at ``t``."""

    slot: int
    follower: str
    lane: int
    target: float
    t0: float
    t: float
    pos: float
    rows: int = 1


class Live:
    """The live conflicts: open encounters keyed by (follower, leader), their frames in a ring
    per encounter, folded as their smoothing windows complete; per track, its previous lane,
    last lane change and the recent frames of its lane run (for PET)."""

    def __init__(self, lanes: LaneMap, cfg: Config, table: TrackTable) -> None:
        self.cfg = s = cfg.safety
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
        self._enc = np.zeros(_INITIAL_ENCOUNTERS, dtype=_ENC)
        self._ring = np.zeros((_INITIAL_ENCOUNTERS, _INITIAL_RING), dtype=_RING)
        self._free = list(range(_INITIAL_ENCOUNTERS - 1, -1, -1))
        self._cut_ins: dict[int, _CutIn] = {}  # by encounter slot
        self._waiting: set[int] = set()  # ended encounters waiting for their PET
        self._out: list[Conflict] = []

    # ------------------------------------------------------------------ storage
    def _new_slot(self, key: tuple[str, str]) -> int:
        if not self._free:
            cap = len(self._enc)
            self._enc = np.concatenate([self._enc, np.zeros(cap, dtype=_ENC)])
            ring = np.zeros((2 * cap, self._ring.shape[1]), dtype=_RING)
            ring[:cap] = self._ring
            self._ring = ring
            self._names.extend([("", "")] * cap)
            self._free.extend(range(2 * cap - 1, cap - 1, -1))
        e = self._free.pop()
        self._enc[e] = 0
        for name, value in _ENC_FRESH.items():
            self._enc[name][e] = value
        self._ring[e]["tl"] = np.nan
        self._names[e] = key
        return e

    def _widen_ring(self) -> None:
        """Twice the frames per ring, each frame moved to its place in the wider ring."""
        old = self._ring
        k = old.shape[1]
        n = self._enc["n"][:, None]
        p = np.arange(k)[None, :]
        j = n - 1 - ((n - 1 - p) % k)  # the frame number each place holds (< 0: none)
        ring = np.zeros((old.shape[0], 2 * k), dtype=_RING)
        ring["tl"] = np.nan
        e, q = np.nonzero(j >= 0)
        ring[e, j[e, q] % (2 * k)] = old[e, q]
        self._ring = ring

    # ------------------------------------------------------------------ folding
    def _fold(self, es: np.ndarray, ended: bool) -> None:
        """Fold the next frame of each encounter in ``es`` into its running figures (``ended``:
        the encounter has ended, so a frame with no next one is its last)."""
        enc, ring = self._enc, self._ring
        k = ring.shape[1]
        i = enc["done"][es]
        n = enc["n"][es]
        r = ring[es]
        a = np.arange(len(es))
        tc = r["tl"][a, i % k]
        d = r["tl"] - tc[:, None]
        m = np.abs(d) <= self.half  # NaN (no frame) is not in it
        zero = np.zeros(len(es))

        def smoothed(values: np.ndarray) -> np.ndarray:
            ok = m & np.isfinite(values)  # as the batch's: finite values only
            dm, vz = np.where(ok, d, 0.0), np.where(ok, values, 0.0)
            n_ok = ok.sum(axis=1).astype(np.float64)
            sums = dm.sum(axis=1), (dm * dm).sum(axis=1), vz.sum(axis=1), (dm * vz).sum(axis=1)
            return line_value(n_ok, *sums, zero)

        gap, dv = smoothed(r["gap"]), smoothed(r["dv"])
        cur = r[a, i % k]
        ttc, dr, mt = frame_measures(gap, dv, cur["ra"], self.cfg)
        has_next = i + 1 < n
        nxt = r["tl"][a, (i + 1) % k]
        prv = r["tl"][a, (i - 1) % k]
        back = np.where(i > 0, tc - prv, 0.0)
        if not ended:
            assert has_next.all()
        dt = np.where(has_next, nxt - tc, back)
        tet, tit = under_threshold(ttc, dt, self.cfg)
        take = (ttc < enc["min_ttc"][es]) | (i == 0)
        if take.any():
            et, ct = es[take], cur[take]
            enc["min_ttc"][et] = ttc[take]
            enc["at_t"][et] = ct["t"]
            enc["at_mx"][et] = ct["mx"]
            enc["at_my"][et] = ct["my"]
            enc["at_angle"][et] = ct["angle"]
            enc["at_lane"][et] = ct["lane"]
            enc["at_gap"][et] = gap[take]
            enc["at_dv"][et] = dv[take]
        enc["max_drac"][es] = np.maximum(enc["max_drac"][es], dr)
        enc["min_mttc"][es] = np.minimum(enc["min_mttc"][es], mt)
        enc["tet"][es] += tet
        enc["tit"][es] += tit
        enc["done"][es] = i + 1

    def _fold_ready(self, t: float) -> None:
        """Fold every frame whose smoothing window is complete at ``t`` and that has a next
        frame."""
        enc = self._enc
        while True:
            es = np.fromiter(self._open.values(), dtype=np.int64, count=len(self._open))
            if not len(es):
                return
            i = enc["done"][es]
            ready = i + 1 < enc["n"][es]
            tl_i = self._ring["tl"][es, i % self._ring.shape[1]]
            ready &= (t - enc["t0"][es]) - tl_i >= self.half
            if not ready.any():
                return
            self._fold(es[ready], ended=False)

    def _end(self, es: list[int]) -> None:
        """The encounters ``es`` have ended: fold their remaining frames; out as conflicts when
        their PET is known."""
        for key in [self._names[e] for e in es]:
            del self._open[key]
        arr = np.asarray(es, dtype=np.int64)
        while len(arr):
            left = arr[self._enc["done"][arr] < self._enc["n"][arr]]
            if not len(left):
                break
            self._fold(left, ended=True)
            arr = left
        for e in es:
            if e in self._cut_ins:
                self._waiting.add(e)
            else:
                self._emit(e)

    def _emit(self, e: int) -> None:
        rec = self._enc[e]
        s = self.cfg
        ttc = float(rec["min_ttc"])
        pet_s = float(rec["pet"])
        if is_conflict(ttc, float(rec["tet"]), pet_s, s):
            at = "at" if math.isfinite(ttc) else "first"
            time = float(rec["at_t"]) if at == "at" else float(rec["t0"])
            dr = float(rec["max_drac"])
            kind, severity = classify(
                float(rec[f"{at}_angle"]), bool(rec["lane_change"]), ttc, dr, s
            )
            follower, leader = self._names[e]
            lane = int(rec[f"{at}_lane"])
            self._out.append(
                Conflict(
                    type=kind,
                    severity=severity,
                    follower=follower,
                    leader=leader,
                    time=time,
                    x=float(rec[f"{at}_mx"]),
                    y=float(rec[f"{at}_my"]),
                    lane_id=str(self.lanes.ids_of(np.array([lane]))[0]),
                    min_ttc_s=ttc,
                    pet_s=pet_s,
                    max_drac_mps2=dr,
                    mttc_s=float(rec["min_mttc"]),
                    tet_s=float(rec["tet"]),
                    tit_s2=float(rec["tit"]),
                    gap_m=float(rec["at_gap"]),
                    closing_mps=float(rec["at_dv"]),
                    start_s=float(rec["t0"]),
                    end_s=float(rec["last"]),
                )
            )
        self._names[e] = ("", "")
        self._free.append(e)

    def _set_pet(self, e: int, value: float) -> None:
        self._enc["pet"][e] = value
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

    # ------------------------------------------------------------------ step
    def step(self, rows: LiveRows) -> None:
        """One frame: track lanes and lane runs, end the encounters that paused, start and feed
        the encounters of this frame, fold what is ready."""
        feat, fr, s, t = rows.feat, rows.feat.frames, self.cfg, rows.t
        d = self.table.data
        slots = rows.slots
        lane = feat.lane.astype(np.int64)
        prev = d["ssm_lane"][slots]
        change = (prev >= 0) & (lane >= 0) & (lane != prev)
        d["ssm_lc_t"][slots] = np.where(change, t, d["ssm_lc_t"][slots])
        run = np.where(lane != prev, 0, d["ssm_run_n"][slots])
        place = run % s.pet_max_rows
        d["ssm_run_t"][slots, place] = t
        d["ssm_run_rear"][slots, place] = feat.s - 0.5 * fr.length
        d["ssm_run_n"][slots] = run + 1
        d["ssm_lane"][slots] = lane
        front = feat.s + 0.5 * fr.length
        self._step_cut_ins(rows, front)

        enc = self._enc
        if self._open:
            es = np.fromiter(self._open.values(), dtype=np.int64, count=len(self._open))
            paused = es[t - enc["last"][es] > s.encounter_gap_s]
            if len(paused):
                self._end(paused.tolist())
        ctx = feat.ctx
        sel = np.flatnonzero((ctx.leader >= 0) & feat.is_vehicle)
        if len(sel):
            self._feed(rows, sel, ctx.leader[sel], front)
        self._fold_ready(t)

    def _feed(self, rows: LiveRows, sel: np.ndarray, lead: np.ndarray, front: np.ndarray) -> None:
        feat, fr, s, t = rows.feat, rows.feat.frames, self.cfg, rows.t
        names = rows.names
        d = self.table.data
        es = np.empty(len(sel), dtype=np.int64)
        fresh = []
        for j, (f, ld) in enumerate(zip(names[sel].tolist(), names[lead].tolist(), strict=True)):
            e = self._open.get((f, ld))
            if e is None:
                e = self._open[(f, ld)] = self._new_slot((f, ld))
                fresh.append(j)
            es[j] = e
        mx = 0.5 * (fr.x[sel] + fr.x[lead])
        my = 0.5 * (fr.y[sel] + fr.y[lead])
        ang = angle_deg(feat.ux[sel], feat.uy[sel], feat.ux[lead], feat.uy[lead])
        lane = feat.lane[sel].astype(np.int64)
        enc = self._enc
        if fresh:
            fj = np.asarray(fresh)
            ef, rf, lf = es[fj], sel[fj], lead[fj]
            enc["t0"][ef] = t
            enc["first_mx"][ef] = mx[fj]
            enc["first_my"][ef] = my[fj]
            enc["first_angle"][ef] = ang[fj]
            enc["first_lane"][ef] = lane[fj]
            lc = d["ssm_lc_t"]
            w = s.lane_change_window_s
            lc_f, lc_l = lc[rows.slots[rf]], lc[rows.slots[lf]]
            changed = (t - lc_f <= w) | (t - lc_l <= w)
            enc["lane_change"][ef] = changed
            for j in np.flatnonzero(changed).tolist():
                moved = bool(lc_f[j] > lc_l[j])
                self._start_pet(int(ef[j]), rows, int(rf[j]), int(lf[j]), moved, front)
        k = self._ring.shape[1]
        full = es[enc["n"][es] >= k]
        if len(full):  # a ring full of frames that windows still need: widen it
            r = self._ring[full]
            need_from = r["tl"][np.arange(len(full)), enc["done"][full] % k] - self.half
            if ((r["tl"] >= need_from[:, None]).sum(axis=1) >= k).any():
                self._widen_ring()
                k = self._ring.shape[1]
        n = enc["n"][es]
        place = n % k
        ring = self._ring
        ring["tl"][es, place] = t - enc["t0"][es]
        ring["t"][es, place] = t
        ring["gap"][es, place] = feat.ctx.gap_m[sel]
        ring["dv"][es, place] = feat.ctx.closing_mps[sel]
        ring["ra"][es, place] = fr.accel[sel] - fr.accel[lead]
        ring["mx"][es, place] = mx
        ring["my"][es, place] = my
        ring["angle"][es, place] = ang
        ring["lane"][es, place] = lane
        enc["n"][es] = n + 1
        enc["last"][es] = t

    def _start_pet(
        self, e: int, rows: LiveRows, r: int, lr: int, moved_in: bool, front: np.ndarray
    ) -> None:
        """The PET of a lane-change encounter starting at this frame (follower row ``r``, leader
        row ``lr``): at once where the follower moved in, under way where the leader cut in."""
        feat, fr = rows.feat, rows.feat.frames
        lane = int(feat.lane[r])
        if moved_in:
            self._enc["pet"][e] = self._moved_in_pet(
                int(rows.slots[lr]), lane, float(front[r]), rows.t
            )
            return
        target = float(feat.s[lr] - 0.5 * fr.length[lr])
        if front[r] >= target or self.cfg.pet_max_rows <= 1:
            self._enc["pet"][e] = math.nan
            return
        self._cut_ins[e] = _CutIn(
            slot=int(rows.slots[r]), follower=str(rows.names[r]), lane=lane, target=target,
            t0=rows.t, t=rows.t, pos=float(front[r]),
        )  # fmt: skip

    def take(self) -> list[Conflict]:
        """The conflicts out since the last call (in the order their encounters ended)."""
        out, self._out = self._out, []
        return out

    def finish(self) -> None:
        """End of input: every encounter ends, every PET under way is NaN (their conflicts
        are then taken with :meth:`take`)."""
        self._end(list(self._open.values()))
        for e in list(self._cut_ins):
            self._set_pet(e, math.nan)
