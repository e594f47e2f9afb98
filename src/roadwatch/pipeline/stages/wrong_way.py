"""Wrong-way drivers: the held and latched condition, and a new wrong-way event that continues a
lost one.

A vehicle is driving the wrong way (:func:`roadwatch.rules.traffic.wrong_way`) in a run of that
condition once the run has lasted ``wrong_way.min_s`` and the vehicle has moved
``wrong_way.min_distance_m`` from where it began (the hold); once held, the condition is latched
for the rest of the vehicle's track segment while it is on a lane, even standing or turning, so
one event covers it (:func:`latched`). Its event starts where its wrong-way run began.

**Continuation.**
Under heavy noise a tracker loses a wrong-way driver (an id switch, a gap in its track longer
than ``kinematics.max_gap_s``) and picks it up again; the wrong-way rule then raises it a second
time. Both drivers use the rule below, with the same values, so they continue the same events.

A wrong-way event of track ``b`` detected at time ``t`` (its wrong-way run began at ``t0``, its
position at ``t`` is ``p``) **continues** the wrong-way driver of track ``a`` when

* ``a``'s last sample of a wrong-way event before ``t`` is at ``t_a`` with
  ``t - continue_s <= t_a < t``, on lane ``L`` at arc length ``s_a``, offset ``d_a``, speed
  ``v_a``;
* for ``a != b``: ``a`` is not driving the wrong way at ``t`` and was last seen doing so
  before ``b``'s run began (``t_a < t0``: two drivers seen the wrong way at once are two);
  ``a == b`` (the same id after a gap in its track, or after a lapse of the condition) needs
  only the gate below;
* ``p`` lies within ``continue_gate_m + continue_gate_mps * (t - t_a)`` of where ``a`` would be
  now: ``L.point_at(s_a - v_a * (t - t_a), d_a)`` (carried on along its lane against the lane's
  direction of travel at its speed).

The nearest such ``a`` (then the smallest name) is taken. ``b``'s event then carries
``details["continues"]`` (``a``) and :func:`~roadwatch.pipeline.stitch.merge_continued` joins it
with ``a``'s latest wrong-way event: one event listing both ids, ending when the later one does,
with the first one's start, detection, place and details (the first event's delay is unchanged).
The live service joins it the same way (a new version of the same incident). ``continue_s = 0``
turns it off. Memory: one record per track seen driving the wrong way in the last
``continue_s``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import numpy as np

from roadwatch.config import Config, WrongWayConfig
from roadwatch.events import Event
from roadwatch.pipeline.events import Update
from roadwatch.pipeline.stages import BatchRows, LiveRows, TrackTable
from roadwatch.road.lanes import LaneMap
from roadwatch.rules import standing as st_rules
from roadwatch.rules import traffic as tr_rules
from roadwatch.rules.features import Features
from roadwatch.rules.temporal import RunState, runs

#: A wrong-way driver's last sample: time (s), lane index, arc length s (m), offset d (m),
#: speed (m/s).
Last = tuple[float, int, float, float, float]


def last_samples(feat: Features, rows: np.ndarray) -> list[Last]:
    """The :data:`Last` records of ``rows`` (samples of open wrong-way events)."""
    fr = feat.frames
    return list(
        zip(
            fr.t[rows].tolist(),
            feat.lane[rows].tolist(),
            feat.s[rows].tolist(),
            feat.d[rows].tolist(),
            fr.speed[rows].tolist(),
            strict=True,
        )
    )


def predecessor(
    name: str,
    t: float,
    t0: float,
    x: float,
    y: float,
    candidates: Iterable[tuple[str, Last]],
    now: frozenset[str] | set[str],
    lanes: LaneMap,
    cfg: WrongWayConfig,
) -> str | None:
    """The track whose wrong-way event the event of ``name`` detected at ``t`` (s, run begun at
    ``t0``, position ``x, y`` m) continues, or None (see the module docstring). ``candidates``:
    per track its last wrong-way sample before ``t``; ``now``: the tracks driving the wrong way
    at ``t``."""
    if cfg.continue_s <= 0:
        return None
    best: tuple[float, str] | None = None
    for a, (ta, lane, s, d, v) in candidates:
        if not (t - cfg.continue_s <= ta < t) or lane < 0 or not np.isfinite(v):
            continue
        if a != name and (a in now or ta >= t0):
            continue
        dt = t - ta
        px, py = lanes.lane(int(lane)).point_at(s - v * dt, d)
        dist = float(np.hypot(x - float(px), y - float(py)))
        if dist <= cfg.continue_gate_m + cfg.continue_gate_mps * dt:
            key = (dist, a)
            if best is None or key < best:
                best = key
    return None if best is None else best[1]


def continued_details(details: dict, pred: str | None) -> dict:
    """The details of a wrong-way event, with ``continues`` when it continues ``pred``'s."""
    return details if pred is None else {**details, "continues": pred}


