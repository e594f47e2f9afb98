"""Incident scenes (issue 11): queues behind a broken-down vehicle, wrecks as standing vehicles,
wrong-way evidence near unmapped space, one accident per incident. Small synthetic scenes on
``straight_road()`` (1000 m, lanes 1-3 and a shoulder; lane 3 has no lane to its left), 10 Hz,
batch and stream alike (``run_both`` checks they give identical events)."""

from __future__ import annotations

import numpy as np
import pytest
from test_detect_rules import DEFAULT, LANE1, LANE2, LANE3, mover, of_type, run_both, scene, still

from roadwatch.pipeline.events import AssemblerRules, Evidence, Hit, PairAssembler

FLOW = {f"f{k}": (mover(k * 50, 30.0, LANE2 if k % 2 else LANE3), "CAR", 0, 99) for k in range(20)}
CAR_LEN = 4.6  # default CAR box length (m)


def _creep(x0: float, x1: float, t0: float, v: float, y: float):
    """Stands at ``x0``, from ``t0`` creeps at ``v`` m/s to ``x1``, stands there."""
    return lambda t: (np.clip(x0 + v * (t - t0), x0, x1), np.full(t.shape, y))


def test_a_creeping_queue_behind_a_breakdown_is_queued_not_broken_down():
    # B breaks down in lane 1 at x = 600 (stands 60 s). Behind it a queue: Q1 waits with an
    # 8 m gap and creeps up to 3 m at 2.5 m/s at t = 35 s (2 s); Q2 waits 12 m behind Q1 (a
    # merge gap), and loses Q1 from sight for 3 s (40-43 s: Q1 unseen); Q3 creeps 5 m at
    # 2 m/s at t = 20 s. Lanes 2 and 3 flow at 30 m/s.
    q1_x0 = 600 - CAR_LEN - 8.0  # 587.4: centre of Q1, 8 m bumper gap behind B
    q2_x = q1_x0 - CAR_LEN - 12.0  # 570.8
    q3_x0 = q2_x - CAR_LEN - 15.0  # 551.2
    tracks = {
        **FLOW,
        "B": (still(600, LANE1), "CAR", 0, 99),
        "Q1": (_creep(q1_x0, q1_x0 + 5.0, 35.0, 2.5, LANE1), "CAR", 0, 39.95),
        "Q1b": (still(q1_x0 + 5.0, LANE1), "CAR", 43.0, 99),  # Q1 seen again, a new id
        "Q2": (still(q2_x, LANE1), "CAR", 0, 99),
        "Q3": (_creep(q3_x0, q3_x0 + 5.0, 20.0, 2.0, LANE1), "CAR", 0, 99),
    }
    ev = run_both(scene(tracks, duration=60.0))
    # only B stands for no reason: one standing vehicle (from 0.1 s, held 2 s) and one
    # breakdown 30 s after its stop began
    (sv,) = of_type(ev, "standing_vehicle")
    (bd,) = of_type(ev, "breakdown")
    assert sv.track_ids == bd.track_ids == ("B",)
    assert (bd.start_time, bd.detected_time) == pytest.approx((0.1, 30.1))
    # the standing vehicle is the broken-down one, linked to its breakdown
    assert sv.details["cause"] == "breakdown"
    assert sv.details["cause_event"] == {"type": "breakdown", "start_time": bd.start_time,
                                         "track_ids": ["B"]}  # fmt: skip
    assert not of_type(ev, "accident")


