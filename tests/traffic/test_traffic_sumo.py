"""The virtual detector against SUMO's own E1 induction loops on the same run: a 5-minute
free-flow scenario, loops on the three lanes at x = 1200 m, 60-s intervals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from roadwatch.config import load_config
from roadwatch.recording import Recording
from roadwatch.sim.noise import apply_noise
from roadwatch.sim.run import run_plan, sumo_available
from roadwatch.sim.scenarios import WARMUP_S, plan_scenario
from roadwatch.sim.tracks import sim_tracks
from roadwatch.traffic.detectors import VirtualDetector, detector_crossings, lane_statistics
from roadwatch.traffic.tables import traffic_rows

pytestmark = [
    pytest.mark.sim,
    pytest.mark.skipif(not sumo_available(), reason="needs the 'sim' extra (SUMO, libsumo)"),
]
LOOP_X = 1200.0


@pytest.fixture(scope="module")
def run():
    plan = plan_scenario("normal", 3, 300.0, 10)
    return plan, run_plan(plan, loops=(LOOP_X,), loop_period_s=60.0)


def test_counts_and_speeds_match_sumo_loops(run):
    plan, out = run
    f = out.fcd
    x = f.column("vehicle_x").to_numpy(zero_copy_only=False)
    y = f.column("vehicle_y").to_numpy(zero_copy_only=False)
    ok = np.isfinite(x) & np.isfinite(y)  # rows of vehicles not yet inserted
    rec = Recording.from_columns(
        f.column("timestep_time").to_numpy()[ok],
        np.array(f.column("vehicle_id").to_pylist(), dtype=object)[ok].astype(str),
        x[ok],
        y[ok],
    )
    lanes = plan.road.straight_lane_map()
    det = VirtualDetector("loops", LOOP_X, plan.road.lane_centre_y(2))
    ours = {
        (r.lane_id, r.start_s): r
        for r in lane_statistics(
            detector_crossings(rec, lanes, det), lanes, interval_s=60.0, t0=0.0
        )
    }
    assert len(out.loops) >= 3 * 5
    off, total = 0, 0
    for e in out.loops:
        r = ours.get((e.lane_id, e.begin))
        n = 0 if r is None else r.vehicles
        # SUMO counts a vehicle when it has passed, the trajectories when the front crosses:
        # a vehicle at an interval boundary may fall on either side
        assert abs(n - e.vehicles) <= 1, (e, n)
        off += abs(n - e.vehicles)
        total += e.vehicles
        if e.vehicles >= 3 and n == e.vehicles:
            assert r.time_mean_speed_kmh == pytest.approx(e.speed_mps * 3.6, abs=1.0)
            assert r.space_mean_speed_kmh == pytest.approx(e.harmonic_speed_mps * 3.6, abs=1.0)
    assert total > 200 and off <= 0.02 * total
    for lane in ("1", "2", "3"):  # over the whole run, lane by lane
        sumo = sum(e.vehicles for e in out.loops if e.lane_id == lane)
        mine = sum(r.vehicles for (ln, _), r in ours.items() if ln == lane)
        assert abs(mine - sumo) <= 1 and not math.isnan(mine)


def test_moderate_noise_keeps_flow_and_speed(run):
    """The sensors' view at moderate noise (jitter, drop-outs, id switches, low-score ghosts):
    per lane over the intervals inside the recording, flow within 5 % of SUMO's loops and
    interval speeds within 3 km/h."""
    plan, out = run
    clean = sim_tracks(out.fcd, plan, out.log["collisions"]).to_recording()
    noisy = apply_noise(clean, "moderate", 3).recording
    lanes = plan.road.straight_lane_map()
    det = VirtualDetector("loops", LOOP_X, plan.road.lane_centre_y(2))
    # SUMO's intervals on its own clock (multiples of 60 s); the recording's starts WARMUP_S later
    t0 = math.ceil(WARMUP_S / 60.0) * 60.0 - WARMUP_S
    rows = traffic_rows(noisy, lanes, [det], 60.0, load_config(), t0=t0)
    ours = {(r["lane_id"], r["interval_start"] + WARMUP_S): r for r in rows}
    inside = [e for e in out.loops if e.begin >= WARMUP_S and e.end <= WARMUP_S + 300.0]
    assert len(inside) >= 3 * 4
    for lane in ("1", "2", "3"):
        mine = [e for e in inside if e.lane_id == lane]
        sumo = sum(e.vehicles for e in mine)
        got = sum(ours[(lane, e.begin)]["vehicles"] for e in mine if (lane, e.begin) in ours)
        assert abs(got - sumo) <= max(1, 0.05 * sumo), (lane, got, sumo)
        for e in mine:
            r = ours.get((lane, e.begin))
            if e.vehicles >= 3 and r is not None and r["vehicles"] >= 3:
                assert r["mean_speed_kmh"] == pytest.approx(e.speed_mps * 3.6, abs=3.0)
