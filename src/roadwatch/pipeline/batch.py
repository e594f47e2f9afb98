"""The batch driver: the whole recording at once, vectorised across frames.

Kinematics per track (:func:`~roadwatch.road.kinematics.track_kinematics`), features for all
rows at once (:func:`~roadwatch.rules.features.compute_features`, frames kept apart by their
frame index), runs per track with :func:`~roadwatch.rules.temporal.runs`, run events with
:func:`~roadwatch.pipeline.events.batch_run_events`; the sparse pair hits go through the same
:class:`~roadwatch.pipeline.events.PairAssembler` as the stream, stepped only on frames where
something can change. The result equals :func:`roadwatch.pipeline.stream.run_stream`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from roadwatch.config import Config
from roadwatch.errors import InputError
from roadwatch.events import Event
from roadwatch.pipeline import engine
from roadwatch.pipeline.blocked import blocked_batch
from roadwatch.pipeline.causes import link_causes
from roadwatch.pipeline.events import (
    PairAssembler,
    RunRule,
    batch_run_events,
    detail_value,
    run_event,
    sort_events,
)
from roadwatch.pipeline.jams import current, jam_details
from roadwatch.pipeline.stitch import (
    STOP_TYPES,
    merge_continued,
    stitch_batch,
    stop_event_ids,
    stop_gap_s,
)
from roadwatch.pipeline.wrongway import batch_candidates, continued_details, predecessor
from roadwatch.recording import Recording
from roadwatch.road.kinematics import track_kinematics
from roadwatch.road.lanes import LaneMap
from roadwatch.rules import standing as st_rules
from roadwatch.rules import traffic as tr_rules
from roadwatch.rules.features import Features, Frames, compute_features
from roadwatch.rules.temporal import runs

KMH = 3.6


def usable_rows(rec: Recording, cfg: Config) -> Recording:
    """The detections the detector uses: score >= ``input.min_score`` or no score."""
    keep = ~(rec.score < cfg.input.min_score)
    return rec if keep.all() else rec.take(np.flatnonzero(keep))


def frame_index(rec: Recording) -> np.ndarray:
    """Per row: the position of its frame in ``rec.frame_ids``; checks each track's frames rise."""
    fi = np.searchsorted(rec.frame_ids, rec.frame).astype(np.int64)
    same = rec.track[1:] == rec.track[:-1]
    bad = np.flatnonzero(same & (fi[1:] <= fi[:-1]))
    if bad.size:
        r = int(bad[0]) + 1
        raise InputError(
            f"track {rec.track_names[rec.track[r]]} appears twice in frame "
            f"{int(rec.frame[r])} or its frames run against its timestamps",
            source=rec.source,
            field="frame",
        )
    return fi


def recording_features(rec: Recording, lanes: LaneMap, cfg: Config) -> tuple[Features, np.ndarray]:
    """Features of every row (recording order) and the per-row frame index."""
    fi = frame_index(rec)
    ft = rec.frame_times[fi]
    kin = track_kinematics(
        rec.timestamp, rec.x, rec.y, rec.track_start, cfg.kinematics, rec.vx, rec.vy
    )
    fr = Frames(
        fkey=fi,
        t=ft,
        cls=rec.cls,
        x=kin.x,
        y=kin.y,
        yaw=rec.yaw,
        length=rec.length,
        width=rec.width,
        vx=kin.vx,
        vy=kin.vy,
        speed=kin.speed,
        accel=kin.accel,
        segment_start=kin.segment_start,
    )
    return compute_features(fr, lanes, cfg), fi