def test_without_hysteresis_the_lost_leader_makes_a_breakdown():
    # the same queue with queue_hold_s = 0: Q2, standing 40 s, is unexplained for 3 s while
    # Q1 is unseen - not 30 s, so still no breakdown: the breakdown needs 30 s unexplained.
    # With a 2 m queue reach nothing ahead explains Q2 (12 m gap) at all: it is a breakdown.
    q1_x0 = 600 - CAR_LEN - 8.0
    q2_x = q1_x0 - CAR_LEN - 12.0
    tracks = {
        **FLOW,
        "B": (still(600, LANE1), "CAR", 0, 99),
        "Q1": (still(q1_x0, LANE1), "CAR", 0, 39.95),
        "Q2": (still(q2_x, LANE1), "CAR", 0, 99),
    }
    rec = scene(tracks, duration=45.0)
    ev = run_both(rec, DEFAULT.with_(standing={"queue_hold_s": 0.0}))
    assert [e.track_ids for e in of_type(ev, "breakdown")] == [("B",)]
    ev = run_both(rec, DEFAULT.with_(standing={"queue_gap_m": 2.0}))
    assert sorted(e.track_ids for e in of_type(ev, "breakdown")) == [("B",), ("Q1",), ("Q2",)]


def test_a_vehicle_letting_one_in_from_the_blocked_lane_is_queued():
    # B blocks lane 1 at 600; Q (lane 1) waits right behind it; P in lane 2 stands beside Q,
    # 3 m behind it, letting it in (nothing ahead of P in lane 2); all 40 s
    q_x = 600 - CAR_LEN - 2.0
    tracks = {
        **{k: v for k, v in FLOW.items() if k in ("f0", "f2", "f4")},  # lane 3 flows
        "B": (still(600, LANE1), "CAR", 0, 99),
        "Q": (still(q_x, LANE1), "CAR", 0, 99),
        "P": (still(q_x - 3.0, LANE2), "CAR", 0, 99),
    }
    ev = run_both(scene(tracks, duration=40.0))
    assert [e.track_ids for e in of_type(ev, "breakdown")] == [("B",)]
    assert [e.track_ids for e in of_type(ev, "standing_vehicle")] == [("B",)]


def test_wrecks_are_standing_vehicles():
    # B (25 m/s from 100 m) hits A standing at 300 m at 7.82 s (see test_detect_rules); the
    # wreck B stands in lane 1 touching A from the impact on: a standing vehicle of its own
    # (queued behind A, but a wreck), while the accident is in progress
    contact = 300 - CAR_LEN - 0.0

    def b(t):
        return np.minimum(100 + 25 * t, contact), np.full(t.shape, LANE1)

    tracks = {**FLOW, "A": (still(300, LANE1), "CAR", 0, 99), "B": (b, "CAR", 0, 99)}
    ev = run_both(scene(tracks, 30.0))
    (acc,) = of_type(ev, "accident")
    assert acc.track_ids == ("A", "B")
    sv = {e.track_ids: e for e in of_type(ev, "standing_vehicle")}
    assert set(sv) == {("A",), ("B",)}
    # B stops at the impact (195.4 m at 25 m/s: 7.82 s); its fitted speed is below 1 m/s once
    # the velocity window (0.8 s) holds only the standing samples: 7.8 + 0.8 s
    assert sv[("B",)].start_time == pytest.approx(7.8 + DEFAULT.kinematics.window_s)
    assert not of_type(ev, "breakdown")  # the accident explains both stops
    link = {"type": "accident", "start_time": acc.start_time, "track_ids": ["A", "B"]}
    assert [(e.details["cause"], e.details["cause_event"]) for e in sv.values()] == [
        ("accident", link),
        ("accident", link),
    ]


def test_a_short_stop_has_an_unknown_cause():
    # S stands 10 s in lane 1 (no breakdown yet: that needs 30 s), then drives off
    def s(t):
        return 500.0 + np.where(t > 10.0, 20.0 * (t - 10.0), 0.0), np.full(t.shape, LANE1)

    ev = run_both(scene({**FLOW, "S": (s, "CAR", 0, 99)}, duration=15.0))
    (sv,) = of_type(ev, "standing_vehicle")
    assert sv.details["cause"] == "unknown" and "cause_event" not in sv.details


