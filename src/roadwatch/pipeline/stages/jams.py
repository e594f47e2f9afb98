"""Traffic jams per carriageway, kept current: the jam rule over (frame, carriageway) samples, the
details of a jam while it lasts, and when the live stage sends an update of them.

A carriageway's sample (one frame) counts the vehicles on its driving lanes with a known speed,
their mean speed and how many of them are queued (:mod:`~roadwatch.pipeline.stages.stops`); the
jam condition (:func:`roadwatch.rules.traffic.traffic_jam`) runs per carriageway with the runs and
hold of every run rule, and raises one event per held run, placed at its detection (the mean
position of the counted vehicles).

A jam's details (:func:`jam_details`) are those of one (frame, carriageway) sample: the vehicles
counted on its driving lanes and their mean speed, how many of them are queued
(``vehicles_waiting``) and, where any are, the queue's length along the lane, its tail (the
dangerous end of the queue, where the next crash happens) and its head. Both drivers give a jam's
final event the details **current at its end**: the counts of the run's last true sample, the
queue of its last true sample with a vehicle waiting (a sample whose queue flickered empty keeps
the last queue seen), both taken from the detection on (before it, the detection's own).

Live, the stage sends an **update** of an open jam (an :class:`~roadwatch.pipeline.events.Update`
of kind ``updated``: the same event, same type, tracks, start and detection, its ``end_time``
the sample's time, the details current, the trigger as its reason) when, at least
``update_min_s`` after the last one it sent (or the raise), the number waiting changed by
``update_vehicles`` or more, the tail moved ``update_tail_m`` or more (or appeared or vanished),
or ``update_every_s`` passed and any value changed; each threshold 0 turns its trigger off (see
:class:`~roadwatch.config.TrafficJamConfig`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from roadwatch.config import Config, TrafficJamConfig
from roadwatch.events import Event
from roadwatch.pipeline.events import RunEventTracker, RunRule, Update, detail_value, run_event
from roadwatch.pipeline.stages import BatchRows, LiveRows
from roadwatch.road.lanes import LaneMap
from roadwatch.rules import traffic as tr_rules
from roadwatch.rules.features import Features
from roadwatch.rules.temporal import RunState, runs

KMH = 3.6  # km/h per m/s
#: The details that describe a jam's queue (kept from the last sample with a vehicle waiting).
QUEUE_KEYS = ("vehicles_waiting", "queue_length_m", "tail_x", "tail_y", "head_x", "head_y")


def jam_details(
    feat: Features, members: np.ndarray, queued: np.ndarray, mean_speed: float, road: int
) -> dict[str, Any]:
    """Details of a jam at one sample: the vehicles counted on the carriageway (``members``,
    rows of one frame) and their mean speed (m/s); of those queued (``queued`` per row), how many
    wait and, where any do, the queue's length (m, along the lane from its tail to its head) and
    the positions (m) of its tail (the dangerous end of the queue) and head."""
    out: dict[str, Any] = {
        "vehicles": len(members),
        "mean_speed_kmh": detail_value(mean_speed * KMH),
        "road_index": int(road),
    }
    q = members[queued[members]]
    out["vehicles_waiting"] = len(q)
    if len(q):
        fr = feat.frames
        s = feat.s[q]
        tail, head = int(q[np.argmin(s)]), int(q[np.argmax(s)])
        out["queue_length_m"] = detail_value(feat.s[head] - feat.s[tail])
        out["tail_x"], out["tail_y"] = detail_value(fr.x[tail]), detail_value(fr.y[tail])
        out["head_x"], out["head_y"] = detail_value(fr.x[head]), detail_value(fr.y[head])
    return out


def current(previous: dict[str, Any], now: dict[str, Any]) -> dict[str, Any]:
    """A jam's details after a sample's (``now``): its counts, and its queue where a vehicle
    waits, else the queue of ``previous``."""
    if now["vehicles_waiting"] > 0:
        return now
    out = {k: v for k, v in now.items() if k not in QUEUE_KEYS}
    out.update({k: previous[k] for k in QUEUE_KEYS if k in previous})
    return out


def _tail(d: dict[str, Any]) -> tuple[float, float] | None:
    x, y = d.get("tail_x"), d.get("tail_y")
    return None if x is None or y is None else (float(x), float(y))


def update_due(
    cfg: TrafficJamConfig, since_s: float, sent: dict[str, Any], now: dict[str, Any]
) -> str | None:
    """Why the live stage sends an update of a jam whose last sent details are ``sent``,
    ``since_s`` s ago, now that they are ``now``; None: it sends none (see the module
    docstring)."""
    if since_s < cfg.update_min_s or now == sent:
        return None
    dn = abs(int(now.get("vehicles_waiting", 0)) - int(sent.get("vehicles_waiting", 0)))
    if cfg.update_vehicles > 0 and dn >= cfg.update_vehicles:
        return f"vehicles waiting changed by {dn}"
    a, b = _tail(sent), _tail(now)
    if cfg.update_tail_m > 0:
        if (a is None) != (b is None):
            return "queue tail appeared" if a is None else "queue tail vanished"
        if a is not None and b is not None and math.dist(a, b) >= cfg.update_tail_m:
            return f"queue tail moved {math.dist(a, b):.0f} m"
    if cfg.update_every_s > 0 and since_s >= cfg.update_every_s:
        return f"{since_s:.0f} s since the last update"
    return None


def holding(
    cfg: Config, latest_exit: Callable | None, road: np.ndarray, t: np.ndarray, standing: np.ndarray
) -> np.ndarray:
    """Per (frame, carriageway) sample: a closed lane holds a jam there (``hold_blocked``: a
    head exit on the carriageway within ``standing.block_memory_s``, and ``standing`` vehicles
    on its driving lanes, at least one)."""
    if not cfg.traffic_jam.hold_blocked or latest_exit is None:
        return np.zeros(len(t), dtype=bool)
    return (standing >= 1) & (t - latest_exit(road, t) <= cfg.standing.block_memory_s)


def jam_rule(cfg: Config) -> RunRule | None:
    """The jam's run rule, None where it is off."""
    j = cfg.traffic_jam
    return RunRule("traffic_jam", j.min_s, j.confidence) if j.enabled else None


