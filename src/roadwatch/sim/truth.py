"""Ground truth of a simulated scenario: contract events and the types known to be absent.

Sources: SUMO's own collision records (every collision becomes part of an ``accident``; crashes
that share a vehicle form one accident), the worker's log of the scripted incident (which
vehicles broke down, braked, drove the wrong way) and the vehicle states themselves (when a
vehicle came to rest, when a queue stood in the field of view, the time-to-collision of a near
miss). Events are in the recording clock (s), positions are box centres (m) in the map frame,
``track_ids`` are SUMO ids here (the simulator maps them to the output's track ids).

Only what the sensors can see counts: an event whose place lies outside the field of view is
dropped (and counted as such in the scenario's counts).

Besides the incident, the truth labels two things it knows from the clean states:

- **queued vehicles** (:mod:`roadwatch.sim.queues`): a vehicle slowed in a driving lane by what
  is ahead of it (a queue leading to a wreck, a broken-down vehicle, the wrong-way driver, the
  jam's signal or a closed lane) is a *don't-care* ``standing_vehicle`` (``details.dont_care``,
  ``cause`` ``queue``): a detector may report it or not (docs/evaluation.md). The queue in the
  field of view is the ``traffic_jam``; behind an incident it names its cause
  (``details.cause_event``: ``type``, ``start_time``, ``track_ids`` of the true accident or
  breakdown, the key :mod:`roadwatch.pipeline.causes` writes) and carries the queue per second
  (``details.queue``: ``t``, ``waiting``, ``length_m``, ``tail_x``, ``tail_y``);
- **speeding** (:func:`speeding_events`): faster than the map's limit plus
  :data:`SPEEDING_TOLERANCE_KMH` for at least :data:`SPEEDING_MIN_S` (the default preset's
  rule), from SUMO's speeds; the stretches within :data:`SPEEDING_BAND_KMH` below that (and the
  ragged edges around a true one) are don't-care ``speeding``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from roadwatch.events import Event
from roadwatch.sim.network import UNMAPPED_PREFIX
from roadwatch.sim.queues import QUEUE_SPEED_MPS, PlaceBlocker, queued_mask, stop_intervals
from roadwatch.sim.scenarios import CRASH_KINDS, ScenarioPlan, recording_time
from roadwatch.sim.tracks import SimTracks

#: m/s: a vehicle slower than this stands.
STAND_SPEED_MPS = 0.1
#: m/s: a queued vehicle is slower than this (the jam definition of the truth: 10 km/h).
JAM_SPEED_MPS = 10.0 / 3.6
#: A frame belongs to a jam when at least this many vehicles in the FOV are queued.
JAM_MIN_VEHICLES = 6
#: s: jam intervals closer than this are one jam.
JAM_MERGE_S = 30.0
#: s: the contract's near-miss threshold (time to collision below it).
NEAR_MISS_TTC_S = 1.5
#: s: ``near_miss`` is claimed absent only when every same-lane pair keeps at least this TTC.
NEAR_MISS_ABSENT_TTC_S = 2.0
#: m/s: "nobody stood": ``standing_*`` are claimed absent only if all vehicles stay above this.
ABSENT_STANDING_SPEED_MPS = 2.0
#: ``traffic_jam`` is claimed absent only if no frame has this many vehicles below ...
ABSENT_JAM_VEHICLES = 3
#: ... this speed (30 km/h).
ABSENT_JAM_SPEED_MPS = 30.0 / 3.6
#: Kinds whose queues in the field of view are ``traffic_jam`` truth: the signal's queue and the
#: queues behind a blocked lane (wrecks, a broken-down vehicle).
QUEUE_KINDS = (
    "jam",
    "rear_end",
    "pileup",
    "side_swipe",
    "breakdown_lane",
    "lane_closure",
    "breakdown_ramp",
)
#: s: runs of a vehicle's queued rows less than this apart are one don't-care stop ...
QUEUED_MERGE_S = 5.0
#: ... and a run shorter than this is no stop.
QUEUED_MIN_S = 1.0
#: s: the queue of a jam is sampled this often into its ``details.queue``.
QUEUE_SAMPLE_S = 1.0
#: Speeding truth (the default preset's rule, computed from SUMO's speeds): faster than the map's
#: limit plus this, km/h, ...
SPEEDING_TOLERANCE_KMH = 10.0
#: ... for at least this long, s (runs less than SPEEDING_MERGE_S apart are one) ...
SPEEDING_MIN_S = 2.0
SPEEDING_MERGE_S = 0.5
#: ... and within this much below the threshold, km/h, a stretch is don't-care speeding; so is a
#: stretch over it whose top speed exceeds it by less than SPEEDING_SURE_KMH (no roadside sensor
#: tells 140.1 from 139.9 km/h).
SPEEDING_BAND_KMH = 5.0
SPEEDING_SURE_KMH = 2.0
KMH_PER_MPS = 3.6
#: Event types the simulator never produces (no pedestrians on the motorway).
NEVER_SIMULATED: tuple[str, ...] = ("pedestrian_on_road",)
#: Per kind: the types that may be claimed absent (each still checked against the traffic).
ABSENT_CANDIDATES: dict[str, tuple[str, ...]] = {
    "normal": (
        "accident",
        "breakdown",
        "standing_vehicle",
        "standing_shoulder",
        "traffic_jam",
        "wrong_way",
        "near_miss",
    ),
    "jam": ("accident", "breakdown", "standing_shoulder", "wrong_way"),
    "rear_end": ("standing_shoulder", "wrong_way"),
    "pileup": ("standing_shoulder", "wrong_way"),
    "side_swipe": ("standing_shoulder", "wrong_way"),
    "breakdown_shoulder": ("accident", "standing_vehicle", "traffic_jam", "wrong_way", "near_miss"),
    "breakdown_lane": ("accident", "standing_shoulder", "wrong_way"),
    "near_miss": ("accident", "breakdown", "standing_vehicle", "standing_shoulder", "wrong_way"),
    "wrong_way": ("accident", "breakdown", "standing_shoulder", "near_miss"),
    "crash_and_breakdown": ("wrong_way",),
    "lane_closure": ("accident", "breakdown", "standing_shoulder", "wrong_way"),
}
#: ``on_ramp``: vehicles wait at the acceleration lane's end for a gap, a merge wait and no
#: incident (their stops are not counted against ``standing_vehicle`` and ``breakdown``).
ABSENT_CANDIDATES["on_ramp"] = ABSENT_CANDIDATES["normal"]
ABSENT_CANDIDATES["breakdown_ramp"] = ABSENT_CANDIDATES["breakdown_lane"]
#: ``unmapped_beside`` is normal traffic beside roads the map leaves out: the same candidates.
ABSENT_CANDIDATES["unmapped_beside"] = ABSENT_CANDIDATES["normal"]


@dataclass(frozen=True)
class Truth:
    """The scenario's true events (SUMO ids), the types known absent, and counts."""

    events: tuple[Event, ...]
    absent_types: tuple[str, ...]
    counts: dict[str, int] = field(default_factory=dict)