def detect_batch(
    rec: Recording,
    lanes: LaneMap,
    cfg: Config,
    progress: Callable[[float], None] | None = None,
) -> list[Event]:
    """All events of a recording (see the module docstring); ``progress(fraction)`` is called
    as the stages complete."""

    def tick(f: float) -> None:
        if progress is not None:
            progress(f)

    end_time = float(rec.frame_times[-1]) if len(rec.frame_times) else -np.inf
    rec = usable_rows(rec, cfg)
    feat, fi = recording_features(rec, lanes, cfg)
    tick(0.4)
    fr = feat.frames
    t = fr.t
    key = rec.track
    names = rec.track_names
    gap_s = cfg.kinematics.max_gap_s
    lane_ids = lanes.lane_ids

    def name_of(rows: np.ndarray) -> np.ndarray:
        return names[key[rows]]

    events: list[Event] = []
    # -- accidents and near misses first: their vehicles do not raise standing / breakdown
    pair_events, active_log, sites = _pair_events(rec, feat, fi, name_of, lanes, cfg, end_time)
    events += pair_events
    participant, in_accident = _in_accident(rec, fi, feat, active_log, cfg.accident.scene_radius_m)
    tick(0.6)
    # -- per-track run rules
    stop_gap = stop_gap_s(cfg)
    stopped = st_rules.stopped_state(key, t, fr.speed, cfg.standing, stop_gap)
    stand = st_rules.standing(feat, stopped)
    rn_stand = runs(key, t, stand, stop_gap, cfg.standing.tolerance_s)
    explained = st_rules.explained(stand, feat, cfg.standing)
    explained |= blocked_batch(feat, key, stand, cfg.standing)  # a closed lane ahead
    last_expl = st_rules.last_true_time(explained, t, rn_stand.new)
    ww_pred = ww_latch = None
    if cfg.wrong_way.enabled:
        raw = tr_rules.wrong_way(feat, cfg.wrong_way)
        rn_ww = runs(key, t, raw, gap_s, cfg.wrong_way.tolerance_s)
        first = np.maximum(np.maximum.accumulate(np.where(rn_ww.new, np.arange(len(t)), -1)), 0)
        far = tr_rules.far_enough(fr.x, fr.y, fr.x[first], fr.y[first], cfg.wrong_way)
        held = raw & (t - rn_ww.start >= cfg.wrong_way.min_s) & far
        ww_latch = st_rules.latch(held, np.cumsum(feat.frames.segment_start) - 1)
        ww_pred = engine.wrong_way_latched(feat, held, ww_latch)
    stand_start, link, in_accident, participant, last_expl, ww_stop = stitch_batch(
        rec, fi, fr.x, fr.y, fr.speed, stand, rn_stand, in_accident, participant, last_expl,
        cfg.standing, None if ww_latch is None else st_rules.latch(ww_latch & stand, rn_stand.run),
    )  # fmt: skip
    cond = engine.standing_conditions(feat, cfg, stand, stand_start, last_expl)
    sv = cond[0]  # not latched: a vehicle that stops behind it later makes it queued
    bd = st_rules.latch(cond[1], rn_stand.run) & ~(ww_stop & stand)  # a wrong-way driver's stop
    bd &= ~after_accident(t, fr.x, fr.y, sites, cfg)  # the scene of an accident that has ended
    preds = engine.track_predicates(feat, cfg, stand, sv, bd, in_accident, participant & stand)
    origins = {"breakdown": stand_start}  # per rule, where its event starts (else: its run)
    if ww_pred is not None:
        preds["wrong_way"] = ww_pred
        origins["wrong_way"] = rn_ww.start  # where its wrong-way run began
    for tr in engine.track_rules(cfg):
        pred = preds[tr.rule.type]
        rn = runs(key, t, pred, tr.gap_s, tr.tolerance_s)
        origin = origins.get(tr.rule.type, t)
        make = _track_maker(tr.rule, feat, name_of, lane_ids, link, stand_start, names)
        if tr.rule.type == "wrong_way":
            make = _wrong_way_maker(make, feat, pred, name_of, lanes, cfg)
        events += batch_run_events(tr.rule, t, pred, rn, origin, make)
    tick(0.8)
    # -- traffic jams per carriageway
    jr = engine.jam_rule(cfg)
    if jr is not None:
        events += _jam_events(jr, feat, fi, name_of, cfg, cond[2])
    tick(1.0)
    joined = merge_continued(events, cfg.breakdown.rejoin_s, cfg.standing.stitch_radius_m)
    return sort_events(link_causes(joined, cfg.traffic_jam.cause_radius_m))


