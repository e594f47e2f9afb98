"""Rules for impacts nobody saw, batch and live alike.

The pushed rule (roadwatch.rules.accident.kicked / pushed): a vehicle kicked forward by an
impact nobody saw, with the collider right behind it once it shows again, is an accident; hard
but ordinary acceleration with a vehicle close behind is none.

The stopped-impact rule (roadwatch.rules.accident.stopped_impact): two vehicles that were fast a
few seconds ago standing in a lane with their boxes a metre into each other are the wrecks of an
impact nobody saw; vehicles queued apart, boxes merely close, or vehicles long stopped are none.

Cars (4.5 m) in lane 1 of ``straight_road()`` (y = 5.375 m), 10 Hz, velocities given as a
tracker gives them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from types import MappingProxyType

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


def _recording(
    tracks: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]],
    lengths: Mapping[str, float] = MappingProxyType({}),
) -> Recording:
    """``tracks[name] = (t, x, vx)``; ``lengths[name]`` m (default: the class's, 4.5 m)."""
    t = np.concatenate([v[0] for v in tracks.values()])
    n = len(t)
    length = np.concatenate([np.full(len(v[0]), lengths.get(k, CAR)) for k, v in tracks.items()])
    return Recording.from_columns(
        t,
        np.concatenate([np.full(len(v[0]), k) for k, v in tracks.items()]),
        np.concatenate([v[1] for v in tracks.values()]),
        np.full(n, LANE1),
        classes=np.full(n, "CAR"),
        frame=np.round(t * HZ).astype(np.int64),
        vx=np.concatenate([v[2] for v in tracks.values()]),
        vy=np.zeros(n),
        length=length,
    )


def _unseen_impact(t_imp: float = 10.0, kick: float = 8.0) -> Recording:
    """A stands at x = 300 m. B comes at 20 m/s and hits it at ``t_imp``, unseen from 1 s before
    until 0.5 s after; A is kicked to ``kick`` m/s and both slide on together, B 0.2 m behind A,
    braking at 8 m/s2 to a stop."""
    t = np.round(np.arange(0.0, 25.0, 1.0 / HZ), 6)
    tau = np.clip(t - t_imp, 0.0, kick / 8.0)
    x_a = np.where(t < t_imp, 300.0, 300.0 + kick * tau - 4.0 * tau**2)
    v_a = np.where(t < t_imp, 0.0, np.where(tau < kick / 8.0, kick - 8.0 * tau, 0.0))
    x_b = np.where(t < t_imp, 300.0 - CAR - 20.0 * (t_imp - t), x_a - CAR - 0.2)
    v_b = np.where(t < t_imp, 20.0, v_a)
    seen_b = (t < t_imp - 1.0) | (t > t_imp + 0.5)
    return _recording({"A": (t, x_a, v_a), "B": (t[seen_b], x_b[seen_b], v_b[seen_b])})


def _both(rec: Recording, cfg=DEFAULT) -> list[Event]:
    batch = detect(rec, LANES, cfg)
    live = run_stream(rec, LANES, cfg)
    assert batch == live
    assert [e.details for e in batch] == [e.details for e in live]
    return [e for e in batch if e.type == "accident" and e.counts]


def test_a_vehicle_kicked_forward_with_the_collider_behind_it_is_an_accident():
    (acc,) = _both(_unseen_impact())
    assert acc.track_ids == ("A", "B") and acc.status == "confirmed"
    assert "pushed" in acc.details["kinds"]
    assert acc.start_time == pytest.approx(10.0)  # A's kick: the impact
    # B shows again 0.6 s after the impact, 0.2 m behind A
    assert 10.6 <= acc.detected_time <= 10.6 + DEFAULT.accident.evidence_horizon_s


def test_without_the_rule_the_unseen_impact_is_missed():
    cfg = replace(DEFAULT, accident=replace(DEFAULT.accident, pushed_enabled=False))
    assert not _both(_unseen_impact(), cfg)


def test_a_kick_below_the_threshold_is_none():
    # 4 m/s at once is under push_dv_mps (5)
    assert not _both(_unseen_impact(kick=4.0))


def test_hard_acceleration_with_a_car_close_behind_is_no_accident():
    """A starts from a standstill at 4 m/s2 (a quick car), B follows 0.5 m behind at the same
    speed: speeds rise 0.4 m/s per detection, never 5."""
    t = np.round(np.arange(0.0, 20.0, 1.0 / HZ), 6)
    tau = np.clip(t - 5.0, 0.0, None)
    v = np.minimum(4.0 * tau, 30.0)
    x_a = 300.0 + np.where(v < 30.0, 2.0 * tau**2, 112.5 + 30.0 * (tau - 7.5))
    rec = _recording({"A": (t, x_a, v), "B": (t, x_a - CAR - 0.5, v)})
    assert not _both(rec)


#: s: the stopped-impact scene's impact.
T_IMP = 10.0
#: m/s, m/s²: the collider's and the victim's speeds before the impact, their slide after it.
V_B, V_A, DECEL = 25.0, 15.0, 8.0


def _wrecks(overlap_m: float = 1.2, a_back_s: float = 3.0, b_length: float = CAR) -> Recording:
    """B (25 m/s) runs into A (15 m/s) at ``T_IMP``; both slide on at the common speed (20 m/s)
    and stop at 8 m/s2 (2.5 s later), B's front ``overlap_m`` into A's back. A is unseen from
    1 s before the impact until ``a_back_s`` after it; B (its box ``b_length`` long, its front
    where a car's would be) is seen throughout, braking hard with nothing seen ahead."""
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
    x_b -= 0.5 * (b_length - CAR)  # B's front where a car's would be
    tracks = {"A": (t[seen_a], x_a[seen_a], v_a[seen_a]), "B": (t, x_b, v_b)}
    return _recording(tracks, {"B": b_length})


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


@pytest.mark.parametrize("b_length, found", [(6.5, True), (7.0, False)])
def test_a_box_far_longer_than_its_class_is_no_evidence(b_length, found):
    # a car's box at most 1.5 x 4.5 = 6.75 m long counts (the same 1.2 m overlap at the front)
    assert bool(_both(_wrecks(b_length=b_length))) == found