def build_truth(plan: ScenarioPlan, tracks: SimTracks, log: dict) -> Truth:
    """All events of ``plan``'s kind that the sensors can see, and the absent types."""
    hz = plan.rate_hz
    collisions = [
        c for c in log["collisions"] if 0.0 <= recording_time(c["time"], hz) < plan.duration_s
    ]
    events: list[Event] = []
    dropped = 0
    for ev in _accidents(plan, tracks, collisions):
        if ev is None:
            dropped += 1
        else:
            events.append(ev)
            events += _wrecks(plan, tracks, ev)
    inc = log.get("incident", {})
    kind = plan.kind
    if kind in ("breakdown_shoulder", "breakdown_lane", "breakdown_ramp"):
        events += _breakdown(plan, tracks, inc)
    queued = queued_mask(tracks, *_blockers(plan, tracks, events, inc))
    events += _queued_stops(plan, tracks, queued)
    if kind == "wrong_way" and inc.get("vehicles"):  # it stops face to face with the traffic
        events += _queued_stops(plan, tracks, _slow_rows(tracks, inc["vehicles"][0]), "wrong_way")
    if kind in QUEUE_KINDS:  # the signal's queue, or the queue behind a blocked lane
        events += _jam(plan, tracks, queued, _jam_cause(kind, events))
    events += speeding_events(plan, tracks)
    if kind == "near_miss":
        events += _near_miss(plan, tracks, inc, collisions)
    elif kind == "wrong_way":
        events += _wrong_way(plan, tracks, inc, float(plan.incident["speed"]))
    elif kind == "crash_and_breakdown":  # the crash's accident comes from the collisions above
        for part in inc.get("parts", ()):
            if part.get("lane") == 0:  # the breakdown on the shoulder
                events += _breakdown(plan, tracks, part)
    # a type with true events (don't-care ones included) is never claimed absent
    present = {e.type for e in events}
    absent = tuple(a for a in absent_types(plan, tracks, collisions) if a not in present)
    events.sort(key=lambda e: (e.start_time, e.type))
    dont_care = [e for e in events if e.details.get("dont_care")]
    counts = {
        "collisions": len(collisions),
        "events_outside_fov": dropped,
        **{
            f"dont_care_{t}": sum(e.type == t for e in dont_care)
            for t in sorted({e.type for e in dont_care})
        },
        **{
            f"events_{t}": sum(e.type == t for e in events if not e.details.get("dont_care"))
            for t in sorted({e.type for e in events if not e.details.get("dont_care")})
        },
    }
    return Truth(tuple(events), absent, counts)


