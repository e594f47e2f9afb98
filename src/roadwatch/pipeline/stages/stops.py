"""Stops: standing vehicles (in a driving lane, on the shoulder) and breakdowns.

Per track: the stopped state with hysteresis (:func:`roadwatch.rules.standing.stopped_state`),
standing (stopped, not in a queue's crawl), its runs with the stop's gap, a stop continued under a
new id (:mod:`roadwatch.pipeline.stitch`), a stop explained by a queue ahead or a blocked point
(:mod:`roadwatch.pipeline.blocked`), and the conditions of the three stop rules
(:mod:`roadwatch.rules.standing`). The breakdown condition is latched over the standing run (once
met it holds until the vehicle moves), and withheld from a wreck (a vehicle at an accident's
scene, or at one that ended less than ``breakdown.after_accident_s`` ago) and from a wrong-way
driver's stop. The events are raised by :mod:`~roadwatch.pipeline.stages.tracks`; a breakdown
starts when its stop did.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np

from roadwatch.config import Config
from roadwatch.events import Event
from roadwatch.pipeline.blocked import BlockedState, blocked_batch, exits_batch, latest_exits
from roadwatch.pipeline.events import Update
from roadwatch.pipeline.stages import BatchRows, LiveRows, TrackTable
from roadwatch.pipeline.stages.pairs import after_accident
from roadwatch.pipeline.stitch import (
    STOP_STATE,
    assign_stitches,
    stitch_batch,
    stop_gap_s,
    stop_state,
)
from roadwatch.road.lanes import LaneMap
from roadwatch.rules import standing as st_rules
from roadwatch.rules.features import Features
from roadwatch.rules.temporal import RunState, runs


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


def stop_predicates(
    feat: Features,
    cfg: Config,
    stand: np.ndarray,
    standing_lane: np.ndarray,
    breakdown: np.ndarray,
    in_accident: np.ndarray,
    participant: np.ndarray,
) -> dict[str, np.ndarray]:
    """Per-row conditions of the enabled stop rules (``stand``: standing; ``standing_lane``: the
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
    return out


def near_wrecks(
    t: np.ndarray, x: np.ndarray, y: np.ndarray, cand: np.ndarray,
    wrecks: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]], memory_s: float, radius_m: float,
) -> np.ndarray:  # fmt: skip
    """Per row of ``cand`` (time ``t`` s, place ``x, y`` m): within ``radius_m`` of a wreck,
    each wreck being where it was last seen at or before the row, at most ``memory_s`` before
    (``wrecks``: per wreck track its rows' times, in order, and places)."""
    out = np.zeros(len(cand), dtype=bool)
    tc, xc, yc = t[cand], x[cand], y[cand]
    r2 = radius_m * radius_m
    for wt, wx, wy in wrecks:
        k = np.searchsorted(wt, tc, side="right") - 1
        j = np.maximum(k, 0)
        seen = (k >= 0) & (tc - wt[j] <= memory_s)
        out |= seen & ((xc - wx[j]) ** 2 + (yc - wy[j]) ** 2 <= r2)
    return out


def beside_wreck(
    key: np.ndarray, t: np.ndarray, x: np.ndarray, y: np.ndarray, stand: np.ndarray,
    wreck: np.ndarray, cfg: Config,
) -> np.ndarray:  # fmt: skip
    """Batch (rows sorted by track ``key``, time): standing rows, not a wreck, within
    ``breakdown.beside_wreck_m`` of a ``wreck`` (an accident's vehicle standing) where it was
    last seen at most ``kinematics.max_gap_s`` before (a wreck unseen for a frame is still
    there)."""
    out = np.zeros(len(stand), dtype=bool)
    cand = np.flatnonzero(stand & ~wreck)
    radius = cfg.breakdown.beside_wreck_m
    w = np.flatnonzero(wreck)
    if radius <= 0 or not len(w) or not len(cand):
        return out
    bounds = [*np.flatnonzero(np.diff(key[w], prepend=-1)).tolist(), len(w)]
    wrecks = [(t[w[a:b]], x[w[a:b]], y[w[a:b]]) for a, b in itertools.pairwise(bounds)]
    out[cand] = near_wrecks(t, x, y, cand, wrecks, cfg.kinematics.max_gap_s, radius)
    return out


