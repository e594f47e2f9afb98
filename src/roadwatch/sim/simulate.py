"""One simulated scenario end to end: plan → SUMO → tracks in the FOV → truth → noise.

:func:`simulate` returns a :class:`Scenario` in memory (recording, lane map, truth events with
the output's track ids, metadata); :func:`roadwatch.sim.export.write_scenario` writes it.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from roadwatch.events import Event
from roadwatch.recording import Recording
from roadwatch.road.lanes import LaneMap
from roadwatch.scenario import ScenarioMeta
from roadwatch.sim.geometry import Bend
from roadwatch.sim.network import UNMAPPED_PREFIX, RoadSpec
from roadwatch.sim.noise import IdMap, NoiseParams, apply_noise, noise_params
from roadwatch.sim.run import run_plan
from roadwatch.sim.scenarios import CRASH_KINDS, ScenarioPlan, plan_scenario
from roadwatch.sim.tracks import SimTracks, bend_tracks, drop_unmapped_conflicts, sim_tracks
from roadwatch.sim.truth import Truth, build_truth

#: s: truth ids are the output ids a vehicle has from this long before the event's start ...
ID_LOOKBACK_S = 2.0
#: A scenario whose incident could not be staged (no suitable vehicles, the crash happened out of
#: sight, an unplanned collision) is redrawn from the same seed, at most this many times.
MAX_ATTEMPTS = 4
#: m: a vehicle on an unmapped road (``unmapped_beside``) whose box comes this close to one on
#: the carriageway is left out of the scenario (SUMO lets them pass through each other).
UNMAPPED_CLEARANCE_M = 0.5
#: Event types each kind must show (in the field of view).
REQUIRED_TYPES: dict[str, frozenset[str]] = {
    "normal": frozenset(),
    "rear_end": frozenset({"accident"}),
    "pileup": frozenset({"accident"}),
    "side_swipe": frozenset({"accident"}),
    "breakdown_shoulder": frozenset({"breakdown", "standing_shoulder"}),
    "breakdown_lane": frozenset({"breakdown", "standing_vehicle"}),
    "jam": frozenset({"traffic_jam"}),
    "near_miss": frozenset({"near_miss"}),
    "wrong_way": frozenset({"wrong_way"}),
    "crash_and_breakdown": frozenset({"accident", "breakdown", "standing_shoulder"}),
    "lane_closure": frozenset({"traffic_jam"}),
    "unmapped_beside": frozenset(),
    "on_ramp": frozenset(),
    "breakdown_ramp": frozenset({"breakdown", "standing_vehicle"}),
}
#: Vehicles a pile-up involves at least.
PILEUP_MIN_VEHICLES = 3


def staging_problem(kind: str, events: tuple[Event, ...]) -> str | None:
    """Why the truth does not show what ``kind`` promises (``None``: it does).

    Crash kinds need their accident, the others must show their events and no accident at all.
    """
    types = {e.type for e in events if not e.details.get("dont_care")}
    missing = REQUIRED_TYPES[kind] - types
    if missing:
        return f"no {', '.join(sorted(missing))} in the field of view"
    if kind not in CRASH_KINDS and "accident" in types:
        return "an unplanned collision in the field of view"
    if kind == "pileup" and max(len(e.track_ids) for e in events if e.type == "accident") < (
        PILEUP_MIN_VEHICLES
    ):
        return f"fewer than {PILEUP_MIN_VEHICLES} vehicles in the pile-up"
    if kind == "crash_and_breakdown":
        broken = {v for e in events if e.type == "breakdown" for v in e.track_ids}
        if any(broken & set(e.track_ids) for e in events if e.type == "accident"):
            return "the broken-down vehicle is in the accident"
    return None


@dataclass(frozen=True)
class Scenario:
    """A generated scenario: what the sensors delivered and what really happened."""

    plan: ScenarioPlan
    recording: Recording
    lanes: LaneMap
    events: tuple[Event, ...]
    meta: ScenarioMeta
    tracks: SimTracks = field(repr=False)  # on the bent road (lane, in_fov, front_x: SUMO's)
    id_map: IdMap = field(repr=False)
    sumo_log: dict = field(repr=False, default_factory=dict)


def map_event_ids(event: Event, id_map: IdMap) -> Event:
    """The event with its SUMO ids replaced by the output ids seen during it.

    A vehicle's ids are those with detections from :data:`ID_LOOKBACK_S` before the start to the
    end of the event (after ID switches a vehicle may have several).
    """
    ids: list[str] = []
    for sid in event.track_ids:
        for oid in id_map.ids_of(sid, event.start_time - ID_LOOKBACK_S, event.end_time):
            if oid not in ids:
                ids.append(oid)
    details = dict(event.details)
    details["source_ids"] = list(event.track_ids)
    return event.with_(track_ids=tuple(ids), details=details)


def relink_causes(sumo_events: tuple[Event, ...], events: tuple[Event, ...]) -> tuple[Event, ...]:
    """``events`` (the output's ids) with each ``details.cause_event`` naming its cause by the
    output's ids too (``sumo_events``: the same events with SUMO ids, in the same order)."""
    by_key = {(e.type, e.start_time, tuple(e.track_ids)): k for k, e in enumerate(sumo_events)}
    out = []
    for ev in events:
        key = ev.details.get("cause_event")
        k = (
            None
            if key is None
            else by_key.get((key["type"], key["start_time"], tuple(key["track_ids"])))
        )
        if k is not None:
            cause = events[k]
            ref = {"type": cause.type, "start_time": cause.start_time,
                   "track_ids": list(cause.track_ids)}  # fmt: skip
            ev = ev.with_(details={**ev.details, "cause_event": ref})
        out.append(ev)
    return tuple(out)


def bend_event(event: Event, bend: Bend | None) -> Event:
    """The truth event's place, and its queue's tails (``details.queue``), on the bent road
    (``None``: unchanged). Lengths along the road stay as they are."""
    if bend is None:
        return event
    x, y = bend.points(event.x, event.y)
    queue = event.details.get("queue")
    if not queue or not queue.get("tail_x"):
        return event.with_(x=float(x), y=float(y))
    tx, ty = bend.points(np.asarray(queue["tail_x"]), np.asarray(queue["tail_y"]))
    bent = {**queue, "tail_x": np.round(tx, 3).tolist(), "tail_y": np.round(ty, 3).tolist()}
    return event.with_(x=float(x), y=float(y), details={**event.details, "queue": bent})


def simulate(
    kind: str,
    seed: int = 0,
    duration_s: float = 120.0,
    rate_hz: int = 10,
    noise: str | NoiseParams = "clean",
    road: RoadSpec | None = None,
) -> Scenario:
    """Generate one scenario (SUMO must be installed: the ``sim`` extra).

    Bad requests (unknown kind or noise level, duration outside 30..3600 s, rate other than
    10/25 Hz) raise :class:`~roadwatch.errors.InputError`.
    """
    params = noise_params(noise)
    return with_noise(stage(kind, seed, duration_s, rate_hz, road), noise, params)


@dataclass(frozen=True)
class Staged:
    """A scenario before the noise: the plan SUMO ran, the tracks on the (bent) road, the truth
    (SUMO ids, places on the bent road) and SUMO's log. :func:`with_noise` finishes it, so that
    one SUMO run can serve every noise level."""

    plan: ScenarioPlan
    tracks: SimTracks
    truth: Truth
    log: dict


def stage(
    kind: str,
    seed: int = 0,
    duration_s: float = 120.0,
    rate_hz: int = 10,
    road: RoadSpec | None = None,
) -> Staged:
    """Run SUMO (redrawing up to :data:`MAX_ATTEMPTS` times) and build the truth; the tracks and
    the truth's places are bent onto the road (:mod:`roadwatch.sim.geometry`) after the truth is
    built in SUMO's straight frame."""
    problems: list[str] = []
    for attempt in range(MAX_ATTEMPTS):
        plan = plan_scenario(kind, seed, duration_s, rate_hz, road, attempt=attempt)
        out = run_plan(plan)
        log = out.log
        problem = log.get("incident", {}).get("failed")
        if problem is None:
            tracks = sim_tracks(out.fcd, plan, log["collisions"], plan.lookahead_s)
            tracks, dropped = drop_unmapped_conflicts(
                tracks, UNMAPPED_PREFIX, plan.road.total_width_m, UNMAPPED_CLEARANCE_M
            )
            if plan.lookahead_s:  # the lookahead only served to find the conflicts
                tracks = tracks.where(tracks.frame < round(plan.duration_s * plan.rate_hz))
            truth = build_truth(plan, tracks, log)
            if dropped:
                truth = replace(truth, counts={**truth.counts, "unmapped_dropped": dropped})
            problem = staging_problem(kind, truth.events)
        if problem is None:
            break
        problems.append(f"attempt {attempt}: {problem}")
    else:
        raise RuntimeError(
            f"scenario {kind} seed {seed}: could not stage it in {MAX_ATTEMPTS} attempts ("
            + "; ".join(problems)
            + ")"
        )
    bend = plan.road.bend
    events = tuple(bend_event(e, bend) for e in truth.events)
    return Staged(plan, bend_tracks(tracks, bend), replace(truth, events=events), log)


def with_noise(staged: Staged, noise: str | NoiseParams, params: NoiseParams) -> Scenario:
    """The staged scenario as the sensors deliver it under ``params`` (named ``noise``)."""
    plan, tracks, truth, log = staged.plan, staged.tracks, staged.truth, staged.log
    kind, seed, duration_s, rate_hz = plan.kind, plan.seed, plan.duration_s, plan.rate_hz
    clean = tracks.to_recording(source=f"<sim {kind} seed {seed}>")
    noisy = apply_noise(clean, params, seed)
    events = relink_causes(
        truth.events, tuple(map_event_ids(e, noisy.id_map) for e in truth.events)
    )
    rec = noisy.recording
    counts = {
        "vehicles": len(set(tracks.vid.tolist())),
        "vehicles_in_fov": int(clean.n_tracks),
        "tracks": int(rec.n_tracks),
        "detections": int(rec.n_rows),
        "frames": int(rec.n_frames),
        "events": len(events),
        "attempts": plan.attempt + 1,
        **truth.counts,
        **noisy.counts,
    }
    meta = ScenarioMeta(
        kind=kind,
        duration_s=float(duration_s),
        seed=int(seed),
        rate_hz=float(rate_hz),
        noise=noise if isinstance(noise, str) else "custom",
        absent_types=truth.absent_types,
        counts=counts,
        extra={} if plan.road.is_default_geometry else {"road": plan.road.geometry_dict()},
    )
    return Scenario(
        plan=plan,
        recording=rec,
        lanes=plan.road.lane_map(),
        events=events,
        meta=meta,
        tracks=tracks,
        id_map=noisy.id_map,
        sumo_log=log,
    )