# --------------------------------------------------------------------------- accidents
def _accidents(plan: ScenarioPlan, tr: SimTracks, collisions: list[dict]) -> list[Event | None]:
    """One accident per group of collisions that share vehicles (``None``: outside the FOV)."""
    parent: dict[str, str] = {}

    def find(a: str) -> str:
        while parent.setdefault(a, a) != a:
            a = parent[a]
        return a

    for c in collisions:
        parent[find(c["collider"])] = find(c["victim"])
    groups: dict[str, list[dict]] = {}
    for c in collisions:
        groups.setdefault(find(c["collider"]), []).append(c)
    out: list[Event | None] = []
    for group in sorted(groups.values(), key=lambda g: min(c["time"] for c in g)):
        first = min(group, key=lambda c: c["time"])
        t0 = recording_time(first["time"], plan.rate_hz)
        ids = sorted({v for c in group for v in (c["collider"], c["victim"])})
        pts = [_state_at(tr, v, t0) for v in (first["collider"], first["victim"])]
        if any(p is None for p in pts):
            out.append(None)
            continue
        x = float(np.mean([tr.x[p] for p in pts]))
        y = float(np.mean([tr.y[p] for p in pts]))
        if not (plan.road.fov_start_m <= x <= plan.road.fov_end_m):
            out.append(None)
            continue
        lane = int(tr.lane[pts[1]])
        out.append(
            Event(
                type="accident",
                track_ids=tuple(ids),
                start_time=t0,
                end_time=_last_seen(tr, ids, t0),
                x=x,
                y=y,
                lane_id=plan.road.lane_id(lane) if lane >= 0 else None,
                details={
                    "scenario": plan.kind,
                    "collisions": [
                        {
                            "time": recording_time(c["time"], plan.rate_hz),
                            "collider": c["collider"],
                            "victim": c["victim"],
                            "sumo_type": c["type"],
                            "collider_speed_mps": round(float(c["collider_speed"]), 3),
                            "victim_speed_mps": round(float(c["victim_speed"]), 3),
                        }
                        for c in sorted(group, key=lambda c: (c["time"], c["collider"]))
                    ],
                },
            )
        )
    return out