# ------------------------------------------------------------------------------- batch
def batch(rows: BatchRows) -> list[Event]:
    """Sets the stop rules' conditions in ``rows.preds`` (a breakdown's origin: its stop's
    start), ``rows.stand_start``, ``rows.link`` and ``rows.queued``."""
    cfg, feat, key = rows.cfg, rows.feat, rows.rec.track
    fr = feat.frames
    t = fr.t
    stop_gap = stop_gap_s(cfg)
    stopped = st_rules.stopped_state(key, t, fr.speed, cfg.standing, stop_gap)
    stand = st_rules.standing(feat, stopped)
    rn = runs(key, t, stand, stop_gap, cfg.standing.tolerance_s)
    explained = st_rules.explained(stand, feat, cfg.standing)
    exits = exits_batch(feat, key, cfg.standing)
    explained |= blocked_batch(feat, stand, exits, cfg.standing)  # a closed lane ahead
    rows.latest_exit = latest_exits(exits, rows.lanes.road_index)
    last_expl = st_rules.last_true_time(explained, t, rn.new)
    # caught driving the wrong way earlier in the track (a noise jump that restarts its
    # kinematic segment while it stands drops the wrong-way latch, not what its stop is)
    ww = None if rows.ww_latched is None else st_rules.latch(rows.ww_latched, key)
    stand_start, link, in_accident, participant, last_expl, ww_stop = stitch_batch(
        rows.rec, rows.fi, fr.x, fr.y, fr.speed, stand, rn, rows.in_accident, rows.member,
        last_expl, cfg.standing, None if ww is None else st_rules.latch(ww & stand, rn.run),
    )  # fmt: skip
    cond = standing_conditions(feat, cfg, stand, stand_start, last_expl)
    cond[1] &= ~beside_wreck(key, t, fr.x, fr.y, stand, stand & participant, cfg)
    # the standing-vehicle condition is not latched: a vehicle that stops behind it later makes
    # it queued; the breakdown's is, and never for a wrong-way driver's stop or a wreck
    bd = st_rules.latch(cond[1], rn.run) & ~(ww_stop & stand)
    bd &= ~after_accident(t, fr.x, fr.y, rows.sites, cfg)  # the scene of an accident that ended
    rows.preds.update(
        stop_predicates(feat, cfg, stand, cond[0], bd, in_accident, participant & stand)
    )
    rows.origins["breakdown"] = stand_start
    rows.stand_start, rows.link, rows.queued = stand_start, link, cond[2]
    return []


