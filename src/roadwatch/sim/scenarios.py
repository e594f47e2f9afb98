"""Scenario kinds, vehicle types, demand and the seeded plan of each scenario.

A :class:`ScenarioPlan` is everything random about a scenario, drawn once from the seed: traffic
demand, the incident's time, lane, place and driver parameters. The SUMO worker
(:mod:`roadwatch.sim._sumo_worker`) carries the plan out deterministically; SUMO's own random
numbers (departures, driver imperfection) come from its ``--seed``, set from the same seed.

Times in the plan are seconds of *simulation* time (the recording starts after
:data:`WARMUP_S`), distances in m, speeds in m/s, decelerations in m/s².
"""

from __future__ import annotations

import zlib
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from roadwatch.errors import InputError
from roadwatch.scenario import (
    KINDS,
    MAX_DURATION_S,
    MIN_DURATION_S,
    RAMP_KINDS,
    RATES_HZ,
    ROAD_VARIANTS,
)
from roadwatch.sim.network import (
    OPPOSITE_EDGE,
    OPPOSITE_LANES,
    RAMP_EDGE,
    RAMP_PREFIX,
    SLIP_EDGE,
    SLIP_OFFSET_M,
    UNMAPPED_PREFIX,
    RoadSpec,
)

#: Scenario kinds (``roadwatch simulate --kind``) and road variants of the accuracy suite
#: (:func:`road_for`): :mod:`roadwatch.scenario`'s.
#: ``curved``: |radius| log-uniform in this range, m (either way) ...
CURVED_RADIUS_M = (400.0, 3000.0)
#: ... a field of view this long, m (uniform), and any heading.
CURVED_FOV_M = (400.0, 1000.0)
#: Random stream of the road draws (mixed with the seed and the kind).
ROAD_STREAM = 0xBE4D
#: Random stream of the on-ramp's draw (mixed with the seed).
RAMP_STREAM = 0x4A3F
#: Composite kinds: several incidents of the kinds above staged in one SUMO run. They are valid
#: ``--kind`` values but not part of :data:`KINDS` (the accuracy suite's grid).
#: ``crash_and_breakdown``: a breakdown on the hard shoulder early, a rear-end crash later (the
#: bundled demo recording, ``roadwatch demo``).
COMPOSITE_KINDS: dict[str, tuple[str, ...]] = {
    "crash_and_breakdown": ("breakdown_shoulder", "rear_end"),
}
#: Every kind ``roadwatch simulate --kind`` accepts.
ALL_KINDS: tuple[str, ...] = KINDS + tuple(COMPOSITE_KINDS)
#: Kinds whose incident is a crash (or, for a composite, includes one).
CRASH_KINDS: frozenset[str] = frozenset({"rear_end", "pileup", "side_swipe", "crash_and_breakdown"})
#: Sensor frame rates (Hz; the SUMO step is 1 / rate) and recording lengths: those of
#: :mod:`roadwatch.scenario`.
#: s of simulation before the recording starts (the road fills with traffic).
WARMUP_S = 80.0
#: A redraw (attempt k) runs SUMO with seed + k * this.
SUMO_SEED_STRIDE = 1_000_003
#: The incident is triggered this fraction of the recording after its start (uniform) ...
INCIDENT_AT_FRACTION = (0.15, 0.3)
#: The jam's queue head (out of sight) turns red this fraction of the recording after its start
#: (the queue then needs some 20-30 s to grow back into the FOV) ...
JAM_AT_FRACTION = (0.0, 0.1)
#: ... but incidents start at least this many s after the start (short recordings).
INCIDENT_MIN_LEAD_S = 6.0
#: ``crash_and_breakdown``: the breakdown starts this fraction of the recording in, the crash
#: this fraction (uniform), and the vehicle breaks down this fraction along the FOV (downstream
#: of where the crash happens: its leader is picked 20-110 m into the FOV and stops within some
#: 80 m).
COMPOSITE_BREAKDOWN_AT_FRACTION = (0.06, 0.12)
COMPOSITE_CRASH_AT_FRACTION = (0.4, 0.5)
COMPOSITE_BREAKDOWN_STOP_FRACTION = (0.62, 0.85)
#: A composite's part k is drawn as its own kind from seed + k * this.
COMPOSITE_SEED_STRIDE = 7919