# ------------------------------------------------------------------------------- batch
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


def batch(br: BatchRows) -> list[Event]:
    """One event per held run of a carriageway's jam samples, placed at its detection, with the
    details current at its end."""
    rule = jam_rule(br.cfg)
    if rule is None:
        return []
    feat, fi, cfg, queued, name_of = br.feat, br.fi, br.cfg, br.queued, br.name_of
    road, _, cnt, mean_v, mx, my, grow, rows, inv = jam_groups(feat, fi)
    if not len(road):
        return []
    t = feat.frames.t[grow]
    n_queued = np.bincount(inv, weights=queued[rows], minlength=len(road))
    pred = tr_rules.traffic_jam(cnt, mean_v, n_queued, cfg.traffic_jam)
    gap_s, tol_s = cfg.kinematics.max_gap_s, cfg.traffic_jam.tolerance_s
    standing = np.bincount(inv, weights=np.isfinite(br.stand_start[rows]), minlength=len(road))
    hold = holding(cfg, br.latest_exit, road, t, standing) & ~pred
    if hold.any():  # held samples continue a raised jam (from its first held sample) only
        r0 = runs(road, t, pred, gap_s, tol_s)
        held0 = pred & (t - r0.start >= rule.min_s)
        ext = runs(road, t, pred | hold, gap_s, tol_s)
        idx = np.arange(len(pred))
        first = np.full(int(ext.run.max()) + 1, len(pred))
        np.minimum.at(first, ext.run[held0], idx[held0])
        pred = pred | (hold & (idx >= first[np.maximum(ext.run, 0)]))
    rn = runs(road, t, pred, gap_s, tol_s)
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


