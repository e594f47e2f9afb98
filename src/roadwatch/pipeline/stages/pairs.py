"""Pair incidents: accidents and near misses.

Per frame, the pair hits of the accident rules (:mod:`roadwatch.rules.accident`: six rules,
rear / lateral / braking contact, missed impact, pushed, stopped impact) with the frame's crash
evidence, and the near-miss hits the conflicts stage found
(:mod:`roadwatch.pipeline.stages.conflicts`: they are known half the smoothing window after their
frame), go through one :class:`~roadwatch.pipeline.events.PairAssembler` per type, which raises
candidates, confirms, withdraws and ends incidents. The batch function steps the assemblers only
on frames where something can change; the live class steps them on every frame with a hit or an
open incident. Both tell the later stages which rows are at an accident's scene (its vehicles,
and the rows within ``accident.scene_radius_m``) and where confirmed accidents ended.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from roadwatch.config import Config
from roadwatch.events import Event
from roadwatch.pipeline.events import (
    KMH,
    AssemblerRules,
    Evidence,
    Hit,
    NearMisses,
    PairAssembler,
    Update,
    detail_value,
)
from roadwatch.pipeline.stages import BatchRows, LiveRows, NameOf, TrackTable
from roadwatch.recording import Recording
from roadwatch.road.lanes import LaneMap
from roadwatch.rules import accident as acc_rules
from roadwatch.rules.features import Features

#: Accident hit kinds, in the order hits of one frame are handled.
ACCIDENT_KINDS: tuple[str, ...] = (
    "six_rules",
    "rear_contact",
    "lateral_contact",
    "missed_impact",
    "braking_contact",
    "pushed",
    "stopped_impact",
)


def accident_rules(cfg: Config) -> AssemblerRules:
    a = cfg.accident
    return AssemblerRules(
        type="accident",
        mode="evidence",
        horizon_s=a.evidence_horizon_s,
        require_evidence=a.require_evidence,
        merge_radius_m=a.merge_radius_m,
        merge_gap_s=a.merge_gap_s,
        confidence=a.confidence,
        scene_hold_s=a.scene_hold_s,
        successor_s=a.successor_s,
    )


def near_miss_rules(cfg: Config) -> AssemblerRules:
    m = cfg.near_miss
    return AssemblerRules(
        type="near_miss",
        mode="timeout",
        horizon_s=m.confirm_after_s,
        require_evidence=False,
        merge_radius_m=0.0,
        merge_gap_s=m.merge_gap_s,
        confidence=m.confidence,
    )


@dataclass(frozen=True, eq=False)
class PairHits:
    """Hits as arrays: ``kind`` index into the kinds tuple, rows ``a``, ``b`` (a is the rear /
    abrupt vehicle where that applies), estimated incident ``start`` (s)."""

    kind: np.ndarray
    a: np.ndarray
    b: np.ndarray
    start: np.ndarray

    def __len__(self) -> int:
        return len(self.kind)

    def take(self, sel: np.ndarray) -> PairHits:
        return PairHits(self.kind[sel], self.a[sel], self.b[sel], self.start[sel])


def _cat(parts: list[tuple[int, np.ndarray, np.ndarray, np.ndarray]]) -> PairHits:
    if not parts:
        e = np.empty(0, dtype=np.int64)
        return PairHits(e, e, e, np.empty(0))
    return PairHits(
        np.concatenate([np.full(len(a), k, dtype=np.int64) for k, a, _, _ in parts]),
        np.concatenate([a for _, a, _, _ in parts]).astype(np.int64),
        np.concatenate([b for _, _, b, _ in parts]).astype(np.int64),
        np.concatenate([s for _, _, _, s in parts]).astype(np.float64),
    )


def accident_hits(
    feat: Features,
    last_fast_t: np.ndarray,
    last_fast_v: np.ndarray,
    cfg: Config,
    segment_age_s: np.ndarray,
    kick_t: np.ndarray,
) -> PairHits:
    """All accident hits of the rows (one or many frames).

    ``last_fast_t``, ``last_fast_v`` per row: when (s) the vehicle last moved at
    ``abrupt_from_kmh`` or more, at which speed (m/s); -inf / NaN if never;
    ``segment_age_s``: s since the row's track segment began; ``kick_t``: when (s) the vehicle
    was last kicked forward (:func:`roadwatch.rules.accident.kicked`), -inf never.
    """
    a = cfg.accident
    if not a.enabled:
        return _cat([])
    t = feat.frames.t
    ctx = feat.ctx
    parts = []
    r = acc_rules.six_rules(feat, a).nonzero()[0]
    if len(r):
        ttc = ctx.ttc_s[r]
        start = t[r] + np.where(np.isfinite(ttc), ttc, 0.0)
        parts.append((0, r, ctx.leader[r], start))
    if a.contact_enabled:
        r = acc_rules.rear_contact(feat, a).nonzero()[0]
        if len(r):
            parts.append((1, r, ctx.leader[r], t[r]))
    if a.lateral_enabled and len(feat.pair_i):
        p = acc_rules.lateral_contact(feat, a).nonzero()[0]
        if len(p):
            parts.append((2, feat.pair_i[p], feat.pair_j[p], t[feat.pair_i[p]]))
    if a.missed_enabled and len(feat.pair_i):
        recent_fast = acc_rules.abrupt_stop(feat, last_fast_t, last_fast_v, a)
        p = acc_rules.missed_impact(feat, recent_fast, a).nonzero()[0]
        if len(p):
            i, j = feat.pair_i[p], feat.pair_j[p]
            first_i = recent_fast[i] & feat.on_road_lane[i]
            ai = np.where(first_i, i, j)
            bj = np.where(first_i, j, i)
            parts.append((3, ai, bj, last_fast_t[ai]))
    if a.braking_contact_enabled and len(feat.pair_i):
        p = acc_rules.braking_contact(feat, a, segment_age_s).nonzero()[0]
        if len(p):
            parts.append((4, feat.pair_i[p], feat.pair_j[p], t[feat.pair_i[p]]))
    if a.pushed_enabled:
        r = acc_rules.pushed(feat, kick_t, a).nonzero()[0]
        if len(r):
            lead = ctx.leader[r]
            parts.append((5, r, lead, kick_t[lead]))
    if a.stopped_impact_enabled and len(feat.pair_i):
        p = acc_rules.stopped_impact(feat, last_fast_t, segment_age_s, a).nonzero()[0]
        if len(p):
            i, j = feat.pair_i[p], feat.pair_j[p]
            parts.append((6, i, j, np.minimum(last_fast_t[i], last_fast_t[j])))
    return _cat(parts)


@dataclass(frozen=True, eq=False)
class EvidenceRows:
    """Crash evidence of the rows as indices: near pairs ``touching`` and ``impacts``, rows
    ``stopped``, ``braking`` and ``young`` (track segment at most ``accident.successor_s``
    old: possibly a crashed vehicle's new id)."""

    touching: np.ndarray
    impacts: np.ndarray
    stopped: np.ndarray
    braking: np.ndarray
    young: np.ndarray


def evidence_rows(feat: Features, cfg: Config, segment_age_s: np.ndarray) -> EvidenceRows:
    """Crash evidence of all rows (one or many frames); ``segment_age_s`` per row: s since its
    track segment began."""
    a = cfg.accident
    if not len(feat.pair_i):
        e = np.empty(0, dtype=np.int64)
        touch, imp = e, e
    else:
        touch = np.flatnonzero(acc_rules.touching_stopped(feat, a))
        imp = np.flatnonzero(acc_rules.impact(feat, a))
    return EvidenceRows(
        touch,
        imp,
        np.flatnonzero(acc_rules.stopped(feat, a)),
        np.flatnonzero(acc_rules.braking(feat, a, segment_age_s)),
        np.flatnonzero(segment_age_s <= a.successor_s),
    )


def make_hits(
    hits: PairHits,
    kinds: tuple[str, ...],
    confirms: tuple[bool, ...],
    feat: Features,
    name_of: NameOf,
    lanes: LaneMap,
) -> list[Hit]:
    """Hit records (track names, position, details), sorted by (kind, a, b)."""
    if not len(hits):
        return []
    fr = feat.frames
    na = name_of(hits.a)
    nb = name_of(hits.b)
    contact_kinds = {"rear_contact", "lateral_contact", "braking_contact", "pushed"}
    out = []
    for k in range(len(hits)):
        i = int(hits.a[k])
        j = int(hits.b[k])
        a_name, b_name = str(na[k]), str(nb[k])
        lane = int(feat.lane[i])
        kind = int(hits.kind[k])
        details = {
            "speed_kmh": detail_value(fr.speed[i] * KMH),
            "other_speed_kmh": detail_value(fr.speed[j] * KMH),
        }
        if feat.ctx.leader[i] == j:
            details["gap_m"] = detail_value(feat.ctx.gap_m[i])
            details["ttc_s"] = detail_value(feat.ctx.ttc_s[i])
        lo, hi = sorted((a_name, b_name))
        out.append(
            Hit(
                kind=kinds[kind],
                a=lo,
                b=hi,
                x=float(0.5 * (fr.x[i] + fr.x[j])),
                y=float(0.5 * (fr.y[i] + fr.y[j])),
                lane_id=lanes.lane_ids[lane] if lane >= 0 else None,
                start=float(hits.start[k]),
                confirms=confirms[kind],
                contact=kinds[kind] in contact_kinds,
                details=details,
            )
        )
    out.sort(key=lambda h: (kinds.index(h.kind), h.a, h.b))
    return out


#: Per accident hit kind: is the hit evidence by itself?
ACCIDENT_CONFIRMS: tuple[bool, ...] = (False, False, False, True, True, False, False)


def frame_evidence(
    feat: Features,
    touching: np.ndarray,
    impacts: np.ndarray,
    stopped: np.ndarray,
    braking: np.ndarray,
    young: np.ndarray,
    name_of: NameOf,
) -> Evidence:
    """One frame's :class:`Evidence` from pair indices and row indices."""

    def pairs(sel: np.ndarray) -> tuple[tuple[str, str], ...]:
        a = name_of(feat.pair_i[sel])
        b = name_of(feat.pair_j[sel])
        out = set()
        for x, y in zip(a.tolist(), b.tolist(), strict=True):
            x, y = str(x), str(y)
            out.add((x, y) if x < y else (y, x))
        return tuple(sorted(out))

    def names(rows: np.ndarray) -> frozenset[str]:
        return frozenset(str(v) for v in name_of(rows))

    return Evidence(pairs(touching), pairs(impacts), names(stopped), names(braking), names(young))


# ------------------------------------------------------------------------------- batch
def last_fast(
    key: np.ndarray, t: np.ndarray, speed: np.ndarray, fast: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Per row (sorted by key, t): time and speed of the last row of the same key, this one
    included, where ``fast`` holds (-inf and NaN if none)."""
    n = len(t)
    idx = np.arange(n)
    first = np.ones(n, dtype=bool)
    first[1:] = key[1:] != key[:-1]
    key_start = np.maximum.accumulate(np.where(first, idx, 0))
    ff = np.maximum.accumulate(np.where(fast, idx, -1))
    ok = ff >= key_start
    ffc = np.maximum(ff, 0)
    return np.where(ok, t[ffc], -np.inf), np.where(ok, speed[ffc], np.nan)


def batch(rows: BatchRows) -> list[Event]:
    """The accidents and near misses of a recording; sets ``rows.member``,
    ``rows.in_accident`` and ``rows.sites``."""
    assert rows.near_misses is not None, "the conflicts stage runs first"
    events, log, sites = _pair_events(rows.rec, rows.feat, rows.fi, rows.name_of, rows.lanes,
                                      rows.cfg, rows.end_time, rows.near_misses,
                                      rows.segment_age)  # fmt: skip
    rows.member, rows.in_accident = _in_accident(
        rows.rec, rows.fi, rows.feat, log, rows.cfg.accident.scene_radius_m
    )
    rows.sites = sites
    return events


def _pair_events(
    rec: Recording,
    feat: Features,
    fi: np.ndarray,
    name_of: NameOf,
    lanes: LaneMap,
    cfg: Config,
    end_time: float,
    nm_hits: NearMisses,
    age: np.ndarray,
) -> tuple[list[Event], list[tuple[float, frozenset[str], tuple]], list]:
    t = feat.frames.t
    a = cfg.accident
    speed = feat.frames.speed
    lf_t, lf_v = last_fast(rec.track, t, speed, speed * KMH >= a.abrupt_from_kmh)
    same = np.zeros(len(t), dtype=bool)
    same[1:] = (rec.track[1:] == rec.track[:-1]) & ~feat.frames.segment_start[1:]
    prev = np.where(same, np.roll(speed, 1), np.nan)
    kick_t, _ = last_fast(rec.track, t, speed, acc_rules.kicked(feat, prev, age, a))
    acc_hits = accident_hits(feat, lf_t, lf_v, cfg, age, kick_t)
    evr = evidence_rows(feat, cfg, age)
    n_frames = len(rec.frame_ids)
    frame_times = rec.frame_times

    def by_frame(f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Order of items by frame index ``f`` and the offsets of each frame."""
        order = np.argsort(f, kind="stable")
        return order, np.searchsorted(f[order], np.arange(n_frames + 1))

    acc_order, acc_off = by_frame(fi[acc_hits.a])
    nm_order, nm_off = by_frame(nm_hits.frame)
    groups = []
    for sel, rows in (
        (evr.touching, feat.pair_i[evr.touching]),
        (evr.impacts, feat.pair_i[evr.impacts]),
        (evr.stopped, evr.stopped),
        (evr.braking, evr.braking),
        (evr.young, evr.young),
    ):
        order, off = by_frame(fi[rows])
        groups.append((sel[order], off))
    hit_frames = np.unique(np.concatenate([fi[acc_hits.a], nm_hits.frame]))

    acc = PairAssembler(accident_rules(cfg), record_active=True)
    nm = PairAssembler(near_miss_rules(cfg))
    if not len(hit_frames):
        return [], [], []
    k = int(hit_frames[0])
    while k < n_frames:
        tk = float(frame_times[k])
        ah = acc_hits.take(acc_order[acc_off[k] : acc_off[k + 1]])
        hits = make_hits(ah, ACCIDENT_KINDS, ACCIDENT_CONFIRMS, feat, name_of, lanes)

        def evidence(k: int = k) -> Evidence:
            touching, impacts, stopped, braking, young = (g[o[k] : o[k + 1]] for g, o in groups)
            return frame_evidence(feat, touching, impacts, stopped, braking, young, name_of)

        acc.step(tk, hits, evidence)
        nh = nm_hits.take(nm_order[nm_off[k] : nm_off[k + 1]]).hits(lanes.lane_ids)
        if nh or nm.busy:
            nm.step(tk, nh, None, acc.active_tracks())
        if acc.busy or nm.busy:
            k += 1
        else:
            nxt = np.searchsorted(hit_frames, k, side="right")
            if nxt >= len(hit_frames):
                break
            k = int(hit_frames[nxt])
    acc.finish(end_time)
    nm.finish(end_time)
    return acc.events() + nm.events(), acc.active_log or [], acc.sites


def _in_accident(
    rec: Recording,
    fi: np.ndarray,
    feat: Features,
    log: list[tuple[float, frozenset[str], tuple]],
    radius_m: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Per row: its vehicle was one of an accident in progress at its frame (after that frame's
    accident step), and: it was, or within ``radius_m`` of one (see :func:`scene_mask`); from
    the assembler's log of (frame time, active tracks, active places)."""
    member = np.zeros(rec.n_rows, dtype=bool)
    out = np.zeros(rec.n_rows, dtype=bool)
    if not log:
        return member, out
    frame_of = {float(tk): k for k, tk in enumerate(rec.frame_times.tolist())}
    names = rec.track_names.astype(str)
    order = np.argsort(fi, kind="stable")
    offsets = np.searchsorted(fi[order], np.arange(len(rec.frame_ids) + 1))
    x, y = feat.frames.x, feat.frames.y
    for tk, tracks, places in log:
        k = frame_of[tk]
        rows = order[offsets[k] : offsets[k + 1]]
        m, sc = scene_mask(names[rec.track[rows]], x[rows], y[rows], tracks, places, radius_m)
        member[rows] = m
        out[rows] = sc
    return member, out


def after_accident(
    t: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    sites: list[tuple[float, float, float]],
    cfg: Config,
) -> np.ndarray:
    """Per row (time ``t`` s, place ``x, y`` m): within ``accident.scene_radius_m`` of a
    confirmed accident's place (``sites``: x, y, the time it ended) that ended at most
    ``breakdown.after_accident_s`` before (at that frame's step or earlier)."""
    out = np.zeros(len(t), dtype=bool)
    hold = cfg.breakdown.after_accident_s
    if hold <= 0:
        return out
    r2 = cfg.accident.scene_radius_m**2
    for sx, sy, end in sites:
        dt = t - end
        out |= (dt >= 0) & (dt <= hold) & ((x - sx) ** 2 + (y - sy) ** 2 <= r2)
    return out


def scene_mask(
    names: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    tracks: frozenset[str],
    places: tuple[tuple[float, float], ...],
    radius_m: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Rows of one frame that are vehicles of an active accident, and those that are or lie
    within ``radius_m`` of one."""
    member = np.array([n in tracks for n in names.tolist()], dtype=bool)
    out = member.copy()
    r2 = radius_m * radius_m
    for px, py in places:
        dx = x - px
        dy = y - py
        out |= dx * dx + dy * dy <= r2
    return member, out


# -------------------------------------------------------------------------------- live
class Live:
    """The live pair stage: both assemblers and, per track, when it last moved fast, when it was
    last kicked forward and its previous speed."""

    def __init__(self, lanes: LaneMap, cfg: Config, table: TrackTable) -> None:
        self.lanes = lanes
        self.cfg = cfg
        self.table = table
        table.add([("last_fast", "f8", -np.inf), ("last_fast_v", "f8", np.nan),
                   ("kick_t", "f8", -np.inf), ("prev_speed", "f8", np.nan)])  # fmt: skip
        self.acc = PairAssembler(accident_rules(cfg))
        self.nm = PairAssembler(near_miss_rules(cfg))

    def step(self, rows: LiveRows) -> list[Update]:
        """Step the assemblers with this frame's hits; sets ``rows.member``,
        ``rows.in_accident`` and ``rows.after``."""
        out = self._step_pairs(rows)
        cfg, feat, t, n = self.cfg, rows.feat, rows.t, len(rows.slots)
        active = self.acc.active_tracks()
        if active:
            rows.member, rows.in_accident = scene_mask(
                rows.names, feat.frames.x, feat.frames.y, frozenset(active),
                self.acc.active_places(), cfg.accident.scene_radius_m,
            )  # fmt: skip
        else:
            rows.member = rows.in_accident = np.zeros(n, dtype=bool)
        hold = cfg.breakdown.after_accident_s
        sites = [(x, y, end) for x, y, end in self.acc.sites if t - end <= hold]
        rows.after = after_accident(feat.frames.t, feat.frames.x, feat.frames.y, sites, cfg)
        return out

    def _step_pairs(self, rows: LiveRows) -> list[Update]:
        cfg, lanes, feat, t, slots = self.cfg, self.lanes, rows.feat, rows.t, rows.slots
        name_of = rows.name_of
        state = self.table.data
        fr = feat.frames
        fast = fr.speed * KMH >= cfg.accident.abrupt_from_kmh
        state["last_fast"][slots[fast]] = t
        state["last_fast_v"][slots[fast]] = fr.speed[fast]
        age = rows.segment_age
        prev = np.where(fr.segment_start, np.nan, state["prev_speed"][slots])
        kick = acc_rules.kicked(feat, prev, age, cfg.accident)
        state["kick_t"][slots[kick]] = t
        state["prev_speed"][slots] = fr.speed
        ah = accident_hits(feat, state["last_fast"][slots], state["last_fast_v"][slots], cfg, age,
                           state["kick_t"][slots])  # fmt: skip
        acc_hits = make_hits(ah, ACCIDENT_KINDS, ACCIDENT_CONFIRMS, feat, name_of, lanes)
        assert rows.near_misses is not None, "the conflicts stage runs first"
        nm_hits = rows.near_misses.hits(lanes.lane_ids)

        def evidence() -> Evidence:
            e = evidence_rows(feat, cfg, age)
            return frame_evidence(
                feat, e.touching, e.impacts, e.stopped, e.braking, e.young, name_of
            )

        out: list[Update] = []
        if acc_hits or self.acc.busy:
            out += self.acc.step(t, acc_hits, evidence)
        if nm_hits or self.nm.busy:
            out += self.nm.step(t, nm_hits, None, self.acc.active_tracks())
        return out

    def finish(self, end_time: float) -> list[Event]:
        """Close the open incidents; returns every incident of the stream (final)."""
        self.acc.finish(end_time)
        self.nm.finish(end_time)
        return self.acc.events() + self.nm.events()