#: Kinds simulated with SUMO's sublane model (SL2015, vehicles may share and straddle lanes):
#: the side-swipe needs it, the wrong-way evasion lets blocked cars edge aside. It costs some ten
#: times the run time in queues, so the other kinds use LC2013 with lane changes spread over
#: :data:`LANE_CHANGE_S`.
SUBLANE_KINDS: frozenset[str] = frozenset({"side_swipe", "wrong_way"})
#: ``lane_closure``: the closed stretch begins this fraction along the FOV (uniform) and runs to
#: :data:`CLOSURE_END_BEFORE_M` before the FOV's end (the lane reopens out of sight). SUMO closes
#: it with a row of stopped "barrier" vehicles (:data:`BARRIER_TYPE`, each
#: :data:`BARRIER_LENGTH_M` long), the traffic cones and signs of a work zone: no sensor sees
#: them (they are left out of the tracks), SUMO's drivers merge ahead of them.
CLOSURE_START_FRACTION = (0.35, 0.6)
CLOSURE_END_BEFORE_M = 2.0
BARRIER_LENGTH_M = 20.0
#: m: the gap between two barriers (SUMO's minGap of the vType: no car fits into it).
BARRIER_GAP_M = 2.5
#: s: duration of a lane change without the sublane model.
LANE_CHANGE_S = 3.0
#: SUMO sublane model: lateral speed at most this fraction of the forward speed (a car turns at
#: most atan(0.3) = 17 degrees off its lane while changing lanes; none moves sideways standing),
#: and at most this lateral speed, m/s.
LAT_SPEED_FACTOR = 0.3
MAX_SPEED_LAT_MPS = 1.2


@dataclass(frozen=True)
class VehicleType:
    """A SUMO vType and the contract class and box size (m) its vehicles are reported with."""

    type_id: str
    vclass: str
    cls: str
    length: float
    width: float
    height: float
    max_speed: float  # m/s
    accel: float  # m/s²
    decel: float  # m/s²
    speed_factor: str  # SUMO distribution of the desired speed / speed limit
    share: float  # of the demand

    def xml(self, sublane: bool) -> str:
        """The SUMO ``vType`` element (with the sublane model's parameters when ``sublane``)."""
        lateral = (
            f'latAlignment="center" lcSublane="1.0" maxSpeedLat="{MAX_SPEED_LAT_MPS}" '
            f'lcMaxSpeedLatStanding="0" lcMaxSpeedLatFactor="{LAT_SPEED_FACTOR}"'
            if sublane
            else 'laneChangeModel="LC2013"'
        )
        return (
            f'  <vType id="{self.type_id}" vClass="{self.vclass}" length="{self.length}" '
            f'width="{self.width}" height="{self.height}" maxSpeed="{self.max_speed}" '
            f'accel="{self.accel}" decel="{self.decel}" emergencyDecel="9.0" '
            f'speedFactor="{self.speed_factor}" sigma="0.5" minGap="2.5" tau="1.0" {lateral}/>'
        )


