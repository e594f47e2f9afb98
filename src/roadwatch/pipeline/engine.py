"""The rule engine's shared pieces: which rules run, their per-frame predicates, and the pair
hits of accidents and near misses. Both drivers (:mod:`~roadwatch.pipeline.batch`,
:mod:`~roadwatch.pipeline.stream`) call these on their rows, so they decide alike.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from roadwatch.config import Config
from roadwatch.pipeline.events import AssemblerRules, Evidence, Hit, RunRule, detail_value
from roadwatch.pipeline.stitch import stop_gap_s
from roadwatch.road.lanes import LaneMap
from roadwatch.rules import accident as acc_rules
from roadwatch.rules import near_miss as nm_rules
from roadwatch.rules import standing as st_rules
from roadwatch.rules import traffic as tr_rules
from roadwatch.rules.features import Features

KMH = 3.6  # km/h per m/s

#: Accident hit kinds, in the order hits of one frame are handled.
ACCIDENT_KINDS: tuple[str, ...] = (
    "six_rules",
    "rear_contact",
    "lateral_contact",
    "missed_impact",
    "braking_contact",
)
NEAR_MISS_KIND = "short_ttc"


@dataclass(frozen=True)
class TrackRule:
    """A per-track run rule: the run rule, the tolerance of its run (s) and the gap without
    samples that breaks it (s)."""

    rule: RunRule
    tolerance_s: float
    gap_s: float


def track_rules(cfg: Config) -> list[TrackRule]:
    """The enabled per-track run rules in a fixed order."""
    out = []
    st = cfg.standing
    gap, stop_gap = cfg.kinematics.max_gap_s, stop_gap_s(cfg)
    if st.enabled:
        out.append(
            TrackRule(
                RunRule("standing_vehicle", st.min_s, st.confidence), st.tolerance_s, stop_gap
            )
        )
        out.append(
            TrackRule(
                RunRule("standing_shoulder", st.min_s, st.confidence), st.tolerance_s, stop_gap
            )
        )
    bd = cfg.breakdown
    if bd.enabled:
        out.append(TrackRule(RunRule("breakdown", 0.0, bd.confidence), st.tolerance_s, stop_gap))
    sp = cfg.speeding
    if sp.enabled:
        out.append(TrackRule(RunRule("speeding", sp.min_s, sp.confidence), sp.tolerance_s, gap))
    ww = cfg.wrong_way
    if ww.enabled:
        # held by the drivers (min_s and min_distance_m, see wrong_way_latched): no hold here
        out.append(TrackRule(RunRule("wrong_way", 0.0, ww.confidence), ww.tolerance_s, gap))
    pd = cfg.pedestrian
    if pd.enabled:
        out.append(
            TrackRule(RunRule("pedestrian_on_road", pd.min_s, pd.confidence), pd.tolerance_s, gap)
        )
    return out


def jam_rule(cfg: Config) -> RunRule | None:
    j = cfg.traffic_jam
    return RunRule("traffic_jam", j.min_s, j.confidence) if j.enabled else None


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


def track_predicates(
    feat: Features,
    cfg: Config,
    stand: np.ndarray,
    standing_lane: np.ndarray,
    breakdown: np.ndarray,
    in_accident: np.ndarray,
    participant: np.ndarray,
) -> dict[str, np.ndarray]:
    """Per-row predicates of the per-track rules (``stand``: standing; ``standing_lane``: the
    standing-vehicle condition and ``breakdown`` the latched breakdown condition, see
    :func:`standing_conditions`; ``in_accident``: the row's vehicle is at the scene of an
    accident in progress; ``participant``: it is one of that accident's vehicles — a wreck
    standing in a driving lane is a standing vehicle whatever stands around it)."""
    out: dict[str, np.ndarray] = {}
    free = ~in_accident
    if cfg.standing.enabled:
        wreck = stand & feat.on_road_lane & participant
        out["standing_vehicle"] = (standing_lane & feat.on_road_lane & free) | wreck
        out["standing_shoulder"] = st_rules.standing_on_shoulder(stand, feat) & free
    if cfg.breakdown.enabled:
        out["breakdown"] = breakdown & free
    if cfg.speeding.enabled:
        out["speeding"] = tr_rules.speeding(feat, cfg.speeding)
    if cfg.wrong_way.enabled:
        out["wrong_way"] = tr_rules.wrong_way(feat, cfg.wrong_way)
    if cfg.pedestrian.enabled:
        out["pedestrian_on_road"] = tr_rules.pedestrian_on_road(feat, cfg.pedestrian)
    return out


def standing_conditions(
    feat: Features,
    cfg: Config,
    stand: np.ndarray,
    stand_start: np.ndarray,
    last_explained: np.ndarray,
) -> np.ndarray:
    """(3, n): the per-row conditions of ``standing_vehicle`` (standing in a lane, not queued,
    no jam around), ``breakdown`` and of being queued in a driving lane (``stand_start``: the stop's start, ``last_explained``
    its last explained sample, s; see :mod:`roadwatch.rules.standing`). The breakdown
    condition is latched over the vehicle's standing run by the drivers (once met, it holds
    until the vehicle moves), so a flickering queue or traffic state does not split one
    breakdown into several events."""
    if not stand.any():  # most live frames: nothing stands
        return np.zeros((3, len(stand)), dtype=bool)
    t = feat.frames.t
    flows = st_rules.traffic_flows(feat, cfg.breakdown)
    queued = st_rules.queued_now(t, last_explained, cfg.standing)
    sv = st_rules.standing_in_lane(stand, queued, flows, feat)
    unexplained = st_rules.unexplained_s(t, stand_start, last_explained)
    bd = st_rules.breakdown_qualifies(stand, stand_start, unexplained, flows, feat, cfg.breakdown)
    waiting = st_rules.merge_waiting(stand, feat, cfg.standing)
    if waiting.any():  # waiting for a gap at a lane's end: no alarm; a breakdown only later
        sv &= ~waiting
        bd &= ~waiting | (t - stand_start >= cfg.breakdown.min_s + cfg.standing.merge_wait_max_s)
    return np.array([sv, bd, stand & feat.on_road_lane & queued])


def wrong_way_latched(feat: Features, held: np.ndarray, latched: np.ndarray) -> np.ndarray:
    """The wrong-way condition of the events: ``held`` (the per-frame condition held for
    ``min_s`` and ``min_distance_m`` since its run began), and once a vehicle was caught
    (``latched``: held earlier in this track segment) for the rest of its segment while on a
    lane, even standing or turning, so one event covers it."""
    return held | (latched & feat.on_lane & feat.is_vehicle)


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
) -> PairHits:
    """All accident hits of the rows (one or many frames).

    ``last_fast_t``, ``last_fast_v`` per row: when (s) the vehicle last moved at
    ``abrupt_from_kmh`` or more, at which speed (m/s); -inf / NaN if never;
    ``segment_age_s``: s since the row's track segment began.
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
    return _cat(parts)


def near_miss_hits(feat: Features, cfg: Config) -> PairHits:
    """Near-miss hits: rows with a short TTC to their leader."""
    if not cfg.near_miss.enabled:
        return _cat([])
    r = nm_rules.near_miss(feat, cfg.near_miss).nonzero()[0]
    return _cat([(0, r, feat.ctx.leader[r], feat.frames.t[r])] if len(r) else [])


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
    name_of: Callable[[np.ndarray], np.ndarray],
    lanes: LaneMap,
) -> list[Hit]:
    """Hit records (track names, position, details), sorted by (kind, a, b)."""
    if not len(hits):
        return []
    fr = feat.frames
    na = name_of(hits.a)
    nb = name_of(hits.b)
    contact_kinds = {"rear_contact", "lateral_contact", "braking_contact"}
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
ACCIDENT_CONFIRMS: tuple[bool, ...] = (False, False, False, True, True)


def frame_evidence(
    feat: Features,
    touching: np.ndarray,
    impacts: np.ndarray,
    stopped: np.ndarray,
    braking: np.ndarray,
    young: np.ndarray,
    name_of: Callable[[np.ndarray], np.ndarray],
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
