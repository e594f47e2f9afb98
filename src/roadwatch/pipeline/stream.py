"""The live driver: one frame at a time, bounded memory, bounded delay.

Each pushed frame goes through the same kinematics window, features, predicates, runs and pair
assembly as the batch driver, with O(1) state per live track (a slot): its last
``max_samples`` samples, the state of each run, the last time it moved fast. A track unseen for
longer than :attr:`Config.max_lookback_s` is forgotten (its slot reused), so memory depends on
the number of live tracks, not on the length of the stream. No decision waits for a track to
end: every event is raised at the frame where its condition (with its bounded hold or horizon)
is met.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from typing import Any

import numpy as np

from roadwatch.classes import DEFAULT_SIZE_TABLE, class_codes
from roadwatch.config import Config, load_config
from roadwatch.errors import InputError
from roadwatch.events import Event
from roadwatch.pipeline import engine
from roadwatch.pipeline.batch import after_accident, scene_mask, track_details
from roadwatch.pipeline.blocked import BlockedState
from roadwatch.pipeline.causes import event_key, link_causes
from roadwatch.pipeline.events import (
    Evidence,
    PairAssembler,
    RunEventTracker,
    run_event,
    sort_events,
)
from roadwatch.pipeline.jams import UPDATE_KEY, current, jam_details, update_due
from roadwatch.pipeline.stitch import (
    STOP_TYPES,
    assign_stitches,
    merge_continued,
    stop_event_ids,
    stop_gap_s,
    stop_state,
)
from roadwatch.pipeline.wrongway import LiveDrivers, continued_details, last_samples, predecessor
from roadwatch.recording import Recording
from roadwatch.road.kinematics import KinematicsState
from roadwatch.road.lanes import LaneMap
from roadwatch.rules import standing as st_rules
from roadwatch.rules import traffic as tr_rules
from roadwatch.rules.features import Features, Frames, compute_features
from roadwatch.rules.temporal import RunState

KMH = 3.6
#: Initial number of track slots (grows by doubling).
INITIAL_SLOTS = 64
NO_ROWS = np.empty(0, dtype=np.int64)


class StreamDetector:
    """Live detector: :meth:`push` one frame at a time, then :meth:`finish`.

    ``push`` returns the updates of that frame: events raised (``status`` ``candidate``, or
    ``confirmed`` when confirmed at once), confirmed, withdrawn, or ended (final ``end_time``).
    ``finish`` closes everything and returns all events of the stream in their final form —
    the same list :func:`roadwatch.pipeline.batch.detect_batch` gives for the recording.
    """

    def __init__(self, lanes: LaneMap, config: Config | None = None) -> None:
        self.lanes = lanes
        self.cfg = cfg = config if config is not None else load_config()
        self.retention_s = cfg.max_lookback_s
        self._slot_of: dict[str, int] = {}
        self._names: list[str | None] = []
        self._free: list[int] = []
        cap = INITIAL_SLOTS
        self._last_seen = np.full(cap, -np.inf)
        self._kin = KinematicsState(cfg.kinematics, cap)
        gap = cfg.kinematics.max_gap_s
        # the runs of standing (column 0) and of the raw wrong-way condition (column 1)
        tol_sw = np.array([cfg.standing.tolerance_s, cfg.wrong_way.tolerance_s])
        self._stand_ww = RunState(cap, np.array([stop_gap_s(cfg), gap]), tol_sw, n_rules=2)
        self._rules = engine.track_rules(cfg)
        self._kinds = [tr.rule.type for tr in self._rules]
        self._is_breakdown = np.array([k == "breakdown" for k in self._kinds])[None, :]
        self._is_wrong_way = np.array([k == "wrong_way" for k in self._kinds])[None, :]
        tol = np.array([tr.tolerance_s for tr in self._rules], dtype=np.float64)
        gaps = np.array([tr.gap_s for tr in self._rules], dtype=np.float64)
        self._runs = RunState(cap, gaps, tol, n_rules=len(self._rules))
        self._tracker = RunEventTracker([tr.rule for tr in self._rules], cap)
        sv = [k for k, kind in enumerate(self._kinds) if kind == "standing_vehicle"]
        self._sv_rule = sv[0] if sv else None
        #: per track, its latest breakdown event and whether it is still open (live causes)
        self._bd_live: dict[str, tuple[Event, bool]] = {}
        self._last_fast = np.full(cap, -np.inf)
        self._last_fast_v = np.full(cap, np.nan)
        self._seg_t = np.full(cap, -np.inf)  # when the track's kinematic segment began (s)
        self._latch = np.zeros(cap, dtype=bool)  # breakdown condition met in this stop
        self._stopped = np.zeros(cap, dtype=bool)  # in the stopped state (hysteresis) ...
        self._stopped_t = np.full(cap, -np.inf)  # ... as of this sample time (s)
        # stitching (pipeline.stitch): each slot's last sample with a known speed, and the track
        # whose stop the slot's current standing run continues
        self._stop = stop_state(cap)
        self._blocked = BlockedState(cfg.standing, len(lanes.lane_ids), cap)
        self._link: list[str | None] = [None] * cap
        self._ww_latch = np.zeros(cap, dtype=bool)  # caught driving the wrong way
        self._ww_from = np.full((cap, 2), np.nan)  # where its wrong-way run began (m)
        self._ww_drivers = LiveDrivers(cfg.wrong_way)  # recent wrong-way drivers (continuation)
        n_roads = len(lanes.road_names)
        self._jam_rule = engine.jam_rule(cfg)
        self._jam_run = RunState(n_roads, gap, cfg.traffic_jam.tolerance_s)
        self._jam_tracker = (
            RunEventTracker([self._jam_rule], n_roads) if self._jam_rule is not None else None
        )
        # per road with an open jam: its details now, the last sent (time s, details), and the
        # unchanging head and place of its event
        self._jam_now: dict[int, dict] = {}
        self._jam_sent: dict[int, tuple[float, dict]] = {}
        self._jam_head: dict[int, tuple[tuple, tuple]] = {}
        self._acc = PairAssembler(engine.accident_rules(cfg))
        self._after_s = cfg.breakdown.after_accident_s
        self._nm = PairAssembler(engine.near_miss_rules(cfg))
        self._closed: list[Event] = []
        self._last_t = -np.inf
        self._last_prune = -np.inf
        self._finished = False

    # -------------------------------------------------------------------- slots
    @property
    def n_live_tracks(self) -> int:
        """Tracks currently held in memory."""
        return len(self._slot_of)

    def _grow(self) -> None:
        cap = 2 * len(self._last_seen)
        extra = cap - len(self._last_seen)
        self._last_seen = np.concatenate([self._last_seen, np.full(extra, -np.inf)])
        self._last_fast = np.concatenate([self._last_fast, np.full(extra, -np.inf)])
        self._last_fast_v = np.concatenate([self._last_fast_v, np.full(extra, np.nan)])
        self._seg_t = np.concatenate([self._seg_t, np.full(extra, -np.inf)])
        self._latch = np.concatenate([self._latch, np.zeros(extra, dtype=bool)])
        self._stopped = np.concatenate([self._stopped, np.zeros(extra, dtype=bool)])
        self._stopped_t = np.concatenate([self._stopped_t, np.full(extra, -np.inf)])
        self._stop = np.concatenate([self._stop, stop_state(extra)])
        self._blocked.grow(cap)
        self._link.extend([None] * extra)
        self._ww_latch = np.concatenate([self._ww_latch, np.zeros(extra, dtype=bool)])
        self._ww_from = np.vstack([self._ww_from, np.full((extra, 2), np.nan)])
        self._kin.grow(cap)
        self._stand_ww.grow(cap)
        self._runs.grow(cap)
        self._tracker.grow(cap)

    def _slots(self, ids: Sequence[str]) -> np.ndarray:
        slot_of = self._slot_of
        out = np.empty(len(ids), dtype=np.int64)
        fresh = []
        for k, name in enumerate(ids):
            s = slot_of.get(name)
            if s is None:
                if not self._free:
                    old = len(self._last_seen)
                    self._grow()
                    self._free.extend(range(len(self._last_seen) - 1, old - 1, -1))
                    self._names.extend([None] * (len(self._last_seen) - len(self._names)))
                s = self._free.pop()
                slot_of[name] = s
                self._names[s] = name
                fresh.append(s)
            out[k] = s
        if fresh:
            self._reset(np.array(fresh, dtype=np.int64))
        return out

    def _reset(self, slots: np.ndarray) -> None:
        self._kin.reset(slots)
        self._stand_ww.reset(slots)
        self._runs.reset(slots)
        self._last_fast[slots] = -np.inf
        self._last_fast_v[slots] = np.nan
        self._seg_t[slots] = -np.inf
        self._latch[slots] = False
        self._stopped[slots] = False
        self._stopped_t[slots] = -np.inf
        self._ww_latch[slots] = False
        self._ww_from[slots] = np.nan
        self._stop[slots] = stop_state(1)
        self._blocked.reset(slots)
        for s in slots.tolist():
            self._link[s] = None

    def _prune(self, t: float) -> list[Event]:
        """Forget tracks unseen for longer than the retention; close their open events."""
        stale = np.flatnonzero(
            (t - self._last_seen > self.retention_s) & np.isfinite(self._last_seen)
        )
        if not len(stale):
            return []
        out = self._tracker.close(stale)
        self._closed += out
        for s in stale.tolist():
            name = self._names[s]
            if name is not None:
                del self._slot_of[name]
                self._bd_live.pop(name, None)
                self._names[s] = None
            self._free.append(s)
        self._last_seen[stale] = -np.inf
        self._reset(stale)
        return out

    # -------------------------------------------------------------------- push
    def push(
        self,
        frame_time: float,
        track_id: Sequence[Any] | np.ndarray,
        x: np.ndarray,
        y: np.ndarray,
        *,
        cls: np.ndarray | Sequence[str] | None = None,
        timestamp: np.ndarray | None = None,
        yaw: np.ndarray | None = None,
        length: np.ndarray | None = None,
        width: np.ndarray | None = None,
        vx: np.ndarray | None = None,
        vy: np.ndarray | None = None,
        score: np.ndarray | None = None,
    ) -> list[Event]:
        """Feed one frame: the detections seen at ``frame_time`` (s, strictly increasing).

        ``track_id`` one id per detection (distinct); ``x, y`` m in the map frame; optional per
        detection: ``cls`` (class names or :data:`~roadwatch.classes.CLASS_NAMES` codes, default
        CAR), ``timestamp`` (s, default ``frame_time``), ``yaw`` rad, ``length``/``width`` m
        (default: class sizes), ``vx, vy`` m/s (NaN: estimate), ``score`` 0..1 (detections
        below ``input.min_score`` are ignored; NaN: always used). Returns this frame's updates.
        """
        if self._finished:
            raise RuntimeError("push() after finish()")
        t = float(frame_time)
        if not np.isfinite(t) or t <= self._last_t:
            raise InputError(
                f"frame time {frame_time!r} is not after the previous {self._last_t!r}",
                field="timestamp",
            )
        self._last_t = t
        if score is not None:
            keep = ~(np.asarray(score, dtype=np.float64) < self.cfg.input.min_score)
            if not keep.all():
                sel = np.flatnonzero(keep)
                pick = lambda v: None if v is None else np.asarray(v)[sel]  # noqa: E731
                track_id, x, y = pick(track_id), pick(x), pick(y)
                cls, timestamp, yaw = pick(cls), pick(timestamp), pick(yaw)
                length, width, vx, vy = pick(length), pick(width), pick(vx), pick(vy)
        if isinstance(track_id, np.ndarray) and track_id.dtype.kind == "U":
            ids = track_id.tolist()  # str already (a faster path than str() of each)
        else:
            ids = [str(v) for v in track_id]
        n = len(ids)
        updates: list[Event] = []
        if t - self._last_prune >= self.retention_s:
            updates += self._prune(t)
            self._last_prune = t
        if n == 0:  # nothing seen: like a frame absent from the recording, it decides nothing
            return updates
        if len(set(ids)) != n:
            raise InputError(f"a track id appears twice in the frame at {t}", field="track_id")
        xs = np.ascontiguousarray(x, dtype=np.float64)
        ys = np.ascontiguousarray(y, dtype=np.float64)
        if cls is None:
            codes = np.zeros(n, dtype=np.int8)
        else:
            arr = np.asarray(cls)
            codes = arr.astype(np.int8) if arr.dtype.kind in "iu" else class_codes(arr)
        ts = np.full(n, t) if timestamp is None else np.asarray(timestamp, dtype=np.float64)

        def col(v: np.ndarray | None) -> np.ndarray:
            return np.ascontiguousarray(v, dtype=np.float64)

        length_ = DEFAULT_SIZE_TABLE[codes, 0] if length is None else col(length)
        width_ = DEFAULT_SIZE_TABLE[codes, 1] if width is None else col(width)
        yaw_ = np.full(n, np.nan) if yaw is None else col(yaw)
        slots = self._slots(ids)
        self._last_seen[slots] = t
        kin = self._kin.update(slots, ts, xs, ys, vx, vy)
        fr = Frames(
            fkey=np.zeros(n, dtype=np.int64),
            t=np.full(n, t),
            cls=codes,
            x=kin.x,
            y=kin.y,
            yaw=yaw_,
            length=length_,
            width=width_,
            vx=kin.vx,
            vy=kin.vy,
            speed=kin.speed,
            accel=kin.accel,
            segment_start=kin.segment_start,
        )
        feat = compute_features(fr, self.lanes, self.cfg)
        names = np.asarray(ids, dtype=object)

        def name_of(rows: np.ndarray) -> np.ndarray:
            return names[rows]

        updates += self._step_pairs(t, feat, slots, name_of)
        active = self._acc.active_tracks()
        if active:
            member, in_acc = scene_mask(
                names,
                feat.frames.x,
                feat.frames.y,
                frozenset(active),
                self._acc.active_places(),
                self.cfg.accident.scene_radius_m,
            )
        else:
            member = in_acc = np.zeros(n, dtype=bool)
        sites = [(x, y, end) for x, y, end in self._acc.sites if t - end <= self._after_s]
        after = after_accident(feat.frames.t, feat.frames.x, feat.frames.y, sites, self.cfg)
        track_updates, queued = self._step_tracks(t, slots, feat, name_of, in_acc, member, after)
        updates += track_updates
        updates += self._step_jam(t, feat, name_of, queued)
        return updates

    # -------------------------------------------------------------------- stages
    def _step_tracks(
        self,
        t: float,
        slots: np.ndarray,
        feat: Features,
        name_of: Callable,
        in_accident: np.ndarray,
        member: np.ndarray,
        after: np.ndarray,
    ) -> tuple[list[Event], np.ndarray]:
        """This frame's per-track updates and which rows are queued (``after``: the rows at the
        scene of an accident that has ended, see :func:`~roadwatch.pipeline.batch.after_accident`)."""
        cfg = self.cfg
        # the stopped state with hysteresis (as st_rules.stopped_state), forgotten over a gap
        lo, hi = st_rules.speed_bands(feat.frames.speed, cfg.standing)
        kept = self._stopped[slots] & (t - self._stopped_t[slots] <= stop_gap_s(cfg))
        stopped = lo | (kept & ~hi)
        self._stopped[slots] = stopped
        self._stopped_t[slots] = t
        stand = st_rules.standing(feat, stopped)
        raw_ww = tr_rules.wrong_way(feat, cfg.wrong_way)
        sw_start, sw_new = self._stand_ww.update(slots, t, np.array([stand, raw_ww]).T)
        stand_start, stand_new = sw_start[:, 0], sw_new[:, 0]
        stop = self._stop
        if stand_new.any():
            stop["expl"][slots[stand_new]] = -np.inf  # a new stop: nothing explained it yet
            self._stitch(t, slots, feat, stand_new, stand_start, name_of)
        in_accident = in_accident | (stop["wreck"][slots] & stand)
        participant = member | (stop["part_run"][slots] & stand)
        explained = st_rules.explained(stand, feat, cfg.standing)
        explained |= self._blocked.step(t, slots, feat, stand)
        stop["expl"][slots[explained]] = t
        last_expl = stop["expl"][slots]
        fr = feat.frames
        known = np.isfinite(fr.speed)  # samples that tell standing from moving
        ks = slots[known]
        stop["t"][ks], stop["stand"][ks], stop["start"][ks] = t, stand[known], stand_start[known]
        stop["x"][ks], stop["y"][ks], stop["acc"][ks] = fr.x[known], fr.y[known], in_accident[known]
        stop["part"][ks] = participant[known]
        stop["claimed"][ks] = False
        cond = engine.standing_conditions(feat, cfg, stand, stand_start, last_expl)
        if not self._rules:
            return [], cond[2]
        # the breakdown condition met in this standing run, kept through its tolerated gaps
        met = (self._latch[slots] & ~stand_new) | cond[1]
        self._latch[slots] = met
        latch = stand & met & ~after
        preds = engine.track_predicates(
            feat, cfg, stand, cond[0], latch, in_accident, participant & stand
        )
        if "wrong_way" in preds:
            raw = preds["wrong_way"]
            ww_new = sw_new[:, 1]
            self._ww_from[slots[ww_new]] = np.column_stack([fr.x[ww_new], fr.y[ww_new]])
            x0, y0 = self._ww_from[slots, 0], self._ww_from[slots, 1]
            far = tr_rules.far_enough(fr.x, fr.y, x0, y0, cfg.wrong_way)
            held = raw & (t - sw_start[:, 1] >= cfg.wrong_way.min_s) & far
            ww = (self._ww_latch[slots] & ~feat.frames.segment_start) | held
            self._ww_latch[slots] = ww
            preds["wrong_way"] = engine.wrong_way_latched(feat, held, ww)
            # a wrong-way driver's stop is its own incident's, not a breakdown (over stitches)
            ww_stop = stand & (ww | stop["ww_run"][slots])
            stop["ww_run"][slots] |= ww_stop  # latched over the standing run
            stop["ww"][ks] = ww_stop[known]
            if "breakdown" in preds:
                preds["breakdown"] = preds["breakdown"] & ~ww_stop
        pred = np.array([preds[k] for k in self._kinds]).T  # (rows, rules)
        start, new = self._runs.update(slots, t, pred)
        origin = np.where(self._is_breakdown, stand_start[:, None], t)
        origin = np.where(self._is_wrong_way, sw_start[:, 1:2], origin)
        lane_ids = self.lanes.lane_ids
        rules = self._tracker.rules
        ww_rows = np.flatnonzero(preds["wrong_way"]) if "wrong_way" in preds else NO_ROWS
        ww_names = [str(v) for v in name_of(ww_rows)]

        def opener(r: int, row: int, st: float, det: float) -> tuple[Event, Callable]:
            rule = rules[r]
            lane = int(feat.lane[row])
            name = str(name_of(np.array([row]))[0])
            tracks, details = stop_event_ids(
                name,
                self._link[int(slots[row])] if rule.type in STOP_TYPES else None,
                track_details(rule.type, feat, row),
                stand_start[row],
            )
            if rule.type == "wrong_way":  # the continuation of a lost wrong-way driver?
                a = predecessor(
                    name, det, st, fr.x[row], fr.y[row], self._ww_drivers.last.items(),
                    set(ww_names), self.lanes, cfg.wrong_way,
                )  # fmt: skip
                details = continued_details(details, a)
            head = (rule, tracks, st, det)
            rest = (
                float(fr.x[row]),
                float(fr.y[row]),
                lane_ids[lane] if lane >= 0 else None,
                details,
            )
            return run_event(*head, det, *rest), lambda end: run_event(*head, end, *rest)

        closed, opened = self._tracker.update(slots, t, pred, start, new, origin, opener)
        if len(ww_rows) or self._ww_drivers.last:
            self._ww_drivers.update(t, ww_names, last_samples(feat, ww_rows))
        self._closed += closed
        return self._live_causes(t, closed, opened), cond[2]

    def _live_causes(self, t: float, closed: list[Event], opened: list[Event]) -> list[Event]:
        """This frame's per-track updates with the cause of each standing vehicle as now known
        (as :func:`~roadwatch.pipeline.causes.link_causes` writes it into the final events), and
        an update of an open standing vehicle whose stop has just become a breakdown."""
        if self._sv_rule is None:
            return closed + opened
        for events, is_open in ((closed, False), (opened, True)):
            for ev in events:
                if ev.type == "breakdown":
                    for tr in ev.track_ids:
                        self._bd_live[tr] = (ev, is_open)
        out = [self._with_cause(ev, t) if ev.type == "standing_vehicle" else ev
               for ev in (*closed, *opened)]  # fmt: skip
        fresh = {tr for ev in opened if ev.type == "standing_vehicle" for tr in ev.track_ids}
        for ev in opened:
            if ev.type != "breakdown" or fresh & set(ev.track_ids):
                continue
            for tr in ev.track_ids:
                s = self._slot_of.get(tr)
                if s is not None and self._tracker.open[s, self._sv_rule]:
                    sv = self._tracker.finishers[(self._sv_rule, s)](t)
                    up = self._with_cause(sv, t)
                    out.append(up.with_(details={**up.details, UPDATE_KEY: True}))
                    break
        return out

    def _with_cause(self, ev: Event, t: float) -> Event:
        """A standing vehicle with its cause as known at ``t``: one of the accidents (open or
        ended, not withdrawn) sharing a track, else a breakdown of a shared track that overlaps
        it in time, else ``unknown``."""
        tracks = set(ev.track_ids)
        accs = [
            self._acc.to_event(inc)
            for inc in (*self._acc.open, *self._acc.done)
            if inc.status != "withdrawn" and inc.tracks & tracks
        ]
        linked = min(accs, key=lambda c: (c.start_time, c.track_ids)) if accs else None
        cause = "accident" if linked is not None else "unknown"
        if linked is None:
            bds = []
            for tr in ev.track_ids:
                bd, is_open = self._bd_live.get(tr, (None, False))
                end = t if is_open else (bd.end_time if bd is not None else -np.inf)
                if bd is not None and bd.start_time <= ev.end_time and ev.start_time <= end:
                    bds.append(bd)
            if bds:
                linked = min(bds, key=lambda c: (c.start_time, c.track_ids))
                cause = "breakdown"
        details = {**ev.details, "cause": cause}
        if linked is not None:
            details["cause_event"] = event_key(linked)
        return ev.with_(details=details)

    def _stitch(
        self,
        t: float,
        slots: np.ndarray,
        feat: Features,
        stand_new: np.ndarray,
        stand_start: np.ndarray,
        name_of: Callable,
    ) -> None:
        """Continue lost stops in the standing runs that start now (updates ``stand_start``, the
        run state, the links and the wreck flags in place); see :mod:`roadwatch.pipeline.stitch`."""
        q = np.flatnonzero(stand_new)
        for s in slots[q].tolist():
            self._link[s] = None
        stop = self._stop
        stop["wreck"][slots[q]] = False
        stop["part_run"][slots[q]] = False
        stop["ww_run"][slots[q]] = False
        cfg = self.cfg.standing
        if cfg.stitch_radius_m <= 0:
            return
        lost = (t - stop["t"] <= cfg.stitch_gap_s) & stop["stand"] & ~stop["claimed"]
        lost[slots] = False  # seen in this frame: not lost
        c = np.flatnonzero(lost)
        if not len(c):
            return
        fr = feat.frames
        pairs = assign_stitches(
            [str(v) for v in name_of(q)],
            np.column_stack([fr.x[q], fr.y[q]]),
            [str(self._names[s]) for s in c.tolist()],
            np.column_stack([stop["x"][c], stop["y"][c]]),
            cfg.stitch_radius_m,
        )
        for i, j in pairs:
            b, a = int(slots[q[i]]), int(c[j])
            stop["claimed"][a] = True
            stand_start[q[i]] = stop["start"][a]
            self._stand_ww.state[b, RunState.START, 0] = stop["start"][a]
            self._link[b] = self._names[a]
            stop["wreck"][b] = stop["acc"][a]
            stop["part_run"][b] = stop["part"][a]
            stop["ww_run"][b] = stop["ww"][a]
            stop["expl"][b] = stop["expl"][a]

    def _step_jam(
        self, t: float, feat: Features, name_of: Callable, queued: np.ndarray
    ) -> list[Event]:
        if self._jam_tracker is None:
            return []
        fr = feat.frames
        counted = feat.is_vehicle & feat.on_road_lane & np.isfinite(fr.speed)
        rows = counted.nonzero()[0]
        if not len(rows):
            return []
        road = feat.road[rows]
        n_roads = len(self.lanes.road_names)
        cnt_all = np.bincount(road, minlength=n_roads)
        uroad = cnt_all.nonzero()[0]  # the roads present, ascending
        first_all = np.empty(n_roads, dtype=np.int64)
        first_all[road[::-1]] = np.arange(len(road) - 1, -1, -1)  # first row of each road
        cnt = cnt_all[uroad]
        mean_v = feat.road_speed[rows[first_all[uroad]]]
        n_queued = np.bincount(road, weights=queued[rows], minlength=n_roads)[uroad]
        pred = tr_rules.traffic_jam(cnt, mean_v, n_queued, self.cfg.traffic_jam)
        slots = uroad.astype(np.int64)
        start, new = self._jam_run.update(slots, t, pred[:, None])
        rule = self._jam_rule
        raised: set[int] = set()

        def details(g: int) -> dict:
            members = rows[road == uroad[g]]
            return jam_details(feat, members, queued, mean_v[g], uroad[g])

        def opener(_r: int, g: int, st: float, det: float) -> tuple[Event, Callable]:
            members = rows[road == uroad[g]]
            one = np.zeros(len(members), dtype=np.int64)  # sequential sums, as the batch's
            mx = float(np.bincount(one, weights=fr.x[members])[0] / cnt[g])
            my = float(np.bincount(one, weights=fr.y[members])[0] / cnt[g])
            names = [str(v) for v in name_of(members)]
            r = int(uroad[g])
            now = details(g)
            self._jam_now[r] = now
            self._jam_sent[r] = (det, now)
            raised.add(r)
            head = (rule, names, st, det)
            rest = (mx, my, None)
            self._jam_head[r] = (head, rest)
            return (
                run_event(*head, det, *rest, now),
                lambda end, r=r: run_event(*head, end, *rest, self._jam_now.pop(r)),
            )

        closed, opened = self._jam_tracker.update(
            slots, t, pred[:, None], start, new, np.full((len(slots), 1), t), opener
        )
        self._closed += closed
        live = np.flatnonzero(pred & self._jam_tracker.open[slots, 0])
        updates = []
        for g in live.tolist():
            r = int(uroad[g])
            if r in raised:
                continue
            now = current(self._jam_now[r], details(g))
            self._jam_now[r] = now
            sent_t, sent = self._jam_sent[r]
            if update_due(self.cfg.traffic_jam, t - sent_t, sent, now):
                self._jam_sent[r] = (t, now)
                head, rest = self._jam_head[r]
                updates.append(run_event(*head, t, *rest, {**now, UPDATE_KEY: True}))
        return closed + opened + updates

    def _step_pairs(self, t: float, feat: Features | None, slots: Any, name_of: Any) -> list[Event]:
        cfg = self.cfg
        lanes = self.lanes
        if feat is None:
            acc_hits: list = []
            nm_hits: list = []
            evidence = None
        else:
            fr = feat.frames
            fast = fr.speed * KMH >= cfg.accident.abrupt_from_kmh
            self._last_fast[slots[fast]] = t
            self._last_fast_v[slots[fast]] = fr.speed[fast]
            self._seg_t[slots[fr.segment_start]] = t
            age = t - self._seg_t[slots]
            ah = engine.accident_hits(
                feat, self._last_fast[slots], self._last_fast_v[slots], cfg, age
            )
            acc_hits = engine.make_hits(
                ah, engine.ACCIDENT_KINDS, engine.ACCIDENT_CONFIRMS, feat, name_of, lanes
            )
            nh = engine.near_miss_hits(feat, cfg)
            nm_hits = engine.make_hits(nh, (engine.NEAR_MISS_KIND,), (False,), feat, name_of, lanes)

            def evidence() -> Evidence:
                e = engine.evidence_rows(feat, cfg, age)
                return engine.frame_evidence(
                    feat, e.touching, e.impacts, e.stopped, e.braking, e.young, name_of
                )

        out: list[Event] = []
        if acc_hits or self._acc.busy:
            out += self._acc.step(t, acc_hits, evidence)
        if nm_hits or self._nm.busy:
            out += self._nm.step(t, nm_hits, None, self._acc.active_tracks())
        return out

    # -------------------------------------------------------------------- end
    def finish(self) -> list[Event]:
        """End of input: close all open events; returns every event of the stream (final)."""
        if not self._finished:
            self._finished = True
            for tracker in (self._tracker, self._jam_tracker):
                if tracker is not None:
                    self._closed += tracker.close(np.flatnonzero(tracker.open.any(axis=1)))
            self._acc.finish(self._last_t)
            self._nm.finish(self._last_t)
        final = merge_continued(
            self._closed + self._acc.events() + self._nm.events(),
            self.cfg.breakdown.rejoin_s,
            self.cfg.standing.stitch_radius_m,
        )
        return sort_events(link_causes(final, self.cfg.traffic_jam.cause_radius_m))


def iter_frames(rec: Recording) -> Iterator[tuple[float, dict[str, np.ndarray]]]:
    """``(frame_time, columns)`` of each frame of a recording, as :meth:`StreamDetector.push`
    takes them (rows of a frame in track order)."""
    names = rec.track_names
    given_v = np.isfinite(rec.vx) & np.isfinite(rec.vy)
    has_v = bool(given_v.any())
    has_yaw = bool(np.isfinite(rec.yaw).any())
    has_score = bool(np.isfinite(rec.score).any())
    for _, t, rows in rec.iter_frames():
        cols: dict[str, np.ndarray] = {
            "track_id": names[rec.track[rows]],
            "x": rec.x[rows],
            "y": rec.y[rows],
            "cls": rec.cls[rows],
            "timestamp": rec.timestamp[rows],
            "length": rec.length[rows],
            "width": rec.width[rows],
        }
        if has_yaw:
            cols["yaw"] = rec.yaw[rows]
        if has_v:
            cols["vx"] = rec.vx[rows]
            cols["vy"] = rec.vy[rows]
        if has_score:
            cols["score"] = rec.score[rows]
        yield t, cols


#: Frames between two ``progress`` calls of :func:`run_stream`.
PROGRESS_EVERY = 256


def run_stream(
    rec: Recording,
    lanes: LaneMap,
    config: Config | None = None,
    on_update: Callable[[float, list[Event]], None] | None = None,
    progress: Callable[[float], None] | None = None,
) -> list[Event]:
    """Feed a recording frame by frame into a :class:`StreamDetector`; returns the final events.
    ``on_update(frame_time, updates)`` is called for frames with updates, ``progress(fraction)``
    every :data:`PROGRESS_EVERY` frames."""
    det = StreamDetector(lanes, config)
    n = max(rec.n_frames, 1)
    for k, (t, cols) in enumerate(iter_frames(rec)):
        ids = cols.pop("track_id")
        up = det.push(t, ids, cols.pop("x"), cols.pop("y"), **cols)
        if up and on_update is not None:
            on_update(t, up)
        if progress is not None and k % PROGRESS_EVERY == 0:
            progress(k / n)
    return det.finish()