#: The traffic mix (cars, vans, rigid trucks, articulated trucks reported as one TRUCK box).
VEHICLE_TYPES: tuple[VehicleType, ...] = (
    VehicleType(
        "car", "passenger", "CAR", 4.6, 1.85, 1.5, 55.0, 2.6, 4.5, "normc(1.0,0.1,0.7,1.3)", 0.72
    ),
    VehicleType(
        "van", "delivery", "VAN", 5.6, 2.0, 2.4, 45.0, 2.0, 4.5, "normc(0.95,0.08,0.7,1.2)", 0.11
    ),
    VehicleType(
        "truck", "truck", "TRUCK", 10.0, 2.5, 3.5, 25.0, 1.3, 4.0, "normc(1.0,0.03,0.9,1.1)", 0.09
    ),
    VehicleType(
        "semi", "trailer", "TRUCK", 16.5, 2.55, 4.0, 25.0, 1.0, 4.0, "normc(1.0,0.03,0.9,1.1)", 0.08
    ),
)
VEHICLE_TYPE: dict[str, VehicleType] = {t.type_id: t for t in VEHICLE_TYPES}
#: Type of the wrong-way driver (a car on the reverse edge).
WRONG_WAY_TYPE = VehicleType(
    "wrongway", "passenger", "CAR", 4.6, 1.85, 1.5, 55.0, 2.6, 4.5, "1", 0.0
)
#: Type of the work zone's barriers (``lane_closure``; not a vehicle the sensors see).
BARRIER_TYPE = VehicleType(
    "barrier", "custom1", "CAR", BARRIER_LENGTH_M, 2.5, 1.0, 1.0, 1.0, 9.0, "1", 0.0
)

#: Demand per driving lane, vehicles/h (uniform range), by kind.
DEMAND_PER_LANE: dict[str, tuple[float, float]] = {
    "normal": (700.0, 1300.0),
    "jam": (1500.0, 1800.0),
    "pileup": (1400.0, 1700.0),
    "wrong_way": (500.0, 800.0),
    "lane_closure": (1300.0, 1600.0),
    "unmapped_beside": (500.0, 800.0),
    "on_ramp": (1700.0, 1900.0),
    "breakdown_ramp": (1300.0, 1600.0),
}
DEFAULT_DEMAND_PER_LANE = (900.0, 1300.0)
#: The on-ramp kinds (:data:`roadwatch.scenario.RAMP_KINDS`, :attr:`RoadSpec.ramp_end_m`): its acceleration lane starts at the FOV's
#: start and is this long, m (uniform, at most :data:`RAMP_MAX_FOV_FRACTION` of the FOV), and
#: the ramp carries this many vehicles/h. ``on_ramp``: heavy traffic beside the acceleration
#: lane, so its vehicles wait at its end for a gap; ``breakdown_ramp``: one of them breaks down on
#: it, :data:`RAMP_BREAKDOWN_AT` of the way along (uniform), and the others merge past.
RAMP_LENGTH_M = (100.0, 160.0)
RAMP_MAX_FOV_FRACTION = 0.7
RAMP_DEMAND = (900.0, 1200.0)
RAMP_BREAKDOWN_AT = (0.3, 0.7)
#: ``unmapped_beside``: demand of the opposite carriageway per lane and of the slip road,
#: vehicles/h (uniform ranges).
OPPOSITE_DEMAND_PER_LANE = (600.0, 1200.0)
SLIP_DEMAND = (700.0, 1000.0)
#: ``unmapped_beside``: the slip road sweeps across the inner lane's edge once in the FOV, this
#: deep (m inside the edge at the deepest; the issue's finding: 0.4 to 1.6 m), keeping the
#: centreline inside the edge for this many m (15 to 40 m); the sweep starts this fraction along
#: the FOV (against the direction of travel, from its far end). Slip-road vehicles that would
#: meet a vehicle of the inner lane there are left out (see ``drop_unmapped_conflicts``).
SWEEP_DEPTH_M = (0.4, 1.6)
SWEEP_INSIDE_M = (15.0, 40.0)
SWEEP_AT_FRACTION = (0.25, 0.65)
#: s: ``unmapped_beside`` runs SUMO this long past the recording (see ``ScenarioPlan.lookahead_s``).
UNMAPPED_LOOKAHEAD_S = 6.0