# -------------------------------------------------------------------------------- live
class Live:
    """The live jam stage: per carriageway its run and open event, and of an open jam its
    details now, the last sent (time s, details) and its event's unchanging head and place."""

    def __init__(self, lanes: LaneMap, cfg: Config) -> None:
        self.cfg = cfg
        self.n_roads = len(lanes.road_names)
        self.rule = jam_rule(cfg)
        self.run = RunState(self.n_roads, cfg.kinematics.max_gap_s, cfg.traffic_jam.tolerance_s)
        self.tracker = RunEventTracker([self.rule], self.n_roads) if self.rule is not None else None
        self._now: dict[int, dict] = {}
        self._sent: dict[int, tuple[float, dict]] = {}
        self._head: dict[
            int, tuple[tuple[RunRule, list[str], float, float], tuple[float, float, None]]
        ] = {}
        #: the final events of the jams that ended
        self.closed: list[Event] = []

    def step(self, lv: LiveRows) -> list[Update]:
        """This frame's raised and ended jams, and the updates of open ones."""
        if self.tracker is None or self.rule is None:
            return []
        t, feat, name_of, queued = lv.t, lv.feat, lv.name_of, lv.queued
        fr = feat.frames
        counted = feat.is_vehicle & feat.on_road_lane & np.isfinite(fr.speed)
        rows = counted.nonzero()[0]
        if not len(rows):
            return []
        road = feat.road[rows]
        n_roads = self.n_roads
        cnt_all = np.bincount(road, minlength=n_roads)
        uroad = cnt_all.nonzero()[0]  # the roads present, ascending
        first_all = np.empty(n_roads, dtype=np.int64)
        first_all[road[::-1]] = np.arange(len(road) - 1, -1, -1)  # first row of each road
        cnt = cnt_all[uroad]
        mean_v = feat.road_speed[rows[first_all[uroad]]]
        n_queued = np.bincount(road, weights=queued[rows], minlength=n_roads)[uroad]
        pred = tr_rules.traffic_jam(cnt, mean_v, n_queued, self.cfg.traffic_jam)
        slots = uroad.astype(np.int64)
        standing = np.bincount(road, weights=np.isfinite(lv.stand_start[rows]), minlength=n_roads)
        hold = holding(self.cfg, lv.latest_exit, slots, np.full(len(slots), t), standing[uroad])
        if hold.any():  # held samples continue a raised jam only
            pred = pred | (hold & self.run.continues(slots, t) & self.tracker.open[slots, 0])
        start, new = self.run.update(slots, t, pred[:, None])
        rule = self.rule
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
            self._now[r] = now
            self._sent[r] = (det, now)
            raised.add(r)
            head = (rule, names, st, det)
            rest = (mx, my, None)
            self._head[r] = (head, rest)
            return (
                run_event(*head, det, *rest, now),
                lambda end, r=r: run_event(*head, end, *rest, self._now.pop(r)),
            )

        closed, opened = self.tracker.update(
            slots, t, pred[:, None], start, new, np.full((len(slots), 1), t), opener
        )
        self.closed += closed
        live = np.flatnonzero(pred & self.tracker.open[slots, 0])
        updates = []
        for g in live.tolist():
            r = int(uroad[g])
            if r in raised:
                continue
            now = current(self._now[r], details(g))
            self._now[r] = now
            sent_t, sent = self._sent[r]
            why = update_due(self.cfg.traffic_jam, t - sent_t, sent, now)
            if why is not None:
                self._sent[r] = (t, now)
                head, rest = self._head[r]
                updates.append(Update("updated", run_event(*head, t, *rest, now), why))
        return [
            *(Update("ended", ev, "its condition ended") for ev in closed),
            *(Update("raised", ev, f"its condition held {rule.min_s:g} s") for ev in opened),
            *updates,
        ]

    def finish(self) -> list[Event]:
        """Close every open jam; returns all jams of the stream (final)."""
        if self.tracker is not None:
            self.closed += self.tracker.close(np.flatnonzero(self.tracker.open.any(axis=1)))
        return self.closed