def _wrecks(plan: ScenarioPlan, tr: SimTracks, acc: Event) -> list[Event]:
    """A ``standing_vehicle`` (``details.cause`` ``accident``) for each vehicle of ``acc`` that
    stands in a driving lane in the field of view after its first collision: from then to the
    last time it is seen."""
    out = []
    for vid in acc.track_ids:
        t_hit = min(
            c["time"] for c in acc.details["collisions"] if vid in (c["collider"], c["victim"])
        )
        rows = tr.rows_of(vid)
        rows = rows[
            (tr.t[rows] >= t_hit)
            & (tr.speed[rows] < STAND_SPEED_MPS)
            & tr.in_fov[rows]
            & (tr.lane[rows] >= 1)
        ]
        if rows.size == 0:
            continue
        r = int(rows[0])
        t0 = float(tr.t[r])
        out.append(
            Event(
                type="standing_vehicle",
                track_ids=(vid,),
                start_time=t0,
                end_time=_last_seen(tr, [vid], t0),
                x=float(tr.x[r]),
                y=float(tr.y[r]),
                lane_id=plan.road.lane_id(int(tr.lane[r])),
                details={"scenario": plan.kind, "cause": "accident"},
            )
        )
    return out


def _state_at(tr: SimTracks, vid: str, t: float) -> int | None:
    """Row of ``vid`` at time ``t`` (the nearest one), or ``None`` if it is not there."""
    rows = tr.rows_of(vid)
    if rows.size == 0:
        return None
    k = int(np.argmin(np.abs(tr.t[rows] - t)))
    return int(rows[k]) if abs(tr.t[rows[k]] - t) < 0.5 else None


def _last_seen(tr: SimTracks, ids: list[str] | tuple[str, ...], t0: float) -> float:
    """Last time any of ``ids`` is in the field of view (at least ``t0``)."""
    rows = np.concatenate([tr.rows_of(v) for v in ids])
    rows = rows[tr.in_fov[rows]]
    return float(max(t0, tr.t[rows].max())) if rows.size else t0


# --------------------------------------------------------------------------- breakdowns
def _breakdown(plan: ScenarioPlan, tr: SimTracks, inc: dict) -> list[Event]:
    if not inc.get("vehicles"):
        return []
    vid = inc["vehicles"][0]
    t_trigger = recording_time(inc["trigger_time"], plan.rate_hz)
    rows = tr.rows_of(vid)
    rows = rows[(tr.t[rows] >= t_trigger) & (tr.speed[rows] < STAND_SPEED_MPS) & tr.in_fov[rows]]
    if rows.size == 0:
        return []
    r = int(rows[0])
    t0 = float(tr.t[r])
    lane = plan.road.lane_id(int(inc["lane"]))
    standing = "standing_shoulder" if inc["lane"] == 0 else "standing_vehicle"
    end = _last_seen(tr, [vid], t0)
    common = {
        "track_ids": (vid,),
        "start_time": t0,
        "end_time": end,
        "x": float(tr.x[r]),
        "y": float(tr.y[r]),
        "lane_id": lane,
    }
    details = {"scenario": plan.kind, "trigger_time": t_trigger}
    return [
        Event(type="breakdown", details=details, **common),
        Event(type=standing, details=dict(details), **common),
    ]