@dataclass(frozen=True)
class ScenarioPlan:
    """One scenario, fully drawn: given the same plan SUMO produces the same traffic.

    ``incident`` holds the kind's parameters (see :func:`plan_scenario` for the keys).
    """

    kind: str
    seed: int
    duration_s: float
    rate_hz: int
    road: RoadSpec
    demand_per_lane: float  # vehicles/h
    incident_time: float  # s, simulation time the incident logic starts looking for its vehicles
    incident: dict[str, Any] = field(default_factory=dict, hash=False, compare=False)
    attempt: int = 0  # > 0: a redraw after the incident could not be staged (see simulate)

    @property
    def sumo_seed(self) -> int:
        """SUMO's ``--seed`` (its own random numbers: departures, driver imperfection)."""
        return (self.seed + SUMO_SEED_STRIDE * self.attempt) % (2**31 - 1)

    @property
    def sublane(self) -> bool:
        """Whether SUMO runs its sublane model for this kind (see :data:`SUBLANE_KINDS`)."""
        return self.kind in SUBLANE_KINDS

    @property
    def step_s(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def end_time(self) -> float:
        """Last simulation time of the recording, s."""
        return WARMUP_S + self.duration_s

    @property
    def lookahead_s(self) -> float:
        """s SUMO runs past the recording (``unmapped_beside``: :data:`UNMAPPED_LOOKAHEAD_S`,
        to see the slip-road vehicles that would meet inner-lane traffic just after the end)."""
        return UNMAPPED_LOOKAHEAD_S if self.kind == "unmapped_beside" else 0.0

    @property
    def sumo_end_time(self) -> float:
        """Last simulation time SUMO runs to, s."""
        return self.end_time + self.lookahead_s

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["road"] = asdict(self.road)
        return out


def road_for(variant: str, kind: str, seed: int, n_lanes: int = 3) -> RoadSpec:
    """The road of a suite scenario: ``straight`` the default road, ``curved`` a bend drawn
    from ``kind`` and ``seed`` (radius :data:`CURVED_RADIUS_M` either way, rounded to 10 m; any
    heading, to 0.1 degree; FOV length :data:`CURVED_FOV_M`, to 10 m). Unknown variant:
    :class:`InputError`."""
    if variant == "straight":
        return RoadSpec(n_lanes=n_lanes)
    if variant != "curved":
        raise InputError(
            f"unknown road {variant!r} (expected one of {', '.join(ROAD_VARIANTS)})", field="road"
        )
    entropy = [int(seed), ROAD_STREAM, zlib.crc32(kind.encode())]
    rng = np.random.default_rng(np.random.SeedSequence(entropy))
    lo, hi = np.log(CURVED_RADIUS_M)
    radius = float(np.round(np.exp(rng.uniform(lo, hi)), -1)) * float(rng.choice([-1.0, 1.0]))
    heading = float(np.round(rng.uniform(-180.0, 180.0), 1))
    fov = float(np.round(rng.uniform(*CURVED_FOV_M), -1))
    return RoadSpec.with_fov(fov, n_lanes=n_lanes, radius_m=radius, heading_deg=heading)


def recording_time(sim_time: float, rate_hz: int) -> float:
    """Simulation time (s) -> recording clock (s), snapped to the frame grid of ``rate_hz``."""
    return round((float(sim_time) - WARMUP_S) * rate_hz) / float(rate_hz)


def validate_request(kind: str, duration_s: float, rate_hz: float) -> None:
    """Bad scenario requests raise :class:`InputError` naming the option."""
    if kind not in ALL_KINDS:
        raise InputError(
            f"unknown scenario kind {kind!r} (expected one of {', '.join(ALL_KINDS)})", field="kind"
        )
    if not np.isfinite(duration_s) or not MIN_DURATION_S <= duration_s <= MAX_DURATION_S:
        raise InputError(
            f"duration must be {MIN_DURATION_S:g}..{MAX_DURATION_S:g} s, got {duration_s!r}",
            field="duration",
        )
    if rate_hz not in RATES_HZ:
        raise InputError(
            f"rate must be one of {', '.join(map(str, RATES_HZ))} Hz, got {rate_hz!r}", field="hz"
        )


def plan_scenario(
    kind: str,
    seed: int,
    duration_s: float,
    rate_hz: int = 10,
    road: RoadSpec | None = None,
    attempt: int = 0,
) -> ScenarioPlan:
    """Draw a scenario from ``seed``.

    Incident keys (all kinds that have one): ``lane`` (SUMO lane index of the incident, 1 = right
    driving lane), and per kind —
    ``rear_end``/``pileup``: ``leader_decel`` m/s² (the abrupt stop), ``reaction_s`` (the
    follower(s) keep their speed this long), ``follower_decel`` m/s², ``followers`` (count);
    ``side_swipe``: ``direction`` (+1: the changer moves left, -1 right);
    ``breakdown_*``: ``stop_x`` m (where the vehicle comes to rest);
    ``jam``: ``red_s``/``green_s`` of the queue head's signal cycle;
    ``near_miss``: ``leader_decel``, ``leader_end_ratio`` (speed after braking / before),
    ``min_gap`` m (the follower's closest approach), ``rel_decel`` m/s² (the follower brakes at the
    last moment: when it must shed its closing speed at this deceleration relative to the leader);
    ``wrong_way``: ``speed`` m/s of the wrong-way driver;
    ``lane_closure``: ``start_x``/``end_x`` m of the closed stretch of lane ``lane`` (closed from
    before the recording starts);
    ``unmapped_beside``: ``opposite_per_lane`` and ``slip`` vehicles/h on the unmapped roads,
    ``sweeps`` (``x`` m where the slip road's sweep starts, ``depth`` m inside the inner lane's
    edge at its deepest, ``width`` m its extent along the road, ``inside_m`` how long its
    centreline stays inside the edge; see :func:`roadwatch.sim.network.slip_shape`);
    composite kinds (:data:`COMPOSITE_KINDS`): ``parts``, one dict per incident with ``kind``,
    ``incident_time`` and ``incident`` (that kind's keys), and ``incident_time`` is the first.
    """
    validate_request(kind, duration_s, rate_hz)
    road = road or RoadSpec()
    if kind in RAMP_KINDS:
        road = _with_ramp(road, seed)
    if kind in COMPOSITE_KINDS:
        return _plan_composite(kind, seed, duration_s, rate_hz, road, attempt)
    entropy = [int(seed), 0x5105] + ([int(attempt)] if attempt else [])
    rng = np.random.default_rng(np.random.SeedSequence(entropy))
    lo, hi = DEMAND_PER_LANE.get(kind, DEFAULT_DEMAND_PER_LANE)
    demand = float(np.round(rng.uniform(lo, hi), 1))
    frac = JAM_AT_FRACTION if kind == "jam" else INCIDENT_AT_FRACTION
    lead = max(INCIDENT_MIN_LEAD_S, float(rng.uniform(*frac)) * duration_s)
    incident_time = float(np.round(WARMUP_S + lead, 1))
    lane = int(rng.integers(1, road.n_lanes + 1))
    inc: dict[str, Any] = {"lane": lane}
    fov_len = road.fov_end_m - road.fov_start_m
    if kind in ("rear_end", "pileup"):
        inc.update(
            leader_decel=round(float(rng.uniform(7.0, 9.0)), 2),
            reaction_s=round(float(rng.uniform(1.2, 2.0)), 2),
            follower_decel=round(float(rng.uniform(2.5, 4.0)), 2),
            followers=1 if kind == "rear_end" else int(rng.integers(2, 5)),
        )
    elif kind == "side_swipe":
        direction = int(rng.choice([-1, 1]))
        if lane == road.n_lanes:
            direction = -1
        elif lane == 1:
            direction = 1
        inc.update(direction=direction)
    elif kind in ("breakdown_shoulder", "breakdown_lane"):
        inc.update(stop_x=round(float(road.fov_start_m + rng.uniform(0.3, 0.7) * fov_len), 1))
        if kind == "breakdown_shoulder":
            inc["lane"] = 0
    elif kind == "jam":
        inc.update(
            red_s=round(float(rng.uniform(45.0, 70.0)), 1),
            green_s=round(float(rng.uniform(6.0, 12.0)), 1),
        )
    elif kind == "near_miss":
        inc.update(
            leader_decel=round(float(rng.uniform(4.5, 6.0)), 2),
            leader_end_ratio=round(float(rng.uniform(0.3, 0.6)), 2),
            min_gap=round(float(rng.uniform(0.8, 1.5)), 2),
            rel_decel=round(float(rng.uniform(2.5, 3.5)), 2),
        )
    elif kind == "wrong_way":
        inc.update(lane=road.n_lanes, speed=round(float(rng.uniform(15.0, 25.0)), 2))
    elif kind == "lane_closure":
        start = road.fov_start_m + float(rng.uniform(*CLOSURE_START_FRACTION)) * fov_len
        inc.update(start_x=round(start, 1), end_x=round(road.fov_end_m - CLOSURE_END_BEFORE_M, 1))
        incident_time = WARMUP_S
    elif kind == "unmapped_beside":
        inc = _plan_beside(rng, road)
    if kind in RAMP_KINDS:
        inc = {"lane": road.ramp_index, "ramp": round(float(rng.uniform(*RAMP_DEMAND)), 1)}
        if kind == "breakdown_ramp":
            along = float(rng.uniform(*RAMP_BREAKDOWN_AT))
            inc["stop_x"] = round(
                road.fov_start_m + along * (road.ramp_end_m - road.fov_start_m), 1
            )
    if kind == "normal":
        inc = {}
    return ScenarioPlan(
        kind=kind,
        seed=int(seed),
        attempt=int(attempt),
        duration_s=float(duration_s),
        rate_hz=int(rate_hz),
        road=road,
        demand_per_lane=demand,
        incident_time=incident_time,
        incident=inc,
    )


def _with_ramp(road: RoadSpec, seed: int) -> RoadSpec:
    """``road`` with an on-ramp whose acceleration lane's length is drawn from ``seed``."""
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), RAMP_STREAM]))
    longest = min(RAMP_LENGTH_M[1], RAMP_MAX_FOV_FRACTION * road.fov_length_m)
    length = float(rng.uniform(min(RAMP_LENGTH_M[0], longest), longest))
    return replace(road, ramp_end_m=round(road.fov_start_m + length, 1))