def _track_maker(
    rule: RunRule,
    feat: Features,
    name_of: Callable[[np.ndarray], np.ndarray],
    lane_ids: tuple,
    link: np.ndarray,
    stand_start: np.ndarray,
    track_names: np.ndarray,
) -> Callable[[int, int, float, float, float], Event]:
    """``link``: per row the code (into ``track_names``) of the track whose stop the row's
    continues, -1 for none (see :mod:`roadwatch.pipeline.stitch`); ``stand_start`` s."""
    fr = feat.frames
    stop = rule.type in STOP_TYPES

    def make(first: int, det: int, start: float, detected: float, end: float) -> Event:
        lane = int(feat.lane[det])
        pred = str(track_names[link[det]]) if stop and link[det] >= 0 else None
        tracks, details = stop_event_ids(
            str(name_of(np.array([det]))[0]),
            pred,
            track_details(rule.type, feat, det),
            stand_start[det],
        )
        return run_event(
            rule,
            tracks,
            start,
            detected,
            end,
            float(fr.x[det]),
            float(fr.y[det]),
            lane_ids[lane] if lane >= 0 else None,
            details,
        )

    return make


def _wrong_way_maker(
    make: Callable[[int, int, float, float, float], Event],
    feat: Features,
    pred: np.ndarray,
    name_of: Callable[[np.ndarray], np.ndarray],
    lanes: LaneMap,
    cfg: Config,
) -> Callable[[int, int, float, float, float], Event]:
    """``make`` for wrong-way events, with ``details["continues"]`` where one continues a lost
    wrong-way driver (:mod:`roadwatch.pipeline.wrongway`; ``pred``: the rows of wrong-way
    events)."""
    fr = feat.frames
    rows = np.flatnonzero(pred)
    rows = rows[np.argsort(fr.t[rows], kind="stable")]
    names = np.empty(len(fr.t), dtype=object)
    names[rows] = [str(v) for v in name_of(rows)]
    ww = cfg.wrong_way

    def make_ww(first: int, det: int, start: float, detected: float, end: float) -> Event:
        ev = make(first, det, start, detected, end)
        cands, now = batch_candidates(names, fr.t, rows, feat, detected, ww.continue_s)
        name = str(names[det])
        a = predecessor(name, detected, start, fr.x[det], fr.y[det], cands, now, lanes, ww)
        return ev if a is None else ev.with_(details=continued_details(ev.details, a))

    return make_ww


def track_details(kind: str, feat: Features, row: int) -> dict:
    """Details of a per-track event, from its detection row."""
    fr = feat.frames
    out = {"speed_kmh": detail_value(fr.speed[row] * KMH)}
    if kind == "speeding":
        lim = feat.speed_limit_kmh[row]
        out["lane_limit_kmh"] = detail_value(lim)
    return out


def jam_groups(feat: Features, fi: np.ndarray) -> tuple[np.ndarray, ...]:
    """Per (frame, carriageway) with counted vehicles: road, frame index, count, mean speed,
    mean x, mean y and the first row — sorted by (road, frame)."""
    fr = feat.frames
    counted = feat.is_vehicle & feat.on_road_lane & np.isfinite(fr.speed)
    rows = np.flatnonzero(counted)
    rkey = feat.road[rows].astype(np.int64) * (int(fi.max()) + 1 if len(fi) else 1) + fi[rows]
    uk, first, inv = np.unique(rkey, return_index=True, return_inverse=True)
    inv = inv.reshape(-1)
    cnt = np.bincount(inv, minlength=len(uk))
    sx = np.bincount(inv, weights=fr.x[rows], minlength=len(uk))
    sy = np.bincount(inv, weights=fr.y[rows], minlength=len(uk))
    grow = rows[first]
    return (
        feat.road[grow],
        fi[grow],
        cnt,
        feat.road_speed[grow],
        sx / cnt,
        sy / cnt,
        grow,
        rows,
        inv,
    )