class LiveDrivers:
    """The stream's memory of wrong-way drivers: per track its last sample of an open wrong-way
    event, forgotten ``continue_s`` after it (bounded by the number of such drivers)."""

    def __init__(self, cfg: WrongWayConfig) -> None:
        self.cfg = cfg
        self.last: dict[str, Last] = {}

    def update(self, t: float, names: list[str], records: list[Last]) -> None:
        """After the frame at ``t`` (s): the wrong-way samples of this frame."""
        self.last.update(zip(names, records, strict=True))
        if self.last:
            limit = t - self.cfg.continue_s
            for a in [a for a, r in self.last.items() if r[0] < limit]:
                del self.last[a]


def batch_candidates(
    names: np.ndarray, t: np.ndarray, rows: np.ndarray, feat: Features, td: float, cs: float
) -> tuple[list[tuple[str, Last]], set[str]]:
    """For an event detected at ``td`` (s): per track its last sample among ``rows`` (the rows
    of wrong-way events, sorted by time; ``names`` and ``t`` per row) before ``td`` and at most
    ``cs`` s before it, and the tracks with such a row at ``td``."""
    lo = np.searchsorted(t[rows], td - cs, side="left")
    hi = np.searchsorted(t[rows], td, side="left")
    end = np.searchsorted(t[rows], td, side="right")
    now = set(names[rows[hi:end]].tolist())
    win = rows[lo:hi][::-1]  # latest first
    if not len(win):
        return [], now
    _, first = np.unique(names[win], return_index=True)
    last = win[np.sort(first)]
    return list(zip(names[last].tolist(), last_samples(feat, last), strict=True)), now


def latched(feat: Features, held: np.ndarray, latch: np.ndarray) -> np.ndarray:
    """The wrong-way condition of the events: ``held`` (the per-frame condition held for
    ``min_s`` and ``min_distance_m`` since its run began), and once a vehicle was caught
    (``latch``: held earlier in this track segment) for the rest of its segment while on a
    lane, even standing or turning, so one event covers it."""
    return held | (latch & feat.on_lane & feat.is_vehicle)


# ------------------------------------------------------------------------------- batch
def batch(rows: BatchRows) -> list[Event]:
    """Sets ``rows.preds["wrong_way"]``, its origin (where the run began) and
    ``rows.ww_latched``; the events are raised by :mod:`~roadwatch.pipeline.stages.tracks`."""
    cfg = rows.cfg.wrong_way
    if not cfg.enabled:
        return []
    feat = rows.feat
    fr = feat.frames
    t = fr.t
    raw = tr_rules.wrong_way(feat, cfg)
    rn = runs(rows.rec.track, t, raw, rows.cfg.kinematics.max_gap_s, cfg.tolerance_s)
    first = np.maximum(np.maximum.accumulate(np.where(rn.new, np.arange(len(t)), -1)), 0)
    far = tr_rules.far_enough(fr.x, fr.y, fr.x[first], fr.y[first], cfg)
    held = raw & (t - rn.start >= cfg.min_s) & far
    rows.ww_latched = st_rules.latch(held, np.cumsum(fr.segment_start) - 1)
    rows.preds["wrong_way"] = latched(feat, held, rows.ww_latched)
    rows.origins["wrong_way"] = rn.start
    return []