def _plan_beside(rng: np.random.Generator, road: RoadSpec) -> dict[str, Any]:
    """The unmapped roads' demand and the slip road's sweep across the inner lane's edge."""
    depth = float(rng.uniform(*SWEEP_DEPTH_M))
    inside = float(rng.uniform(*SWEEP_INSIDE_M))
    # a raised cosine from SLIP_OFFSET_M outside the edge to depth inside: the centreline is
    # inside over the fraction 1 - arccos(1 - 2 c) / pi of its width, c = offset / (offset + depth)
    level = SLIP_OFFSET_M / (SLIP_OFFSET_M + depth)
    width = inside / (1.0 - float(np.arccos(1.0 - 2.0 * level)) / np.pi)
    x = road.fov_end_m - float(rng.uniform(*SWEEP_AT_FRACTION)) * road.fov_length_m
    sweep = {
        "x": round(x, 1),
        "depth": round(depth, 3),
        "width": round(width, 2),
        "inside_m": round(inside, 2),
    }
    return {
        "opposite_per_lane": float(np.round(rng.uniform(*OPPOSITE_DEMAND_PER_LANE), 1)),
        "slip": float(np.round(rng.uniform(*SLIP_DEMAND), 1)),
        "sweeps": [sweep],
    }


def _plan_composite(
    kind: str, seed: int, duration_s: float, rate_hz: int, road: RoadSpec, attempt: int
) -> ScenarioPlan:
    """A composite kind: each part drawn as its own kind, then placed in time (and space)."""
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0xC0B1, int(attempt)]))
    lo, hi = DEFAULT_DEMAND_PER_LANE
    demand = float(np.round(rng.uniform(lo, hi), 1))
    fractions = {"breakdown_shoulder": COMPOSITE_BREAKDOWN_AT_FRACTION}
    parts: list[dict[str, Any]] = []
    for k, part_kind in enumerate(COMPOSITE_KINDS[kind]):
        sub = plan_scenario(
            part_kind, seed + k * COMPOSITE_SEED_STRIDE, duration_s, rate_hz, road, attempt
        )
        frac = fractions.get(part_kind, COMPOSITE_CRASH_AT_FRACTION)
        lead = max(INCIDENT_MIN_LEAD_S, float(rng.uniform(*frac)) * duration_s)
        inc = dict(sub.incident)
        if part_kind == "breakdown_shoulder":
            f = float(rng.uniform(*COMPOSITE_BREAKDOWN_STOP_FRACTION))
            inc["stop_x"] = round(road.fov_start_m + f * (road.fov_end_m - road.fov_start_m), 1)
        parts.append(
            {
                "kind": part_kind,
                "incident_time": float(np.round(WARMUP_S + lead, 1)),
                "incident": inc,
            }
        )
    return ScenarioPlan(
        kind=kind,
        seed=int(seed),
        attempt=int(attempt),
        duration_s=float(duration_s),
        rate_hz=int(rate_hz),
        road=road,
        demand_per_lane=demand,
        incident_time=min(p["incident_time"] for p in parts),
        incident={"parts": parts},
    )