def _jam_events(
    rule: RunRule,
    feat: Features,
    fi: np.ndarray,
    name_of: Callable[[np.ndarray], np.ndarray],
    cfg: Config,
    queued: np.ndarray,
) -> list[Event]:
    """One event per held run of a carriageway's jam samples, placed at its detection, with the
    details current at its end (:mod:`roadwatch.pipeline.jams`)."""
    road, _, cnt, mean_v, mx, my, grow, rows, inv = jam_groups(feat, fi)
    if not len(road):
        return []
    t = feat.frames.t[grow]
    n_queued = np.bincount(inv, weights=queued[rows], minlength=len(road))
    pred = tr_rules.traffic_jam(cnt, mean_v, n_queued, cfg.traffic_jam)
    rn = runs(road, t, pred, cfg.kinematics.max_gap_s, cfg.traffic_jam.tolerance_s)
    held = pred & (t - rn.start >= rule.min_s)  # in a run: every true sample from its detection
    hr = np.flatnonzero(held)
    if not len(hr):
        return []
    n_runs = int(rn.run.max()) + 1
    last = np.full(n_runs, -1, dtype=np.int64)
    np.maximum.at(last, rn.run[hr], hr)  # each run's last true sample
    last_q = np.full(n_runs, -1, dtype=np.int64)
    hq = hr[n_queued[hr] > 0]
    np.maximum.at(last_q, rn.run[hq], hq)  # ... and its last one with a vehicle waiting
    by_group = np.argsort(inv, kind="stable")
    offsets = np.searchsorted(inv[by_group], np.arange(len(road) + 1))

    def members(g: int) -> np.ndarray:
        return rows[by_group[offsets[g] : offsets[g + 1]]]

    def details(g: int) -> dict:
        return jam_details(feat, members(g), queued, mean_v[g], int(road[g]))

    runs_h, first_pos = np.unique(rn.run[hr], return_index=True)
    out = []
    for r, d in zip(runs_h.tolist(), hr[first_pos].tolist(), strict=True):
        e, q = int(last[r]), int(last_q[r])
        queue = details(q) if q >= 0 else details(d)
        out.append(
            run_event(
                rule,
                [str(n) for n in name_of(members(d))],
                float(rn.start[d]),
                float(t[d]),
                float(t[e]),
                float(mx[d]),
                float(my[d]),
                None,
                current(queue, details(e)),
            )
        )
    return out


def segment_age(t: np.ndarray, segment_start: np.ndarray) -> np.ndarray:
    """Per row (sorted by track, time): s since its track segment began (frame times ``t``)."""
    idx = np.arange(len(t))
    return t - t[np.maximum.accumulate(np.where(segment_start, idx, 0))]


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


def _pair_events(
    rec: Recording,
    feat: Features,
    fi: np.ndarray,
    name_of: Callable[[np.ndarray], np.ndarray],
    lanes: LaneMap,
    cfg: Config,
    end_time: float,
) -> tuple[list[Event], list[tuple[float, frozenset[str], tuple]], list]:
    t = feat.frames.t
    a = cfg.accident
    speed = feat.frames.speed
    lf_t, lf_v = last_fast(rec.track, t, speed, speed * KMH >= a.abrupt_from_kmh)
    age = segment_age(t, feat.frames.segment_start)
    acc_hits = engine.accident_hits(feat, lf_t, lf_v, cfg, age)
    nm_hits = engine.near_miss_hits(feat, cfg)
    evr = engine.evidence_rows(feat, cfg, age)
    n_frames = len(rec.frame_ids)
    frame_times = rec.frame_times

    def by_frame(f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Order of items by frame index ``f`` and the offsets of each frame."""
        order = np.argsort(f, kind="stable")
        return order, np.searchsorted(f[order], np.arange(n_frames + 1))

    acc_order, acc_off = by_frame(fi[acc_hits.a])
    nm_order, nm_off = by_frame(fi[nm_hits.a])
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
    hit_frames = np.unique(np.concatenate([fi[acc_hits.a], fi[nm_hits.a]]))

    acc = PairAssembler(engine.accident_rules(cfg), record_active=True)
    nm = PairAssembler(engine.near_miss_rules(cfg))
    if not len(hit_frames):
        return [], [], []
    k = int(hit_frames[0])
    while k < n_frames:
        tk = float(frame_times[k])
        ah = acc_hits.take(acc_order[acc_off[k] : acc_off[k + 1]])
        hits = engine.make_hits(
            ah, engine.ACCIDENT_KINDS, engine.ACCIDENT_CONFIRMS, feat, name_of, lanes
        )
        acc.step(
            tk,
            hits,
            lambda k=k: engine.frame_evidence(
                feat, *(g[o[k] : o[k + 1]] for g, o in groups), name_of
            ),
        )
        nh = nm_hits.take(nm_order[nm_off[k] : nm_off[k + 1]])
        nm.step(
            tk,
            engine.make_hits(nh, (engine.NEAR_MISS_KIND,), (False,), feat, name_of, lanes),
            None,
            acc.active_tracks(),
        )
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