# -------------------------------------------------------------------------------- live
class Live:
    """The live stop stage: per track the stopped state, the standing run, the breakdown latch,
    the stitching record of its last sample (:data:`~roadwatch.pipeline.stitch.STOP_STATE`) and
    the track whose stop it continues (``link``); the blocked points per lane."""

    def __init__(
        self, lanes: LaneMap, cfg: Config, table: TrackTable, slot_names: Sequence[str | None]
    ) -> None:
        self.cfg = cfg
        self.table = table
        self.slot_names = slot_names  # the detector's names per slot (None: free)
        table.add(
            [
                ("latch", "?", False),  # breakdown condition met in this stop
                ("stopped", "?", False),  # in the stopped state (hysteresis) ...
                ("stopped_t", "f8", -np.inf),  # ... as of this sample time (s)
                ("link", "O", None),  # the track whose stop this standing run continues
                ("ww_seen", "?", False),  # caught driving the wrong way earlier in the track
                ("stop", STOP_STATE, stop_state(1)[0]),
            ]
        )
        self.stop_gap = stop_gap_s(cfg)
        self.run = table.member(RunState(table.capacity, self.stop_gap, cfg.standing.tolerance_s))
        self.blocked = table.member(BlockedState(cfg.standing, len(lanes.lane_ids), table.capacity))
        #: wrecks (an accident's vehicles standing) by track: where last seen (t s, x, y m)
        self.wrecks_seen: dict[str, tuple[float, float, float]] = {}
        self.lane_road = np.asarray(lanes.road_index, dtype=np.int64)
        self.n_roads = len(lanes.road_names)

    def step(self, rows: LiveRows) -> list[Update]:
        """As :func:`batch` for this frame's rows."""
        cfg, feat, t, slots = self.cfg, rows.feat, rows.t, rows.slots
        data = self.table.data
        # the stopped state with hysteresis (as st_rules.stopped_state), forgotten over a gap
        lo, hi = st_rules.speed_bands(feat.frames.speed, cfg.standing)
        kept = data["stopped"][slots] & (t - data["stopped_t"][slots] <= self.stop_gap)
        stopped = lo | (kept & ~hi)
        data["stopped"][slots] = stopped
        data["stopped_t"][slots] = t
        stand = st_rules.standing(feat, stopped)
        start, new = self.run.update(slots, t, stand[:, None])
        stand_start, stand_new = start[:, 0], new[:, 0]
        stop = data["stop"]
        if stand_new.any():
            stop["expl"][slots[stand_new]] = -np.inf  # a new stop: nothing explained it yet
            self._stitch(rows, stand_new, stand_start)
        in_accident = rows.in_accident | (stop["wreck"][slots] & stand)
        participant = rows.member | (stop["part_run"][slots] & stand)
        explained = st_rules.explained(stand, feat, cfg.standing)
        explained |= self.blocked.step(t, slots, feat, stand)
        # computed only when a later stage asks (the jam hold)
        rows.latest_exit = lambda road, _t: self.blocked.latest(self.lane_road, self.n_roads)[road]
        stop["expl"][slots[explained]] = t
        last_expl = stop["expl"][slots]
        fr = feat.frames
        known = np.isfinite(fr.speed)  # samples that tell standing from moving
        ks = slots[known]
        stop["t"][ks], stop["stand"][ks], stop["start"][ks] = t, stand[known], stand_start[known]
        stop["x"][ks], stop["y"][ks], stop["acc"][ks] = fr.x[known], fr.y[known], in_accident[known]
        stop["part"][ks] = participant[known]
        stop["claimed"][ks] = False
        cond = standing_conditions(feat, cfg, stand, stand_start, last_expl)
        cond[1] &= ~self._beside_wreck(rows, stand, stand & participant)
        rows.queued = cond[2]
        # the breakdown condition met in this standing run, kept through its tolerated gaps
        met = (data["latch"][slots] & ~stand_new) | cond[1]
        data["latch"][slots] = met
        latch = stand & met & ~rows.after
        preds = stop_predicates(feat, cfg, stand, cond[0], latch, in_accident, participant & stand)
        if rows.ww_latched is not None:
            # a wrong-way driver's stop is its own incident's, not a breakdown (over stitches)
            data["ww_seen"][slots] |= rows.ww_latched
            ww_stop = stand & (data["ww_seen"][slots] | stop["ww_run"][slots])
            stop["ww_run"][slots] |= ww_stop  # latched over the standing run
            stop["ww"][ks] = ww_stop[known]
            if "breakdown" in preds:
                preds["breakdown"] = preds["breakdown"] & ~ww_stop
        rows.preds.update(preds)
        rows.origins["breakdown"] = stand_start
        rows.stand_start = stand_start
        return []

    def _beside_wreck(self, rows: LiveRows, stand: np.ndarray, wreck: np.ndarray) -> np.ndarray:
        """As :func:`beside_wreck` for this frame: the wrecks where they were last seen (kept
        ``kinematics.max_gap_s``)."""
        cfg, t = self.cfg, rows.t
        fr = rows.feat.frames
        seen = self.wrecks_seen
        for k in np.flatnonzero(wreck).tolist():
            seen[str(rows.names[k])] = (t, float(fr.x[k]), float(fr.y[k]))
        for name in [n for n, v in seen.items() if t - v[0] > cfg.kinematics.max_gap_s]:
            del seen[name]
        out = np.zeros(len(stand), dtype=bool)
        cand = np.flatnonzero(stand & ~wreck)
        if cfg.breakdown.beside_wreck_m <= 0 or not seen or not len(cand):
            return out
        wrecks = [(np.array([wt]), np.array([wx]), np.array([wy])) for wt, wx, wy in seen.values()]
        tt = np.full(len(stand), t)
        out[cand] = near_wrecks(
            tt, fr.x, fr.y, cand, wrecks, cfg.kinematics.max_gap_s, cfg.breakdown.beside_wreck_m
        )
        return out

    def _stitch(self, rows: LiveRows, stand_new: np.ndarray, stand_start: np.ndarray) -> None:
        """Continue lost stops in the standing runs that start now (updates ``stand_start``, the
        run state, the links and the wreck flags in place); see :mod:`roadwatch.pipeline.stitch`."""
        t, slots = rows.t, rows.slots
        data = self.table.data
        q = np.flatnonzero(stand_new)
        data["link"][slots[q]] = None
        stop = data["stop"]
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
        fr = rows.feat.frames
        pairs = assign_stitches(
            [str(v) for v in rows.name_of(q)],
            np.column_stack([fr.x[q], fr.y[q]]),
            [str(self.slot_names[s]) for s in c.tolist()],
            np.column_stack([stop["x"][c], stop["y"][c]]),
            cfg.stitch_radius_m,
        )
        for i, j in pairs:
            b, a = int(slots[q[i]]), int(c[j])
            stop["claimed"][a] = True
            stand_start[q[i]] = stop["start"][a]
            self.run.state[b, RunState.START, 0] = stop["start"][a]
            data["link"][b] = self.slot_names[a]
            stop["wreck"][b] = stop["acc"][a]
            stop["part_run"][b] = stop["part"][a]
            stop["ww_run"][b] = stop["ww"][a]
            stop["expl"][b] = stop["expl"][a]
