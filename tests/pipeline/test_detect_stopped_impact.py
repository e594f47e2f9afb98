"""The stopped-impact rule (roadwatch.rules.accident.stopped_impact): two vehicles that were fast
a few seconds ago standing in a lane with their boxes a metre into each other are the wrecks of
an impact nobody saw; vehicles queued apart, boxes merely close, or vehicles long stopped are
none. Batch and live alike.

Cars (4.5 m) in lane 1 of ``straight_road()`` (y = 5.375 m), 10 Hz, velocities given as a
tracker gives them.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from roadwatch.config import load_config
from roadwatch.events import Event
from roadwatch.pipeline.detect import detect, run_stream
from roadwatch.recording import Recording
from roadwatch.road.lanes import straight_road

LANES = straight_road()
LANE1 = 5.375
CAR = 4.5
HZ = 10.0
DEFAULT = load_config("default")
T_IMP = 10.0
#: m/s, m/s²: the collider's and the victim's speeds before the impact, their slide after it.
V_B, V_A, DECEL = 25.0, 15.0, 8.0


def _recording(tracks: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]) -> Recording:
    """``tracks[name] = (t, x, vx)``."""
    t = np.concatenate([v[0] for v in tracks.values()])
    n = len(t)
    return Recording.from_columns(
        t,
        np.concatenate([np.full(len(v[0]), k) for k, v in tracks.items()]),
        np.concatenate([v[1] for v in tracks.values()]),
        np.full(n, LANE1),
        classes=np.full(n, "CAR"),
        frame=np.round(t * HZ).astype(np.int64),
        vx=np.concatenate([v[2] for v in tracks.values()]),
        vy=np.zeros(n),
    )


def _wrecks(overlap_m: float = 1.2, a_back_s: float = 3.0) -> Recording:
    """B (25 m/s) runs into A (15 m/s) at ``T_IMP``; both slide on at the common speed (20 m/s)
    and stop at 8 m/s2 (2.5 s later), B's front ``overlap_m`` into A's back. A is unseen from
    1 s before the impact until ``a_back_s`` after it; B is seen throughout, braking hard with
    nothing seen ahead."""
    t = np.round(np.arange(0.0, 30.0, 1.0 / HZ), 6)
    v0 = 0.5 * (V_A + V_B)
    tau = np.clip(t - T_IMP, 0.0, v0 / DECEL)
    x_imp = 300.0
    slide = v0 * tau - 0.5 * DECEL * tau**2
    v_slide = np.where(t < T_IMP, 0.0, v0 - DECEL * tau)
    x_a = np.where(t < T_IMP, x_imp + V_A * (t - T_IMP), x_imp + slide)
    v_a = np.where(t < T_IMP, V_A, v_slide)
    x_b = x_a - CAR + overlap_m + np.where(t < T_IMP, (V_B - V_A) * (t - T_IMP), 0.0)
    v_b = np.where(t < T_IMP, V_B, v_slide)
    seen_a = (t < T_IMP - 1.0) | (t >= T_IMP + a_back_s)
    return _recording({"A": (t[seen_a], x_a[seen_a], v_a[seen_a]), "B": (t, x_b, v_b)})


def _both(rec: Recording, cfg=DEFAULT) -> list[Event]:
    batch = detect(rec, LANES, cfg)
    live = run_stream(rec, LANES, cfg)
    assert batch == live
    assert [e.details for e in batch] == [e.details for e in live]
    return [e for e in batch if e.type == "accident" and e.counts]


def test_wrecks_standing_into_each_other_after_an_unseen_impact_are_an_accident():
    (acc,) = _both(_wrecks())
    assert acc.track_ids == ("A", "B") and acc.status == "confirmed"
    assert "stopped_impact" in acc.details["kinds"]
    # A, last seen fast 1.1 s before the impact (15 m/s), shows again 3 s after it, stopped;
    # its new track segment is 0.8 s old (push_min_age_s) at T_IMP + 3.8 s
    assert acc.start_time == pytest.approx(T_IMP - 1.1)
    assert T_IMP + 3.8 <= acc.detected_time <= T_IMP + 3.8 + DEFAULT.accident.evidence_horizon_s


def test_without_the_rule_the_wrecks_are_missed():
    cfg = replace(DEFAULT, accident=replace(DEFAULT.accident, stopped_impact_enabled=False))
    assert not _both(_wrecks(), cfg)


@pytest.mark.parametrize(
    "overlap_m, a_back_s",
    [
        (0.8, 3.0),  # the boxes a little into each other: under penetration_m (1 m)
        (-2.0, 3.0),  # stopped 2 m apart, as in a queue
        (1.2, 9.5),  # A shows again 10.6 s after it was last fast: over stopped_impact_within_s
    ],
)
def test_no_accident_without_a_metre_of_overlap_or_a_recent_speed(overlap_m, a_back_s):
    assert not _both(_wrecks(overlap_m, a_back_s))
