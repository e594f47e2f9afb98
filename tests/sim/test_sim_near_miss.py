"""Near miss in SUMO: the follower's last-moment braking ends, the pair is never steered off the road.

Regression: seed 0 (120 s, 10 Hz) picked a truck and a car whose relative speed fell only
asymptotically towards zero; the follower stayed "braking", the pair stayed scripted until the
truck drove off the end of the network and TraCI failed with ``Vehicle 'truck.8' is not known``.
Skipped when the optional SUMO packages (``roadwatch[sim]``) are not installed.
"""

from __future__ import annotations

import pytest

from roadwatch.sim.run import sumo_available

pytestmark = [
    pytest.mark.sim,
    pytest.mark.skipif(not sumo_available(), reason="SUMO (roadwatch[sim]) is not installed"),
]

#: The seed and recording length that failed.
SEED = 0
DURATION_S = 120.0


def test_near_miss_seed_0_is_staged_and_the_follower_released_in_view():
    from roadwatch.sim.scenarios import WARMUP_S
    from roadwatch.sim.simulate import simulate

    sc = simulate("near_miss", SEED, DURATION_S, 10, "clean")
    log = sc.sumo_log["incident"]
    assert "failed" not in log
    assert sc.meta.counts["attempts"] == 1  # the first draw is stageable: no redraw needed
    assert sc.meta.counts["collisions"] == 0
    (nm,) = [e for e in sc.events if e.type == "near_miss"]
    leader, follower = log["vehicles"]
    assert (nm.details["leader"], nm.details["follower"]) == (leader, follower)
    assert nm.details["min_ttc_s"] < 1.5
    # it stops short: closest bumper gap above 0 and not below the planned one by more than a
    # step's worth of closing (0.15 m/s x 0.1 s at the release)
    min_gap = sc.plan.incident["min_gap"]
    assert min_gap - 0.05 <= nm.details["min_gap_m"] <= min_gap + 0.5
    # the follower braked, then was handed back to SUMO a few s later (not after the leader had
    # driven out of sight) and the leader NEAR_HOLD_S = 2 s after it
    t_brake, t_free = log["follower_brake_time"], log["follower_released"]
    assert 0.0 < t_free - t_brake < 10.0
    assert log["leader_released"] == pytest.approx(t_free + 2.0, abs=0.11)
    # the follower was released while it was still in the field of view (log: simulation time,
    # tracks: recording clock, WARMUP_S = 80 s later)
    tr = sc.tracks
    seen = (tr.vid.astype(str) == follower) & tr.in_fov
    assert t_free - WARMUP_S <= tr.t[seen].max() + 1e-6