@pytest.mark.parametrize(
    "y, x0, expect",
    [
        (LANE3, 800.0, 1),  # on lane 3's centre, mid-map: a wrong-way driver
        (LANE3 + 0.8, 800.0, 0),  # centre 1.075 m inside lane 3's open left edge: skimming
        (LANE2, 1000.0, 0),  # in lane 2, but only the last 40 m before the map's end
    ],
)
def test_wrong_way_needs_the_lane_beyond_doubt(y, x0, expect):
    # a car against the traffic at 20 m/s for 2 s (40 m), then gone
    ev = run_both(scene({"W": (lambda t: (x0 - 20.0 * t, np.full(t.shape, y)), "CAR", 0, 2.0)}))
    ww = of_type(ev, "wrong_way")
    assert len(ww) == expect
    if expect:  # 30 m from where its run began (speed known at 0.1 s): 1.5 s later
        assert ww[0].detected_time == pytest.approx(1.6)


# ------------------------------------------------------------------ one event per incident
RULES = AssemblerRules(
    type="accident",
    mode="evidence",
    horizon_s=2.5,
    require_evidence=True,
    merge_radius_m=30.0,
    merge_gap_s=5.0,
    confidence=0.9,
    scene_hold_s=300.0,
    successor_s=3.0,
)


def _hit(a: str, b: str, x: float, t: float) -> Hit:
    return Hit("rear_contact", a, b, x, 5.0, "1", t, False, contact=True)


def _ev(touching=(), stopped=(), braking=(), young=()) -> Evidence:
    return Evidence(tuple(touching), (), frozenset(stopped), frozenset(braking), frozenset(young))


def test_contacts_at_a_scene_are_not_participants_and_raise_no_second_accident():
    asm = PairAssembler(RULES)
    out = asm.step(10.0, [_hit("A", "B", 500.0, 10.0)], lambda: _ev(braking=("A",)))
    assert [(u.kind, u.event.status, u.event.track_ids) for u in out] == [
        ("raised", "confirmed", ("A", "B"))
    ]
    # 20 m upstream, two queued vehicles touch: absorbed, no participant, no new accident
    asm.step(20.0, [_hit("C", "D", 480.0, 20.0)], lambda: _ev(stopped=("A", "B")))
    # an old track touching a wreck adds nothing, nor does a young one while both wrecks stand
    # in view (a queued vehicle's new id) ...
    touch = [("A", "E"), ("B", "F")]
    asm.step(21.0, [], lambda: _ev(touch, stopped=("A", "B", "E", "F"), young=("F",)))
    assert asm.open[0].tracks == {"A", "B"}
    # ... once wreck A is lost (stood 0.1 s ago, not seen now), a young track touching B is its
    # new id; one new id per lost wreck: the next young one is a queued vehicle's
    asm.step(21.1, [], lambda: _ev([("B", "G")], stopped=("B", "G"), young=("G",)))
    asm.step(21.2, [], lambda: _ev([("B", "G"), ("B", "H")], stopped=("B", "G", "H"), young="GH"))
    assert asm.open[0].tracks == {"A", "B", "G"}
    # nothing seen for more than merge_gap_s: it ends at 26.3 s
    (end,) = asm.step(26.3, [], lambda: _ev())
    assert end.kind == "ended" and end.reason == "nothing seen of it for merge_gap_s"
    assert end.event.track_ids == ("A", "B", "G") and end.event.end_time == 21.2
    # a contact at its place 60 s later is its aftermath; 40 m away is a new candidate
    assert asm.step(86.0, [_hit("G", "H", 510.0, 86.0)], lambda: _ev()) == []
    (new,) = asm.step(87.0, [_hit("G", "H", 540.0, 87.0)], lambda: _ev())
    assert (new.kind, new.reason) == ("raised", "rear_contact hit")
    assert new.event.status == "candidate" and new.event.track_ids == ("G", "H")