def batch_maker(
    make: Callable[[int, int, float, float, float], Event], rows: BatchRows
) -> Callable[[int, int, float, float, float], Event]:
    """``make`` for wrong-way events, with ``details["continues"]`` where one continues a lost
    wrong-way driver (see the module docstring)."""
    feat = rows.feat
    fr = feat.frames
    ww_rows = np.flatnonzero(rows.preds["wrong_way"])
    ww_rows = ww_rows[np.argsort(fr.t[ww_rows], kind="stable")]
    names = np.empty(len(fr.t), dtype=object)
    names[ww_rows] = [str(v) for v in rows.name_of(ww_rows)]
    ww = rows.cfg.wrong_way

    def make_ww(first: int, det: int, start: float, detected: float, end: float) -> Event:
        ev = make(first, det, start, detected, end)
        cands, now = batch_candidates(names, fr.t, ww_rows, feat, detected, ww.continue_s)
        name = str(names[det])
        a = predecessor(name, detected, start, fr.x[det], fr.y[det], cands, now, rows.lanes, ww)
        return ev if a is None else ev.with_(details=continued_details(ev.details, a))

    return make_ww


# -------------------------------------------------------------------------------- live
class Live:
    """The live wrong-way stage: per track the run of the raw condition, where it began and the
    latch; the recent wrong-way drivers (continuations)."""

    def __init__(self, lanes: LaneMap, cfg: Config, table: TrackTable) -> None:
        self.lanes = lanes
        self.cfg = cfg.wrong_way
        self.on = cfg.wrong_way.enabled
        self.table = table
        table.add([("ww_latch", "?", False), ("ww_from", ("f8", (2,)), np.nan)])
        self.run = table.member(
            RunState(table.capacity, cfg.kinematics.max_gap_s, cfg.wrong_way.tolerance_s)
        )
        self.drivers = LiveDrivers(cfg.wrong_way)
        #: this frame's rows of wrong-way events and their names
        self._rows = np.empty(0, dtype=np.int64)
        self._names: list[str] = []

    def step(self, rows: LiveRows) -> list[Update]:
        """Sets ``rows.preds["wrong_way"]``, its origin and ``rows.ww_latched``."""
        if not self.on:
            return []
        feat, t, slots = rows.feat, rows.t, rows.slots
        fr = feat.frames
        state = self.table.data
        raw = tr_rules.wrong_way(feat, self.cfg)
        start, new = self.run.update(slots, t, raw[:, None])
        start, new = start[:, 0], new[:, 0]
        state["ww_from"][slots[new]] = np.column_stack([fr.x[new], fr.y[new]])
        x0, y0 = state["ww_from"][slots, 0], state["ww_from"][slots, 1]
        far = tr_rules.far_enough(fr.x, fr.y, x0, y0, self.cfg)
        held = raw & (t - start >= self.cfg.min_s) & far
        ww = (state["ww_latch"][slots] & ~fr.segment_start) | held
        state["ww_latch"][slots] = ww
        rows.ww_latched = ww
        pred = latched(feat, held, ww)
        rows.preds["wrong_way"] = pred
        rows.origins["wrong_way"] = start
        self._rows = np.flatnonzero(pred)
        self._names = [str(v) for v in rows.name_of(self._rows)]
        return []

    def continued(
        self, name: str, det: float, start: float, x: float, y: float, details: dict
    ) -> dict:
        """The details of a wrong-way event of ``name`` raised now (detected at ``det`` s, its
        run begun at ``start`` s, at ``x, y`` m), with ``continues`` where it continues a lost
        driver."""
        a = predecessor(
            name, det, start, x, y, self.drivers.last.items(), set(self._names), self.lanes,
            self.cfg,
        )  # fmt: skip
        return continued_details(details, a)

    def remember(self, rows: LiveRows) -> None:
        """After this frame's events: its wrong-way samples join the recent drivers."""
        if len(self._rows) or self.drivers.last:
            self.drivers.update(rows.t, self._names, last_samples(rows.feat, self._rows))
