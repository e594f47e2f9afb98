"""Event assembly shared by both drivers: held runs → events, and pair incidents with candidates,
confirmations and withdrawals.

* **Run events** (standing, breakdown, speeding, wrong way, pedestrian, jam): one event per held
  run of a key (track or road): ``start_time`` the run's origin (e.g. when the vehicle stopped),
  ``detected_time`` the first held sample, ``end_time`` the run's last true sample, position and
  lane at detection. :func:`batch_run_events` computes them for all rows;
  :class:`RunEventTracker` builds the same events sample by sample.
* **Pair incidents** (accidents, near misses): :class:`PairAssembler` is fed, frame by frame, the
  hits of that frame (pairs of tracks) and the evidence pairs; both drivers call the same
  :meth:`PairAssembler.step`, the batch only for frames where something can change.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from roadwatch.events import Event
from roadwatch.rules.temporal import Runs

SOURCES = ("rules",)
#: The kinds of :class:`Update`, from the strongest: a frame tells one update per event, of the
#: strongest kind that happened to it in that frame.
UPDATE_KINDS = ("withdrawn", "ended", "raised", "confirmed", "updated")


@dataclass(frozen=True)
class Update:
    """One change the live detector tells (:meth:`StreamDetector.push`): ``kind`` (one of
    :data:`UPDATE_KINDS`: a new event ``raised`` (its status ``candidate``, or ``confirmed``
    when confirmed at once), a candidate ``confirmed``, an open event ``updated`` (new details:
    a jam's queue, a standing vehicle's cause), ``withdrawn`` or ``ended`` (its final
    ``end_time``)), the ``event`` as it stands after the change, and the ``reason`` (a short
    phrase: the condition that made the change)."""

    kind: str
    event: Event
    reason: str

    @property
    def ends(self) -> bool:
        """The event is over: withdrawn or ended."""
        return self.kind in ("withdrawn", "ended")


#: decimals kept for the numbers in ``Event.details``
DETAIL_DECIMALS = 3


def detail_value(v: float) -> float | None:
    """A number for an event's ``details``: rounded to :data:`DETAIL_DECIMALS` places, None
    where it is not finite (JSON has no NaN)."""
    v = float(v)
    return round(v, DETAIL_DECIMALS) if math.isfinite(v) else None


# ---------------------------------------------------------------------------------- run events
@dataclass(frozen=True)
class RunRule:
    """A per-key rule: event ``type``, the hold time ``min_s`` (s) and the ``confidence``."""

    type: str
    min_s: float
    confidence: float


def run_event(
    rule: RunRule,
    track_ids: Sequence[str],
    start: float,
    detected: float,
    end: float,
    x: float,
    y: float,
    lane_id: str | None,
    details: dict[str, Any],
) -> Event:
    """The contract event of one held run."""
    det = dict(details)
    det["duration_s"] = detail_value(end - start)
    return Event(
        type=rule.type,
        track_ids=tuple(sorted(track_ids)),
        start_time=float(start),
        end_time=float(end),
        x=float(x),
        y=float(y),
        detected_time=float(detected),
        status="confirmed",
        lane_id=lane_id,
        confidence=rule.confidence,
        sources=SOURCES,
        details=det,
    )


def batch_run_events(
    rule: RunRule,
    t: np.ndarray,
    pred: np.ndarray,
    rn: Runs,
    origin: np.ndarray,
    make: Callable[[int, int, float, float, float], Event],
) -> list[Event]:
    """Events of all held runs. Rows sorted by (key, t); ``origin`` per row (the event start at
    the run's first row); ``make(first_row, detection_row, start, detected, end)`` builds one."""
    held = pred & (t - rn.start >= rule.min_s)
    hr = np.flatnonzero(held)
    if not len(hr):
        return []
    runs_h, first_pos = np.unique(rn.run[hr], return_index=True)
    det_rows = hr[first_pos]
    tr = np.flatnonzero(pred)
    run_t = rn.run[tr]
    last_mask = np.ones(len(tr), dtype=bool)
    last_mask[:-1] = run_t[1:] != run_t[:-1]
    last_rows = tr[last_mask]  # one per run id, in run id order
    first_rows = tr[rn.new[tr]]
    out = []
    for r, d in zip(runs_h.tolist(), det_rows.tolist(), strict=True):
        f = int(first_rows[r])
        e = int(last_rows[r])
        out.append(make(f, d, float(origin[f]), float(t[d]), float(t[e])))
    return out


class RunEventTracker:
    """Streaming counterpart of :func:`batch_run_events` for several run rules at once: per
    (slot, rule) the open event. Call :meth:`update` after the rules'
    :class:`~roadwatch.rules.temporal.RunState` with the run starts and ``new`` flags."""

    def __init__(self, rules: Sequence[RunRule], capacity: int) -> None:
        self.rules = tuple(rules)
        r = len(self.rules)
        self.min_s = np.array([rule.min_s for rule in self.rules], dtype=np.float64)[None, :]
        self.open = np.zeros((capacity, r), dtype=bool)
        self.origin = np.full((capacity, r), np.nan)
        self.end = np.full((capacity, r), np.nan)
        self.finishers: dict[tuple[int, int], Callable[[float], Event]] = {}

    def grow(self, capacity: int) -> None:
        extra = capacity - self.open.shape[0]
        if extra > 0:
            r = len(self.rules)
            self.open = np.vstack([self.open, np.zeros((extra, r), dtype=bool)])
            self.origin = np.vstack([self.origin, np.full((extra, r), np.nan)])
            self.end = np.vstack([self.end, np.full((extra, r), np.nan)])

    def close(self, slots: np.ndarray) -> list[Event]:
        """Close every open event of ``slots`` (their runs ended); returns the final events."""
        sub = self.open[slots]
        if not sub.any():
            return []
        return [
            self._close_one(int(r), int(slots[k])) for k, r in zip(*np.nonzero(sub), strict=True)
        ]

    def _close_one(self, r: int, s: int) -> Event:
        self.open[s, r] = False
        return self.finishers.pop((r, s))(float(self.end[s, r]))

    def update(
        self,
        slots: np.ndarray,
        t: float,
        pred: np.ndarray,
        start: np.ndarray,
        new: np.ndarray,
        origin: np.ndarray,
        opener: Callable[[int, int, float, float], tuple[Event, Callable[[float], Event]]],
    ) -> tuple[list[Event], list[Event]]:
        """Advance with one sample per slot; ``pred``, ``start``, ``new``, ``origin`` are
        (n, n_rules). ``opener(rule, row, start, detected)`` returns the event as raised now and
        a function building the final event from its end time. Returns (closed, opened)."""
        closed: list[Event] = []
        opened: list[Event] = []
        o = self.open[slots]
        ending = o & new
        if ending.any():
            for k, r in zip(*np.nonzero(ending), strict=True):
                closed.append(self._close_one(int(r), int(slots[k])))
            o = self.open[slots]
        if new.any():
            kk, rr = np.nonzero(new)
            self.origin[slots[kk], rr] = origin[kk, rr]
        if pred.any():
            kk, rr = np.nonzero(pred)
            self.end[slots[kk], rr] = t
            held = pred & (t - start >= self.min_s) & ~o
            if held.any():
                for k, r in zip(*np.nonzero(held), strict=True):
                    r, k = int(r), int(k)
                    s = int(slots[k])
                    ev, finish = opener(r, k, float(self.origin[s, r]), t)
                    self.open[s, r] = True
                    self.finishers[(r, s)] = finish
                    opened.append(ev)
        return closed, opened


# ---------------------------------------------------------------------------------- incidents
@dataclass(frozen=True)
class Hit:
    """One pair hit in a frame: ``kind`` (rule name), tracks ``a < b``, where, and the
    estimated ``start`` (s) of the incident; ``confirms``: the hit is evidence by itself."""

    kind: str
    a: str
    b: str
    x: float
    y: float
    lane_id: str | None
    start: float
    confirms: bool
    contact: bool = False
    details: dict[str, Any] = field(default_factory=dict, compare=False)


#: km/h per m/s
KMH = 3.6
#: The kind of a near-miss hit (the assembler's, in an event's ``details``).
NEAR_MISS_KIND = "short_ttc"


@dataclass(frozen=True, eq=False)
class NearMisses:
    """Near-miss hits as columns (:mod:`roadwatch.rules.near_miss`): ``frame`` the frame (index
    into the recording's frames) at which the batch driver knows the hit, the live one at the
    frame it pushes; the ``follower`` and ``leader`` names, the midpoint ``x``, ``y`` (m), the
    follower's lane index, the frame's time ``t`` (s), when its run of near-miss frames began
    (``start``, s), both speeds (m/s), the smoothed gap (m) and TTC (s) there."""

    frame: np.ndarray
    follower: np.ndarray
    leader: np.ndarray
    x: np.ndarray
    y: np.ndarray
    lane: np.ndarray
    t: np.ndarray
    start: np.ndarray
    speed: np.ndarray
    lead_speed: np.ndarray
    gap: np.ndarray
    ttc: np.ndarray

    def __len__(self) -> int:
        return len(self.frame)

    def take(self, sel: np.ndarray) -> NearMisses:
        return NearMisses(**{f.name: getattr(self, f.name)[sel] for f in fields(self)})

    @staticmethod
    def concat(parts: list[NearMisses]) -> NearMisses:
        if len(parts) == 1:
            return parts[0]
        if not parts:
            return NO_NEAR_MISSES
        return NearMisses(
            **{
                f.name: np.concatenate([getattr(p, f.name) for p in parts])
                for f in fields(NearMisses)
            }
        )

    def hits(self, lane_ids: Sequence[str]) -> list[Hit]:
        """The hits for the near-miss assembler, sorted by (a, b, start) as both drivers give
        them."""
        out = []
        for k in range(len(self)):
            f, ld = str(self.follower[k]), str(self.leader[k])
            lane = int(self.lane[k])
            lo, hi = (f, ld) if f < ld else (ld, f)
            out.append(
                Hit(
                    kind=NEAR_MISS_KIND,
                    a=lo,
                    b=hi,
                    x=float(self.x[k]),
                    y=float(self.y[k]),
                    lane_id=lane_ids[lane] if lane >= 0 else None,
                    start=float(self.start[k]),
                    confirms=False,
                    details={
                        "speed_kmh": detail_value(self.speed[k] * KMH),
                        "other_speed_kmh": detail_value(self.lead_speed[k] * KMH),
                        "gap_m": detail_value(self.gap[k]),
                        "ttc_s": detail_value(self.ttc[k]),
                    },
                )
            )
        out.sort(key=lambda h: (h.a, h.b, h.start))
        return out


#: No near-miss hits.
NO_NEAR_MISSES = NearMisses(
    **{
        f.name: np.empty(0, dtype=object if f.name in ("follower", "leader") else np.int64
                         if f.name in ("frame", "lane") else np.float64)
        for f in fields(NearMisses)
    }
)  # fmt: skip


@dataclass(frozen=True)
class Evidence:
    """One frame's crash evidence: pairs (sorted names) stopped and touching, pairs in impact
    contact, the vehicles stopped and braking hard, and the tracks that are young enough to be
    a crashed vehicle's new id (see :class:`AssemblerRules`)."""

    touching: tuple[tuple[str, str], ...]
    impacts: tuple[tuple[str, str], ...]
    stopped: frozenset[str]
    braking: frozenset[str]
    young: frozenset[str] = frozenset()


@dataclass
class Incident:
    """Mutable state of one open incident (accident or near miss)."""

    tracks: set[str]
    pairs: set[tuple[str, str]]
    kinds: set[str]
    candidate_time: float
    start: float
    last_time: float
    x: float
    y: float
    lane_id: str | None
    details: dict[str, Any]
    detected_time: float | None = None
    status: str = "candidate"
    closed: bool = False
    contact: bool = False
    side_only: bool = True
    braking: set[str] = field(default_factory=set)
    #: vehicles of hits that share a vehicle with the confirmed incident: time (s) of the hit;
    #: they join once they show crash evidence of their own (see :class:`AssemblerRules`)
    pending: dict[str, float] = field(default_factory=dict)
    #: per vehicle of the incident: the last time (s) it was seen stopped
    last_stopped: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class AssemblerRules:
    """How a :class:`PairAssembler` decides.

    ``mode`` ``"evidence"`` (accidents: a candidate is confirmed by evidence within ``horizon_s``,
    else withdrawn; with ``require_evidence`` False every hit confirms at once) or ``"timeout"``
    (near misses: confirmed ``horizon_s`` after being raised unless one of its tracks is in an
    accident meanwhile, then withdrawn). ``merge_radius_m``: hits this close to an open incident
    join it (as do hits sharing a track); a hit that joins a confirmed incident by place alone
    adds no vehicle to it (contacts among the vehicles queued at a scene are not participants),
    one sharing a vehicle with it adds the other vehicle only once that vehicle shows crash
    evidence of its own within ``horizon_s`` (touching a vehicle of the incident, both stopped,
    or in impact contact with one while braking hard: a vehicle that crashes into the wreck; a
    vehicle closing in on a wreck and passing it or stopping behind it is none), and hits this close to a confirmed incident that ended at most ``scene_hold_s`` before are
    absorbed by it (the scene stays: no second event from its aftermath); ``merge_gap_s``: an
    incident ends after this long without hit or evidence. An evidence pair of a confirmed
    incident's vehicle and a young track (:attr:`Evidence.young`), both stopped and touching,
    adds that track (a crashed vehicle's new id) when one of the incident's vehicles that stood within the last
    ``successor_s`` is not seen standing now (it was lost: one new id per lost vehicle; while all
    wrecks stand in view, a young track touching one is a queued vehicle's new id). At the end of the input a confirmed incident raised less than
    ``horizon_s`` before it is only a candidate (its evidence horizon has not passed).
    """

    type: str
    mode: str
    horizon_s: float
    require_evidence: bool
    merge_radius_m: float
    merge_gap_s: float
    confidence: float
    scene_hold_s: float = 0.0
    successor_s: float = 0.0


class PairAssembler:
    """Frame-by-frame incident assembly shared by the stream and the batch driver."""

    def __init__(self, rules: AssemblerRules, record_active: bool = False) -> None:
        self.rules = rules
        self.open: list[Incident] = []
        self.done: list[Incident] = []
        #: places (m) and end times (s) of the confirmed incidents that have ended
        self.sites: list[tuple[float, float, float]] = []
        #: with ``record_active``: per stepped frame time, the :meth:`active_tracks` and
        #: :meth:`active_places` after it
        self.active_log: list[tuple[float, frozenset[str], tuple]] | None = (
            [] if record_active else None
        )

    @property
    def busy(self) -> bool:
        """True while some incident is open (every frame must then be stepped)."""
        return bool(self.open)

    def active_tracks(self) -> set[str]:
        """Tracks of open incidents that are not withdrawn."""
        out: set[str] = set()
        for inc in self.open:
            if inc.status != "withdrawn":
                out |= inc.tracks
        return out

    def active_places(self) -> tuple[tuple[float, float], ...]:
        """Locations (m) of open incidents that are not withdrawn."""
        return tuple((inc.x, inc.y) for inc in self.open if inc.status != "withdrawn")

    def _find(self, hit: Hit) -> tuple[Incident | None, bool]:
        """The open incident the hit joins and whether it shares a vehicle with it."""
        r2 = self.rules.merge_radius_m**2
        for inc in self.open:
            if inc.status == "withdrawn":
                continue
            if hit.a in inc.tracks or hit.b in inc.tracks:
                return inc, True
            if (hit.x - inc.x) ** 2 + (hit.y - inc.y) ** 2 <= r2:
                return inc, False
        return None, False

    def _at_site(self, hit: Hit, t: float) -> bool:
        """The hit lies at the scene of a confirmed incident that ended recently."""
        r2 = self.rules.merge_radius_m**2
        hold = self.rules.scene_hold_s
        return any(
            t - end <= hold and (hit.x - x) ** 2 + (hit.y - y) ** 2 <= r2
            for x, y, end in self.sites
        )

    def _lost(self, inc: Incident, t: float, ev: Evidence) -> bool:
        """One of the incident's vehicles stood within the last ``successor_s`` and is not
        seen standing now (it was lost); it is claimed, so it has one new id at most."""
        for v in sorted(inc.last_stopped):
            if v not in ev.stopped and t - inc.last_stopped[v] <= self.rules.successor_s:
                inc.last_stopped[v] = -math.inf
                return True
        return False

    def step(
        self,
        t: float,
        hits: Sequence[Hit],
        evidence: Callable[[], Evidence] | None = None,
        blocked_tracks: set[str] | None = None,
    ) -> list[Update]:
        """Advance to frame time ``t`` (s). ``hits`` sorted deterministically; ``evidence()``
        returns this frame's :class:`Evidence` (called only when needed): a candidate is
        confirmed by a touching pair within it, or by contact (a contact hit or an impact pair)
        and one of its vehicles braking hard in any frame since it was raised (two of them
        when the only contact was lateral); a pair sharing
        a vehicle with a confirmed incident adds the other vehicle; a confirmed incident lasts
        while one of its vehicles is stopped; ``blocked_tracks``: tracks
        whose incidents must be withdrawn (timeout mode). Returns the updates of this frame,
        one per incident changed (:class:`Update`: raised, confirmed, withdrawn or ended)."""
        rules = self.rules
        updates: dict[int, tuple[Incident, str, str]] = {}

        def note(inc: Incident, kind: str, reason: str) -> None:
            """Remember the frame's strongest change of ``inc``."""
            old = updates.get(id(inc))
            if old is None or UPDATE_KINDS.index(kind) < UPDATE_KINDS.index(old[1]):
                updates[id(inc)] = (inc, kind, reason)

        for hit in hits:
            if (
                rules.mode == "timeout"
                and blocked_tracks
                and (hit.a in blocked_tracks or hit.b in blocked_tracks)
            ):
                continue  # a near miss of vehicles in an accident is no near miss
            inc, shared = self._find(hit)
            if inc is None and self._at_site(hit, t):
                continue  # the aftermath of an incident that has ended here
            if inc is not None and inc.status == "confirmed" and not shared:
                continue  # a contact at the scene, not among its vehicles: not a participant
            if inc is None:
                inc = Incident(
                    tracks={hit.a, hit.b},
                    pairs={(hit.a, hit.b)},
                    kinds={hit.kind},
                    candidate_time=t,
                    start=hit.start,
                    last_time=t,
                    x=hit.x,
                    y=hit.y,
                    lane_id=hit.lane_id,
                    details=dict(hit.details),
                    contact=hit.contact,
                    side_only=hit.kind == "lateral_contact" or not hit.contact,
                )
                self.open.append(inc)
                if rules.mode == "evidence" and (hit.confirms or not rules.require_evidence):
                    inc.status, inc.detected_time = "confirmed", t
                note(inc, "raised", f"{hit.kind} hit")
            elif inc.status == "confirmed" and not {hit.a, hit.b} <= inc.tracks:
                # a vehicle closing in on a wreck: a participant only with evidence of its own
                for v in (hit.a, hit.b):
                    if v not in inc.tracks:
                        inc.pending.setdefault(v, t)
                inc.last_time = t
            else:
                inc.tracks |= {hit.a, hit.b}
                inc.pairs.add((hit.a, hit.b))
                inc.kinds.add(hit.kind)
                inc.contact |= hit.contact
                if hit.contact and hit.kind != "lateral_contact":
                    inc.side_only = False
                inc.start = min(inc.start, hit.start)
                inc.last_time = t
                if inc.status == "candidate":  # follow the hits until confirmed
                    inc.x, inc.y, inc.lane_id = hit.x, hit.y, hit.lane_id
                if rules.mode == "evidence" and inc.status == "candidate" and hit.confirms:
                    inc.status, inc.detected_time = "confirmed", t
                    note(inc, "confirmed", f"{hit.kind} hit")
        if rules.mode == "evidence" and self.open and evidence is not None:
            ev = evidence()
            for inc in self.open:
                if inc.status == "withdrawn":
                    continue
                seen = touched = False
                for pairs, is_touch in ((ev.touching, True), (ev.impacts, False)):
                    for a, b in pairs:
                        ina, inb = a in inc.tracks, b in inc.tracks
                        if ina and inb:
                            seen = inc.contact = True
                            touched |= is_touch
                            if not is_touch:
                                inc.side_only = False
                        elif (ina or inb) and inc.status == "confirmed":
                            other = b if ina else a
                            if other in inc.pending and (is_touch or other in ev.braking):
                                del inc.pending[other]  # it crashed into the scene
                                inc.tracks.add(other)
                                seen = True
                            elif is_touch and other in ev.young and self._lost(inc, t, ev):
                                inc.tracks.add(other)  # a crashed vehicle's new id
                                seen = True
                for v in inc.tracks & ev.stopped:
                    inc.last_stopped[v] = t
                if inc.pending:
                    inc.pending = {
                        v: t0 for v, t0 in inc.pending.items() if t - t0 <= rules.horizon_s
                    }
                inc.braking |= inc.tracks & ev.braking
                # a side contact needs both vehicles braking, a rear impact one of them
                need = 2 if inc.side_only else 1
                if inc.status == "candidate" and (
                    touched or (inc.contact and len(inc.braking) >= need)
                ):
                    inc.status, inc.detected_time = "confirmed", t
                    note(
                        inc, "confirmed", "vehicles touching" if touched else "contact and braking"
                    )
                if seen or (inc.status == "confirmed" and inc.tracks & ev.stopped):
                    inc.last_time = t  # the wreck is still there
        still = []
        for inc in self.open:
            if inc.status == "candidate":
                if rules.mode == "timeout" and blocked_tracks and inc.tracks & blocked_tracks:
                    inc.status = "withdrawn"
                    note(inc, "withdrawn", "a vehicle is in an accident")
                elif rules.mode == "timeout" and t - inc.candidate_time >= rules.horizon_s:
                    inc.status, inc.detected_time = "confirmed", t
                    note(inc, "confirmed", "not withdrawn within the horizon")
                elif rules.mode == "evidence" and t - inc.candidate_time > rules.horizon_s:
                    inc.status = "withdrawn"
                    note(inc, "withdrawn", "no evidence within the horizon")
            if inc.status == "withdrawn" or (
                inc.status == "confirmed" and t - inc.last_time > rules.merge_gap_s
            ):
                inc.closed = True
                self.done.append(inc)
                if inc.status == "confirmed" and rules.scene_hold_s > 0:
                    self.sites.append((inc.x, inc.y, t))
                if inc.status == "confirmed":
                    note(inc, "ended", "nothing seen of it for merge_gap_s")
                else:
                    note(inc, "withdrawn", "withdrawn")
            else:
                still.append(inc)
        self.open = still
        if self.active_log is not None and self.open:
            active = self.active_tracks()
            if active:
                self.active_log.append((t, frozenset(active), self.active_places()))
        return [Update(kind, self.to_event(inc), why) for inc, kind, why in updates.values()]

    def finish(self, end_time: float) -> None:
        """End of input at ``end_time`` (s, the last frame's time): open incidents are final as
        they stand, except in ``evidence`` mode: with ``require_evidence``, a candidate none of
        whose vehicles braked hard is withdrawn (nothing but the hit was seen — a touch of noisy
        boxes, a short TTC — and at heavy noise about 6 such hits in 7 are withdrawn within
        the horizon), one with some evidence stays a candidate; a confirmed one raised less
        than ``horizon_s`` before the end is only a candidate."""
        for inc in self.open:
            inc.closed = True
            if self.rules.mode == "evidence":
                if inc.status == "candidate" and self.rules.require_evidence and not inc.braking:
                    inc.status = "withdrawn"  # nothing but the hit was seen
                elif (
                    inc.status == "confirmed"
                    and end_time - inc.candidate_time < self.rules.horizon_s
                ):
                    inc.status = "candidate"
            self.done.append(inc)
        self.open = []

    def to_event(self, inc: Incident) -> Event:
        """The contract event of an incident in its current state."""
        det = dict(inc.details)
        det["kinds"] = sorted(inc.kinds)
        detected = inc.detected_time if inc.detected_time is not None else inc.candidate_time
        cand = inc.candidate_time if inc.candidate_time < detected else None
        if inc.status != "confirmed":
            cand = inc.candidate_time
        return Event(
            type=self.rules.type,
            track_ids=tuple(sorted(inc.tracks)),
            start_time=float(inc.start),
            end_time=float(max(inc.last_time, inc.start)),
            x=float(inc.x),
            y=float(inc.y),
            detected_time=float(detected),
            status=inc.status,
            candidate_time=cand,
            lane_id=inc.lane_id,
            confidence=self.rules.confidence,
            sources=SOURCES,
            details=det,
        )

    def events(self) -> list[Event]:
        """Final events of all finished incidents."""
        return [self.to_event(inc) for inc in self.done]


def sort_events(events: Sequence[Event]) -> list[Event]:
    """Deterministic order: by detection time, type, start, tracks."""
    return sorted(
        events,
        key=lambda e: (
            e.detected_time if e.detected_time is not None else e.start_time,
            e.type,
            e.start_time,
            e.track_ids,
        ),
    )