def test_an_accident_the_input_ends_on_is_a_candidate():
    asm = PairAssembler(RULES)
    asm.step(10.0, [_hit("A", "B", 500.0, 10.0)], lambda: _ev(braking=("A",)))
    asm.finish(12.0)  # 2 s after it was raised: its 2.5 s horizon has not passed
    (e,) = asm.events()
    assert (e.status, e.candidate_time, e.detected_time) == ("candidate", 10.0, 10.0)
    asm = PairAssembler(RULES)
    asm.step(10.0, [_hit("A", "B", 500.0, 10.0)], lambda: _ev(braking=("A",)))
    asm.finish(12.5)
    assert asm.events()[0].status == "confirmed"


def test_the_queue_behind_a_breakdown_is_one_jam_linked_to_it():
    # B broken down in lane 1 at 600 m; six cars queue behind it at 3 m bumper gaps (centres
    # 7.6 m apart) for 45 s while lanes 2 and 3 flow at 30 m/s (no jam by the mean speed)
    queue = {f"q{k}": (still(600 - 7.6 * k, LANE1), "CAR", 0, 99) for k in range(1, 7)}
    ev = run_both(scene({**FLOW, "B": (still(600, LANE1), "CAR", 0, 99), **queue}, 45.0))
    (bd,) = of_type(ev, "breakdown")
    assert bd.track_ids == ("B",)
    (jam,) = of_type(ev, "traffic_jam")
    # queued from 0.1 s (speeds known) by the standing car ahead; held 30 s
    assert jam.detected_time == pytest.approx(30.1)
    d = jam.details
    assert d["vehicles_waiting"] == 6
    assert d["queue_length_m"] == pytest.approx(5 * 7.6)
    assert (d["tail_x"], d["tail_y"]) == pytest.approx((600 - 6 * 7.6, LANE1))
    assert (d["head_x"], d["head_y"]) == pytest.approx((600 - 7.6, LANE1))
    assert d["cause"] == "breakdown"
    assert d["cause_event"] == {"type": "breakdown", "start_time": bd.start_time,
                                "track_ids": ["B"]}  # fmt: skip
    # none of the queued cars is a standing vehicle or a breakdown
    assert [e.track_ids for e in of_type(ev, "standing_vehicle")] == [("B",)]


@pytest.mark.parametrize(("beside_m", "breakdowns"), [(30.0, 0), (0.0, 1)])
def test_a_car_waiting_beside_the_wrecks_is_no_breakdown(beside_m: float, breakdowns: int):
    # the wrecks of test_wrecks_are_standing_vehicles (A at 300 m, B behind it, lane 1); C
    # stops in lane 2 beside them, 10 m ahead of A, from 15 s to the end (75 s); lane 3 flows.
    # The accident's scene (scene_radius_m) is made 5 m here, so only the new rule can tell
    # C is waiting at the wrecks (as where wrecks slid far from where the crash was seen).
    contact = 300 - CAR_LEN - 0.0

    def b(t):
        return np.minimum(100 + 25 * t, contact), np.full(t.shape, LANE1)

    def c(t):
        return np.minimum(150 + 20 * t, 310.0), np.full(t.shape, LANE2)

    flow = {f"f{k}": (mover(k * 50, 30.0, LANE3), "CAR", 0, 99) for k in range(20)}
    tracks = {**flow, "A": (still(300, LANE1), "CAR", 0, 99), "B": (b, "CAR", 0, 99),
              "C": (c, "CAR", 0, 99)}  # fmt: skip
    cfg = DEFAULT.with_(accident={"scene_radius_m": 5.0}, breakdown={"beside_wreck_m": beside_m})
    ev = run_both(scene(tracks, 90.0), cfg)
    assert [e.track_ids for e in of_type(ev, "accident")] == [("A", "B")]
    assert len([e for e in of_type(ev, "breakdown") if e.track_ids == ("C",)]) == breakdowns
