"""The composite kind ``crash_and_breakdown``: a shoulder breakdown and a rear-end crash in one
SUMO run (the bundled demo recording). Planning tests run everywhere; the SUMO tests skip
without ``roadwatch[sim]``."""

from __future__ import annotations

import numpy as np
import pytest

from roadwatch.sim.network import RoadSpec
from roadwatch.sim.run import sumo_available
from roadwatch.sim.scenarios import (
    ALL_KINDS,
    COMPOSITE_BREAKDOWN_AT_FRACTION,
    KINDS,
    WARMUP_S,
    plan_scenario,
    validate_request,
)

KIND = "crash_and_breakdown"
DURATION_S = 90.0
SEED = 1
needs_sumo = pytest.mark.skipif(
    not sumo_available(), reason="SUMO (roadwatch[sim]) is not installed"
)


def test_composite_is_a_kind_but_not_in_the_suite_grid():
    validate_request(KIND, DURATION_S, 10)  # accepted by roadwatch simulate
    assert KIND in ALL_KINDS and KIND not in KINDS
    from roadwatch.evaluate.suite import DEFAULT_SPEC, SIM_KINDS

    assert KIND not in SIM_KINDS and KIND not in DEFAULT_SPEC.kinds


@pytest.mark.parametrize("seed", [0, 1, 7])
def test_plan_places_the_breakdown_before_and_downstream_of_the_crash(seed):
    plan = plan_scenario(KIND, seed, DURATION_S, 10)
    assert plan == plan_scenario(KIND, seed, DURATION_S, 10)  # deterministic
    assert plan.to_dict() == plan_scenario(KIND, seed, DURATION_S, 10).to_dict()
    bd, crash = plan.incident["parts"]
    assert (bd["kind"], crash["kind"]) == ("breakdown_shoulder", "rear_end")
    lo, hi = COMPOSITE_BREAKDOWN_AT_FRACTION
    # 6..12 % of 90 s is 5.4..10.8 s, raised to the 6 s minimum lead
    assert WARMUP_S + max(6.0, lo * DURATION_S) - 0.05 <= bd["incident_time"]
    assert bd["incident_time"] <= WARMUP_S + hi * DURATION_S + 0.05
    # 40..50 % of 90 s: 36..45 s
    assert WARMUP_S + 36.0 - 0.05 <= crash["incident_time"] <= WARMUP_S + 45.0 + 0.05
    assert plan.incident_time == bd["incident_time"]
    # the shoulder (SUMO lane 0), 62..85 % along the 400 m FOV: x in 1248..1340 m
    assert bd["incident"]["lane"] == 0
    assert 1248.0 - 0.05 <= bd["incident"]["stop_x"] <= 1340.0 + 0.05
    assert crash["incident"]["followers"] == 1
    assert 7.0 <= crash["incident"]["leader_decel"] <= 9.0
    assert plan.attempt == 0 and plan_scenario(KIND, seed, DURATION_S, 10, attempt=1) != plan


def test_plan_with_two_lanes():
    plan = plan_scenario(KIND, 3, DURATION_S, 10, RoadSpec(n_lanes=2))
    assert 1 <= plan.incident["parts"][1]["incident"]["lane"] <= 2


_cache: dict[str, object] = {}


def scenario():
    if "sc" not in _cache:
        from roadwatch.sim.simulate import simulate

        _cache["sc"] = simulate(KIND, SEED, DURATION_S, 10, "clean")
    return _cache["sc"]


def cared(events):
    """The truth events a detector must report: not don't-care (queued vehicles, the band
    around the speeding threshold), and not speeding (every kind's traffic has some)."""
    return [e for e in events if not e.details.get("dont_care") and e.type != "speeding"]


def only(events, type_):
    found = [e for e in cared(events) if e.type == type_]
    assert len(found) == 1, [e.type for e in events]
    return found[0]


def rows_of(rec, track_id: str) -> np.ndarray:
    i = int(np.flatnonzero(rec.track_names == track_id)[0])
    return np.arange(rec.track_slice(i).start, rec.track_slice(i).stop)


@needs_sumo
def test_truth_is_both_incidents():
    sc = scenario()
    incidents = [e for e in cared(sc.events) if e.type != "standing_vehicle"]
    assert sorted(e.type for e in incidents) == ["accident", "breakdown", "standing_shoulder"]
    # the other truth events are the crash's wrecks standing in their lanes
    wrecks = [e for e in cared(sc.events) if e.type == "standing_vehicle"]
    acc_ids = set(only(sc.events, "accident").track_ids)
    assert wrecks and all(e.details["cause"] == "accident" for e in wrecks)
    assert all(set(e.track_ids) <= acc_ids for e in wrecks)
    assert sc.meta.kind == KIND
    assert "wrong_way" in sc.meta.absent_types and "accident" not in sc.meta.absent_types
    acc, bd = only(sc.events, "accident"), only(sc.events, "breakdown")
    # the breakdown comes first and stands downstream of the crash, on a different spot
    assert bd.start_time < acc.start_time
    assert bd.x - acc.x > 30.0
    assert not set(bd.track_ids) & set(acc.track_ids)
    road = sc.plan.road
    for e in (acc, bd):
        assert road.fov_start_m <= e.x <= road.fov_end_m


@needs_sumo
def test_broken_down_vehicle_stands_on_the_shoulder_for_30_s():
    sc = scenario()
    bd, st = only(sc.events, "breakdown"), only(sc.events, "standing_shoulder")
    assert (bd.track_ids, bd.start_time, bd.end_time) == (st.track_ids, st.start_time, st.end_time)
    assert bd.lane_id == "shoulder"
    assert bd.end_time - bd.start_time >= 30.0
    rec = sc.recording
    (vid,) = bd.track_ids  # clean: one id per vehicle
    rows = rows_of(rec, vid)
    rows = rows[rec.timestamp[rows] >= bd.start_time]
    assert rec.timestamp[rows[-1]] - rec.timestamp[rows[0]] >= 30.0
    assert np.hypot(rec.vx[rows], rec.vy[rows]).max() < 0.1
    # on the 3.5 m shoulder: the box centre between y = 0 and 3.5, the box inside it
    half = 0.5 * rec.width[rows]
    assert (rec.y[rows] - half >= 0.0).all() and (rec.y[rows] + half <= 3.5).all()
    assert np.ptp(rec.x[rows]) < 0.1


@needs_sumo
def test_crash_vehicles_stand_afterwards():
    sc = scenario()
    acc = only(sc.events, "accident")
    assert acc.lane_id in {"1", "2", "3"}
    (impact,) = acc.details["collisions"]
    assert impact["sumo_type"] == "collision"  # a rear-end impact
    assert impact["collider_speed_mps"] > impact["victim_speed_mps"]
    rec = sc.recording
    # a wreck slides at 8 m/s² from at most 55 m/s: at rest 55 / 8 = 6.9 s after the impact
    settled = acc.start_time + 55.0 / 8.0 + 1.25
    assert acc.end_time - settled > 10.0
    assert len(acc.track_ids) == 2
    for vid in acc.track_ids:
        rows = rows_of(rec, vid)
        rows = rows[rec.timestamp[rows] >= settled]
        assert rec.timestamp[rows[-1]] >= acc.end_time - 0.05
        assert np.hypot(rec.vx[rows], rec.vy[rows]).max() < 0.1
        assert np.ptp(rec.x[rows]) < 0.1 and np.ptp(rec.y[rows]) < 0.1