# --------------------------------------------------------------------------- queues
def _blockers(
    plan: ScenarioPlan, tr: SimTracks, events: list[Event], inc: dict
) -> tuple[np.ndarray, list[PlaceBlocker]]:
    """The rows in which a vehicle blocks the road, and the blocked places (see
    :func:`~roadwatch.sim.queues.queued_mask`): every crashed vehicle from its first collision,
    a broken-down vehicle from its stop, the wrong-way driver; the jam's signal, a closed lane."""
    rows = np.zeros(len(tr.t), dtype=bool)
    for ev in events:
        if ev.type == "accident":
            for c in ev.details["collisions"]:
                for vid in (c["collider"], c["victim"]):
                    r = tr.rows_of(vid)
                    rows[r[tr.t[r] >= c["time"]]] = True
    for part in [inc, *inc.get("parts", ())]:  # a breakdown's log has its stop_x
        if "stop_x" in part and part.get("vehicles") and "trigger_time" in part:
            r = tr.rows_of(part["vehicles"][0])
            t_trigger = recording_time(part["trigger_time"], plan.rate_hz)
            rows[r[(tr.t[r] >= t_trigger) & (tr.speed[r] < STAND_SPEED_MPS)]] = True
    if plan.kind == "wrong_way" and inc.get("vehicles"):
        rows[tr.rows_of(inc["vehicles"][0])] = True
    places = []
    if plan.kind == "jam":
        places.append(PlaceBlocker(plan.road.jam_node_x))
    elif plan.kind == "lane_closure":
        places.append(PlaceBlocker(float(plan.incident["start_x"]), int(plan.incident["lane"])))
    return rows, places


def _slow_rows(tr: SimTracks, vid: str) -> np.ndarray:
    """Rows in which vehicle ``vid`` drives slower than the queue speed in a driving lane."""
    m = np.zeros(len(tr.t), dtype=bool)
    r = tr.rows_of(vid)
    m[r[(tr.speed[r] < QUEUE_SPEED_MPS) & (tr.lane[r] >= 1)]] = True
    return m


def _queued_stops(
    plan: ScenarioPlan, tr: SimTracks, queued: np.ndarray, cause: str = "queue"
) -> list[Event]:
    """A don't-care ``standing_vehicle`` per stretch a vehicle is queued (``queued`` per row) in
    a driving lane in the field of view. ``cause`` ``wrong_way``: the wrong-way driver's own
    stops, face to face with the traffic it waits to move aside (explained by what is ahead of
    it, like a queue)."""
    out = []
    for vid, rows in stop_intervals(tr, queued & tr.in_fov, QUEUED_MERGE_S, QUEUED_MIN_S):
        r = int(rows[np.argmin(tr.speed[rows])])
        out.append(
            Event(
                type="standing_vehicle",
                track_ids=(vid,),
                start_time=float(tr.t[rows[0]]),
                end_time=float(tr.t[rows[-1]]),
                x=float(tr.x[r]),
                y=float(tr.y[r]),
                lane_id=plan.road.lane_id(int(tr.lane[r])),
                details={
                    "scenario": plan.kind,
                    "cause": cause,
                    "dont_care": True,
                    "min_speed_mps": round(float(tr.speed[r]), 3),
                },
            )
        )
    return out


def event_key(ev: Event) -> dict:
    """The reference to a true event written into another's details (the detector's key)."""
    return {"type": ev.type, "start_time": ev.start_time, "track_ids": list(ev.track_ids)}


def _jam_cause(kind: str, events: list[Event]) -> Event | str:
    """What the kind's queue waits for: the first true accident or breakdown, else a word."""
    for t in ("accident", "breakdown"):
        cands = [e for e in events if e.type == t]
        if cands:
            return min(cands, key=lambda e: e.start_time)
    return {"jam": "signal", "lane_closure": "lane_closure"}.get(kind, "unknown")


