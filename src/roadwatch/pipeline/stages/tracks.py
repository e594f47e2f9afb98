"""The events of the per-track rules: standing vehicle, on the shoulder, breakdown (the stops),
speeding, wrong way and pedestrian on the road.

Each rule's per-row condition comes from its family's stage (``rows.preds``); here, per track,
its runs (:func:`roadwatch.rules.temporal.runs`, tolerating lapses of ``tolerance_s`` and
breaking at a gap of ``gap_s`` without samples), the hold (``min_s`` since the run began) and one
event per held run (:mod:`roadwatch.pipeline.events`): raised at the first held sample, ended at
the run's last true sample. A stop event names the track whose stop it continues
(:func:`~roadwatch.pipeline.stitch.stop_event_ids`); a wrong-way event the driver it continues
(:mod:`~roadwatch.pipeline.stages.wrong_way`). Live, a standing vehicle's cause is told as it
becomes known (:class:`~roadwatch.pipeline.causes.LiveCauses`).
"""

from __future__ import annotations

from collections.abc import Callable, MutableMapping
from dataclasses import dataclass

import numpy as np

from roadwatch.config import Config
from roadwatch.events import Event
from roadwatch.pipeline.causes import LiveCauses
from roadwatch.pipeline.events import (
    PairAssembler,
    RunEventTracker,
    RunRule,
    Update,
    batch_run_events,
    detail_value,
    run_event,
)
from roadwatch.pipeline.stages import BatchRows, LiveRows, TrackTable
from roadwatch.pipeline.stages import wrong_way as ww_stage
from roadwatch.pipeline.stitch import STOP_TYPES, stop_event_ids, stop_gap_s
from roadwatch.road.lanes import LaneMap
from roadwatch.rules.features import Features
from roadwatch.rules.temporal import RunState, runs

KMH = 3.6  # km/h per m/s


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


def track_details(kind: str, feat: Features, row: int) -> dict:
    """Details of a per-track event, from its detection row."""
    fr = feat.frames
    out = {"speed_kmh": detail_value(fr.speed[row] * KMH)}
    if kind == "speeding":
        out["lane_limit_kmh"] = detail_value(feat.speed_limit_kmh[row])
    return out


# ------------------------------------------------------------------------------- batch
def batch(rows: BatchRows) -> list[Event]:
    """The events of every enabled per-track rule over the recording."""
    key, t = rows.rec.track, rows.feat.frames.t
    events: list[Event] = []
    for tr in track_rules(rows.cfg):
        pred = rows.preds[tr.rule.type]
        rn = runs(key, t, pred, tr.gap_s, tr.tolerance_s)
        make = _maker(tr.rule, rows)
        if tr.rule.type == "wrong_way":
            make = ww_stage.batch_maker(make, rows)
        events += batch_run_events(tr.rule, t, pred, rn, rows.origins.get(tr.rule.type, t), make)
    return events


def _maker(rule: RunRule, rows: BatchRows) -> Callable[[int, int, float, float, float], Event]:
    """The event of a held run, from its first row, detection row, start, detection and end."""
    feat, names, link, stand_start = rows.feat, rows.rec.track_names, rows.link, rows.stand_start
    fr = feat.frames
    lane_ids = rows.lanes.lane_ids
    stop = rule.type in STOP_TYPES

    def make(first: int, det: int, start: float, detected: float, end: float) -> Event:
        lane = int(feat.lane[det])
        pred = str(names[link[det]]) if stop and link[det] >= 0 else None
        tracks, details = stop_event_ids(
            str(rows.name_of(np.array([det]))[0]),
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


# -------------------------------------------------------------------------------- live
class Live:
    """The live events of the per-track rules: per (track, rule) its run and its open event."""

    def __init__(
        self,
        lanes: LaneMap,
        cfg: Config,
        table: TrackTable,
        wrong_way: ww_stage.Live,
        accidents: PairAssembler,
        slot_of: MutableMapping[str, int],
    ) -> None:
        self.lanes = lanes
        self.table = table
        self.wrong_way = wrong_way
        self.rules = track_rules(cfg)
        self.kinds = [tr.rule.type for tr in self.rules]
        self.is_breakdown = np.array([k == "breakdown" for k in self.kinds])[None, :]
        self.is_wrong_way = np.array([k == "wrong_way" for k in self.kinds])[None, :]
        tol = np.array([tr.tolerance_s for tr in self.rules], dtype=np.float64)
        gaps = np.array([tr.gap_s for tr in self.rules], dtype=np.float64)
        self.runs = table.member(RunState(table.capacity, gaps, tol, n_rules=len(self.rules)))
        self.tracker = table.member(RunEventTracker([tr.rule for tr in self.rules], table.capacity))
        sv = [k for k, kind in enumerate(self.kinds) if kind == "standing_vehicle"]
        self.causes = LiveCauses(self.tracker, sv[0] if sv else None, accidents, slot_of)
        #: the final events of the runs that ended
        self.closed: list[Event] = []
        self._held = {
            tr.rule.type: f"its condition held {tr.rule.min_s:g} s" if tr.rule.min_s > 0
            else "its condition met"
            for tr in self.rules
        }  # fmt: skip

    def step(self, rows: LiveRows) -> list[Update]:
        """This frame's raised and ended per-track events (and standing vehicles' causes)."""
        if not self.rules:
            return []
        feat, t, slots = rows.feat, rows.t, rows.slots
        fr = feat.frames
        pred = np.array([rows.preds[k] for k in self.kinds]).T  # (rows, rules)
        start, new = self.runs.update(slots, t, pred)
        origin = np.where(self.is_breakdown, rows.stand_start[:, None], t)
        if "wrong_way" in rows.origins:
            origin = np.where(self.is_wrong_way, rows.origins["wrong_way"][:, None], origin)
        lane_ids = self.lanes.lane_ids
        rules = self.tracker.rules
        link = self.table.data["link"]

        def opener(r: int, row: int, st: float, det: float) -> tuple[Event, Callable]:
            rule = rules[r]
            lane = int(feat.lane[row])
            name = str(rows.names[row])
            tracks, details = stop_event_ids(
                name,
                link[int(slots[row])] if rule.type in STOP_TYPES else None,
                track_details(rule.type, feat, row),
                rows.stand_start[row],
            )
            if rule.type == "wrong_way":  # the continuation of a lost wrong-way driver?
                details = self.wrong_way.continued(name, det, st, fr.x[row], fr.y[row], details)
            head = (rule, tracks, st, det)
            rest = (
                float(fr.x[row]),
                float(fr.y[row]),
                lane_ids[lane] if lane >= 0 else None,
                details,
            )
            return run_event(*head, det, *rest), lambda end: run_event(*head, end, *rest)

        closed, opened = self.tracker.update(slots, t, pred, start, new, origin, opener)
        self.wrong_way.remember(rows)
        self.closed += closed
        return self.causes.updates(
            t,
            [Update("ended", ev, "its condition ended") for ev in closed],
            [Update("raised", ev, self._held[ev.type]) for ev in opened],
        )

    def close(self, slots: np.ndarray) -> list[Update]:
        """Close the open events of ``slots`` (tracks forgotten, or the end of the stream)."""
        out = self.tracker.close(slots)
        self.closed += out
        return [Update("ended", ev, "its track was lost") for ev in out]

    def forget(self, name: str) -> None:
        """A track is forgotten."""
        self.causes.forget(name)

    def finish(self) -> list[Event]:
        """Close every open event; returns all events of the stream (final)."""
        self.close(np.flatnonzero(self.tracker.open.any(axis=1)))
        return self.closed