def routes_xml(plan: ScenarioPlan) -> str:
    """SUMO routes: the vTypes and one Poisson flow (exponential headways) per vehicle type."""
    edges = " ".join(plan.road.edge_ids)
    total = plan.demand_per_lane * plan.road.n_lanes / 3600.0  # vehicles/s
    lines = ["<routes>"]
    lines += [t.xml(plan.sublane) for t in VEHICLE_TYPES]
    if plan.kind == "wrong_way":
        lines.append(WRONG_WAY_TYPE.xml(plan.sublane))
        lines.append('  <route id="ww_route" edges="ww"/>')
    if plan.kind == "lane_closure":
        lines.append(BARRIER_TYPE.xml(plan.sublane))
        lines.append('  <route id="closure_route" edges="fov"/>')
    lines.append(f'  <route id="main" edges="{edges}"/>')
    flows = [("", "main", total)]
    if plan.kind == "unmapped_beside":
        lines.append(f'  <route id="opp_route" edges="{OPPOSITE_EDGE}"/>')
        lines.append(f'  <route id="slip_route" edges="{SLIP_EDGE}"/>')
        opp = plan.incident["opposite_per_lane"] * OPPOSITE_LANES / 3600.0
        flows += [
            (f"{UNMAPPED_PREFIX}opp_", "opp_route", opp),
            (f"{UNMAPPED_PREFIX}slip_", "slip_route", plan.incident["slip"] / 3600.0),
        ]
    if plan.kind in RAMP_KINDS:
        ramp_edges = " ".join((RAMP_EDGE, *plan.road.edge_ids[1:]))
        lines.append(f'  <route id="ramp_route" edges="{ramp_edges}"/>')
        flows.append((RAMP_PREFIX, "ramp_route", plan.incident["ramp"] / 3600.0))
    for prefix, route, per_s in flows:
        for t in VEHICLE_TYPES:
            rate = per_s * t.share  # vehicles/s
            lines.append(
                f'  <flow id="{prefix}{t.type_id}" type="{t.type_id}" route="{route}" begin="0" '
                f'end="{plan.end_time:.1f}" period="exp({rate:.6f})" departLane="random" '
                f'departSpeed="max" departPos="base"/>'
            )
    lines.append("</routes>")
    return "\n".join(lines) + "\n"