def _queue_profile(tr: SimTracks, queued: np.ndarray, t0: float, t1: float, hz: int) -> dict:
    """The queued vehicles in the FOV per :data:`QUEUE_SAMPLE_S` from ``t0`` to ``t1``: how many
    wait, the queue's length (m, tail centre to head centre along the road) and its tail."""
    step = max(1, round(QUEUE_SAMPLE_S * hz))
    m = queued & tr.in_fov & (tr.t >= t0) & (tr.t <= t1) & (tr.frame % step == 0)
    rows = np.flatnonzero(m)
    out: dict[str, list] = {"t": [], "waiting": [], "length_m": [], "tail_x": [], "tail_y": []}
    if rows.size == 0:
        return out
    frames, start = np.unique(tr.frame[rows], return_index=True)
    ends = np.r_[start[1:], rows.size]
    for f, a, b in zip(frames, start, ends, strict=True):
        rr = rows[a:b]
        tail, head = int(rr[np.argmin(tr.x[rr])]), int(rr[np.argmax(tr.x[rr])])
        out["t"].append(float(f) / hz)
        out["waiting"].append(int(rr.size))
        out["length_m"].append(round(float(tr.x[head] - tr.x[tail]), 2))
        out["tail_x"].append(round(float(tr.x[tail]), 3))
        out["tail_y"].append(round(float(tr.y[tail]), 3))
    return out


def _jam(plan: ScenarioPlan, tr: SimTracks, queued: np.ndarray, cause: Event | str) -> list[Event]:
    """The queue in the FOV: frames with at least :data:`JAM_MIN_VEHICLES` queued vehicles."""
    m = tr.in_fov & (tr.lane >= 1) & (tr.speed < JAM_SPEED_MPS)
    frames, counts = np.unique(tr.frame[m], return_counts=True)
    jam_frames = frames[counts >= JAM_MIN_VEHICLES]
    if jam_frames.size == 0:
        return []
    times = jam_frames / float(plan.rate_hz)
    breaks = np.flatnonzero(np.diff(times) > JAM_MERGE_S)
    starts = np.concatenate([[0], breaks + 1])
    ends = np.concatenate([breaks, [len(times) - 1]])
    out = []
    for a, b in zip(starts, ends, strict=True):
        t0, t1 = float(times[a]), float(times[b])
        sel = m & (tr.t >= t0) & (tr.t <= t1)
        stood = sel & (tr.speed < STAND_SPEED_MPS)
        first = sel & (tr.frame == jam_frames[a])
        ids = tuple(sorted(set(tr.vid[stood]))) or tuple(sorted(set(tr.vid[sel])))
        details = {
            "scenario": "jam",
            "queued_max": int(counts[counts >= JAM_MIN_VEHICLES].max()),
            "speed_below_mps": round(JAM_SPEED_MPS, 4),
            "cause": cause if isinstance(cause, str) else cause.type,
            "queue": _queue_profile(tr, queued, t0, t1, plan.rate_hz),
        }
        if isinstance(cause, Event):
            details["cause_event"] = event_key(cause)
        out.append(
            Event(
                type="traffic_jam",
                track_ids=ids,
                start_time=t0,
                end_time=t1,
                x=float(tr.x[first].mean()),
                y=float(tr.y[first].mean()),
                details=details,
            )
        )
    return out


# --------------------------------------------------------------------------- speeding
def speeding_events(plan: ScenarioPlan, tr: SimTracks) -> list[Event]:
    """``speeding`` truth: per vehicle on the road in the field of view, each stretch faster than
    the limit plus :data:`SPEEDING_TOLERANCE_KMH` held :data:`SPEEDING_MIN_S`; and, don't-care,
    each stretch faster than :data:`SPEEDING_BAND_KMH` below that threshold (it holds every true
    one: the ragged edges of a true stretch, and the near misses of the threshold). A stretch
    whose top speed is less than :data:`SPEEDING_SURE_KMH` over the threshold is no true one
    (its band stretch is don't-care)."""
    limit = plan.road.speed_limit_kmh + SPEEDING_TOLERANCE_KMH
    kmh = tr.speed * KMH_PER_MPS
    on_road = tr.in_fov & (tr.lane >= 0) & (np.cos(tr.yaw) > 0.0)
    tol = 0.5 / plan.rate_hz  # a run of n frames lasts (n - 1) / rate s
    out = []
    for dont_care, threshold, min_s in (
        (False, limit, SPEEDING_MIN_S - tol),
        (True, limit - SPEEDING_BAND_KMH, 0.0),
    ):
        for vid, rows in stop_intervals(tr, on_road & (kmh > threshold), SPEEDING_MERGE_S, min_s):
            if not dont_care and kmh[rows].max() < limit + SPEEDING_SURE_KMH:
                continue
            r = int(rows[0])
            details = {
                "scenario": plan.kind,
                "limit_kmh": plan.road.speed_limit_kmh,
                "max_speed_kmh": round(float(kmh[rows].max()), 2),
            }
            if dont_care:
                details["dont_care"] = True
            out.append(
                Event(
                    type="speeding",
                    track_ids=(vid,),
                    start_time=float(tr.t[r]),
                    end_time=float(tr.t[rows[-1]]),
                    x=float(tr.x[r]),
                    y=float(tr.y[r]),
                    lane_id=plan.road.lane_id(int(tr.lane[r])),
                    details=details,
                )
            )
    return out


