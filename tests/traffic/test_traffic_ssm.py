"""Conflicts against SUMO's own SSM device on the same run: a near-miss scenario (a leader
brakes hard in front of a follower), every vehicle equipped, TTC logged up to 3 s."""

from __future__ import annotations

import math

import pytest

from roadwatch.config import load_config
from roadwatch.evaluate.conflicts import agreement
from roadwatch.sim.noise import apply_noise
from roadwatch.sim.run import run_plan, ssm_reference, sumo_available
from roadwatch.sim.scenarios import plan_scenario
from roadwatch.sim.tracks import sim_tracks
from roadwatch.traffic.conflicts import recording_conflicts

pytestmark = [
    pytest.mark.sim,
    pytest.mark.skipif(not sumo_available(), reason="needs the 'sim' extra (SUMO, libsumo)"),
]


@pytest.fixture(scope="module")
def run():
    plan = plan_scenario("near_miss", 1, 120.0, 10)
    out = run_plan(plan, ssm=True)
    tracks = sim_tracks(out.fcd, plan, out.log["collisions"])
    return plan, out, tracks.to_recording()


def _ours(rec, lanes, ttc_max_s):
    return recording_conflicts(rec, lanes, load_config().with_(safety={"ttc_max_s": ttc_max_s}))


@pytest.mark.parametrize("ttc_max_s", [1.5, 3.0])
def test_every_ssm_conflict_in_view_is_found_with_its_ttc(run, ttc_max_s):
    plan, out, rec = run
    lanes = plan.road.straight_lane_map()
    in_view = ssm_reference(out.ssm, plan, edge_margin_m=10.0)
    assert any(r.min_ttc_s <= 1.5 for r in in_view)  # the scenario's near miss
    ours = _ours(rec, lanes, ttc_max_s)
    a = agreement(ours, in_view, ssm_reference(out.ssm, plan), ttc_max_s=ttc_max_s)
    assert a.reference >= 1 and a.recall == 1.0, a.missed
    assert a.ttc_error_max_s <= 0.2
    assert a.precision == 1.0, a.unmatched  # every conflict of ours is one SSM logged
    for c in ours:  # the near miss and any queue behind it: one lane; else a short PET
        assert c.type == "rear_end" if math.isfinite(c.min_ttc_s) else c.pet_s <= 0.5


def test_moderate_noise_keeps_the_near_miss(run):
    plan, out, rec = run
    noisy = apply_noise(rec, "moderate", 1)
    source = noisy.id_map.sources()
    lanes = plan.road.straight_lane_map()
    ours = _ours(noisy.recording, lanes, 1.5)
    a = agreement(
        ours,
        ssm_reference(out.ssm, plan, edge_margin_m=10.0),
        ssm_reference(out.ssm, plan),
        ttc_max_s=1.5,
        source_of=lambda s: source.get(s, s),
    )
    assert a.recall == 1.0 and a.precision >= 0.8 and a.ttc_error_max_s <= 0.4