# --------------------------------------------------------------------------- near miss
def pair_ttc(
    tr: SimTracks, leader: str, follower: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(times, bumper gap m, time to collision s) of a leader and its follower.

    Only frames where both are in the same lane with the follower behind (or overlapping) count;
    elsewhere gap and TTC are inf, and TTC is inf where the follower is not closing in.
    """
    rl, rf = tr.rows_of(leader), tr.rows_of(follower)
    _common, il, jf = np.intersect1d(tr.frame[rl], tr.frame[rf], return_indices=True)
    rl, rf = rl[il], rf[jf]
    gap = (tr.front_x[rl] - tr.length[rl]) - tr.front_x[rf]
    closing = tr.speed[rf] - tr.speed[rl]
    following = (tr.lane[rl] == tr.lane[rf]) & (gap > -tr.length[rl] - tr.length[rf])
    with np.errstate(divide="ignore", invalid="ignore"):
        ttc = np.where(following & (closing > 0), gap / closing, np.inf)
    return tr.t[rf], np.where(following, gap, np.inf), ttc


def _in_collision(collisions: list[dict], *vids: str) -> bool:
    return any(c["collider"] in vids or c["victim"] in vids for c in collisions)


def _near_miss(
    plan: ScenarioPlan, tr: SimTracks, inc: dict, log_collisions: list[dict]
) -> list[Event]:
    if len(inc.get("vehicles", ())) != 2:
        return []
    leader, follower = inc["vehicles"]
    t, gap, ttc = pair_ttc(tr, leader, follower)
    below = np.flatnonzero(ttc < NEAR_MISS_TTC_S)
    if below.size == 0 or (gap <= 0).any() or _in_collision(log_collisions, leader, follower):
        return []
    k = int(np.argmin(ttc))
    # the contiguous stretch below the threshold around the minimum
    a = k
    while a > 0 and ttc[a - 1] < NEAR_MISS_TTC_S:
        a -= 1
    b = k
    while b + 1 < len(ttc) and ttc[b + 1] < NEAR_MISS_TTC_S:
        b += 1
    r_l = _state_at(tr, leader, float(t[k]))
    r_f = _state_at(tr, follower, float(t[k]))
    x = 0.5 * (tr.x[r_l] + tr.x[r_f])
    y = 0.5 * (tr.y[r_l] + tr.y[r_f])
    if not (plan.road.fov_start_m <= x <= plan.road.fov_end_m):
        return []
    lane = int(tr.lane[r_f])
    return [
        Event(
            type="near_miss",
            track_ids=(leader, follower),
            start_time=float(t[a]),
            end_time=float(t[b]),
            x=float(x),
            y=float(y),
            lane_id=plan.road.lane_id(lane) if lane >= 0 else None,
            details={
                "scenario": "near_miss",
                "min_ttc_s": round(float(ttc[k]), 4),
                "min_gap_m": round(float(gap.min()), 4),
                "ttc_threshold_s": NEAR_MISS_TTC_S,
                "leader": leader,
                "follower": follower,
            },
        )
    ]


# --------------------------------------------------------------------------- wrong way
def _wrong_way(plan: ScenarioPlan, tr: SimTracks, inc: dict, speed: float) -> list[Event]:
    if not inc.get("vehicles"):
        return []
    vid = inc["vehicles"][0]
    rows = tr.rows_of(vid)
    rows = rows[tr.in_fov[rows]]
    if rows.size == 0:
        return []
    r = int(rows[0])
    return [
        Event(
            type="wrong_way",
            track_ids=(vid,),
            start_time=float(tr.t[r]),
            end_time=float(tr.t[rows[-1]]),
            x=float(tr.x[r]),
            y=float(tr.y[r]),
            lane_id=plan.road.lane_id(int(inc["lane"])),
            details={"scenario": "wrong_way", "speed_mps": speed},
        )
    ]


# --------------------------------------------------------------------------- absent types
def min_ttc_same_lane(tr: SimTracks) -> float:
    """Smallest time to collision (s) of any follower behind its leader in one lane in the FOV."""
    m = tr.in_fov & (tr.lane >= 1) & (np.cos(tr.yaw) > 0)
    rows = np.flatnonzero(m)
    if rows.size < 2:
        return float("inf")
    order = rows[np.lexsort((tr.front_x[rows], tr.lane[rows], tr.frame[rows]))]
    f, ld = order[:-1], order[1:]
    same = (tr.frame[f] == tr.frame[ld]) & (tr.lane[f] == tr.lane[ld])
    f, ld = f[same], ld[same]
    gap = (tr.front_x[ld] - tr.length[ld]) - tr.front_x[f]
    closing = tr.speed[f] - tr.speed[ld]
    ok = (closing > 0) & (gap > 0)
    return float((gap[ok] / closing[ok]).min()) if ok.any() else float("inf")


def unmapped_rows(tr: SimTracks) -> np.ndarray:
    """Rows of vehicles on the roads the lane map leaves out (``unmapped_beside``)."""
    return np.char.startswith(tr.vid.astype(str), UNMAPPED_PREFIX)


def absent_types(plan: ScenarioPlan, tr: SimTracks, collisions: list[dict]) -> tuple[str, ...]:
    """The candidate absent types of the kind that the traffic really lacks, plus never-simulated."""
    fov = tr.in_fov
    driving = fov & (tr.lane >= 1)
    # the stops on an acceleration lane of on_ramp are merge waits
    stops_at = driving & (tr.lane != plan.road.ramp_index) if plan.kind == "on_ramp" else driving
    facts = {
        "accident": not collisions and plan.kind not in CRASH_KINDS,
        "breakdown": plan.kind in ("jam", "lane_closure")
        or not (stops_at & (tr.speed < STAND_SPEED_MPS)).any(),
        "standing_vehicle": not (stops_at & (tr.speed < ABSENT_STANDING_SPEED_MPS)).any(),
        "standing_shoulder": not (
            fov & (tr.lane == 0) & (tr.speed < ABSENT_STANDING_SPEED_MPS)
        ).any(),
        # vehicles on the roads the lane map leaves out (unmapped_beside) drive the other way
        # by right, wherever their boxes are
        "wrong_way": not (fov & (np.cos(tr.yaw) < 0) & ~unmapped_rows(tr)).any(),
        "near_miss": min_ttc_same_lane(tr) >= NEAR_MISS_ABSENT_TTC_S and not collisions,
    }
    slow = driving & (tr.speed < ABSENT_JAM_SPEED_MPS)
    _, per_frame = np.unique(tr.frame[slow], return_counts=True)
    facts["traffic_jam"] = per_frame.size == 0 or int(per_frame.max()) < ABSENT_JAM_VEHICLES
    cands = ABSENT_CANDIDATES[plan.kind]
    return tuple(t for t in cands if facts[t]) + NEVER_SIMULATED
