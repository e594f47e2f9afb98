"""Each rule's true and false cases on small synthetic scenes, batch and stream alike.

Scenes are built in numpy on ``straight_road()`` (lane centres: shoulder y = 1.75, lane 1
y = 5.375, lane 2 y = 9.125, lane 3 y = 12.875; travel along +x), 10 Hz, no noise unless said.
Expected times are worked out from the scene's closed-form motion.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from roadwatch.config import load_config
from roadwatch.events import Event
from roadwatch.pipeline.detect import detect, run_stream
from roadwatch.pipeline.synthetic import free_flow
from roadwatch.recording import Recording
from roadwatch.road.lanes import straight_road

HZ = 10.0
LANE1, LANE2, LANE3, SHOULDER = 5.375, 9.125, 12.875, 1.75
LANES = straight_road()
DEFAULT = load_config("default")
PAPER = load_config("paper")


def scene(tracks: dict[str, tuple], duration: float = 20.0) -> Recording:
    """``tracks[name] = (fn(t) -> (x, y) arrays, cls, t_from, t_to)``."""
    t = np.round(np.arange(0.0, duration, 1 / HZ), 6)
    cols: dict[str, list] = {"t": [], "id": [], "x": [], "y": [], "cls": []}
    for name, (fn, cls, t0, t1) in tracks.items():
        tt = t[(t >= t0) & (t <= t1)]
        x, y = fn(tt)
        cols["t"].append(tt)
        cols["id"].append(np.full(len(tt), name))
        cols["x"].append(np.broadcast_to(x, tt.shape))
        cols["y"].append(np.broadcast_to(y, tt.shape))
        cols["cls"].append(np.full(len(tt), cls))
    c = {k: np.concatenate(v) for k, v in cols.items()}
    return Recording.from_columns(c["t"], c["id"], c["x"], c["y"], classes=c["cls"])


def run_both(rec: Recording, cfg=DEFAULT) -> list[Event]:
    batch = detect(rec, LANES, cfg)
    stream = run_stream(rec, LANES, cfg)
    assert batch == stream
    assert [e.details for e in batch] == [e.details for e in stream]
    return [e for e in batch if e.counts]


def of_type(events: list[Event], typ: str) -> list[Event]:
    return [e for e in events if e.type == typ]


def still(x: float, y: float):
    return lambda t: (np.full(t.shape, x), np.full(t.shape, y))


def mover(x0: float, v: float, y: float):
    """Constant speed ``v`` m/s along +x from ``x0`` in the lane at ``y``, wrapping at 1000 m."""
    return lambda t: ((x0 + v * t) % 1000.0, np.full(t.shape, y))


def rear_end_scene(v: float = 25.0, x_a: float = 300.0, x_b0: float = 100.0):
    """B (4.5 m car) at ``v`` m/s hits A standing at ``x_a`` in lane 1; B stops at contact.
    Impact when B's front reaches A's rear: ``t_imp = (x_a - 4.5 - x_b0) / v``."""
    contact = x_a - 4.5
    t_imp = (contact - x_b0) / v

    def b(t):
        return np.minimum(x_b0 + v * t, contact), np.full(t.shape, LANE1)

    return {"A": (still(x_a, LANE1), "CAR", 0, 99), "B": (b, "CAR", 0, 99)}, t_imp


def test_rear_end_accident_default_preset():
    tracks, t_imp = rear_end_scene()
    ev = run_both(scene(tracks))
    acc = of_type(ev, "accident")
    assert len(acc) == 1
    a = acc[0]
    assert a.track_ids == ("A", "B") and a.lane_id == "1" and a.status == "confirmed"
    assert abs(a.start_time - t_imp) <= 0.2
    assert t_imp <= a.detected_time <= t_imp + 1.0
    assert a.candidate_time is not None and a.candidate_time < t_imp
    assert abs(a.x - 295.5) < 10 and abs(a.y - LANE1) < 0.1
    assert not of_type(ev, "near_miss")


def test_rear_end_accident_paper_preset_fires_in_the_last_frame_before_impact():
    # impact at t = 7.82 s; at 7.8 s the gap is 0.5 m, TTC 0.02 s <= 0.1, and
    # 0.5 < ((90 - 0) / 30)^2 = 9: all six rules hold; at 7.7 s TTC is 0.12 s > 0.1
    tracks, t_imp = rear_end_scene()
    assert t_imp == pytest.approx(7.82)
    acc = of_type(run_both(scene(tracks), PAPER), "accident")
    assert len(acc) == 1
    assert acc[0].detected_time == pytest.approx(7.8)
    assert acc[0].status == "confirmed"


def test_braking_to_a_stop_behind_a_standing_car_is_a_near_miss_not_an_accident():
    # B at 25 m/s brakes at 8 m/s^2 to stop 2 m behind A: no contact
    a_dec, v, stop_gap = 8.0, 25.0, 2.0
    x_a = 300.0
    stop_x = x_a - 4.5 - stop_gap
    t_brake = 4.0
    x_brake = stop_x - v * v / (2 * a_dec)
    x_b0 = x_brake - v * t_brake

    def b(t):
        tau = np.clip(t - t_brake, 0, v / a_dec)
        x = np.where(t < t_brake, x_b0 + v * t, x_brake + v * tau - 0.5 * a_dec * tau * tau)
        return x, np.full(t.shape, LANE1)

    ev = run_both(scene({"A": (still(x_a, LANE1), "CAR", 0, 99), "B": (b, "CAR", 0, 99)}))
    assert not of_type(ev, "accident")
    nm = of_type(ev, "near_miss")
    assert len(nm) == 1 and nm[0].status == "confirmed" and nm[0].track_ids == ("A", "B")
    # raised while braking, confirmed confirm_after_s later
    assert nm[0].detected_time - nm[0].candidate_time == pytest.approx(
        DEFAULT.near_miss.confirm_after_s, abs=0.11
    )


def test_lateral_side_swipe():
    # two cars side by side at 25 m/s; at t=5 B drifts left into lane 2 at 2 m/s, touching A
    # (lane centres 3.75 m apart, widths 1.8 m: contact when B has moved 1.95 m); both stop.
    def a(t):
        return 100 + 25 * np.minimum(t, 6.0), np.full(t.shape, LANE2)

    def b(t):
        y = LANE1 + np.clip(t - 5.0, 0, 1.0) * 2.4
        return 101 + 25 * np.minimum(t, 6.0), y

    ev = run_both(scene({"A": (a, "CAR", 0, 99), "B": (b, "CAR", 0, 99)}))
    acc = of_type(ev, "accident")
    assert len(acc) == 1 and acc[0].track_ids == ("A", "B")
    assert "lateral_contact" in acc[0].details["kinds"]
    # boxes (1.8 m wide) graze (within 0.2 m at equal speeds) once B moved 3.75 - 1.8 - 0.2 =
    # 1.75 m: t = 5.73 s (its box, turned atan(2.4/25) by the drift, reaches a frame earlier);
    # they overlap by 0.2 m once B moved 2.15 m: t = 5.9 s
    assert 5.6 <= acc[0].candidate_time <= 6.0
    assert acc[0].detected_time <= 7.5


def test_missed_impact_occluded_crash():
    # as the rear-end scene, but B is unseen from 0.5 s before impact to 0.4 s after
    tracks, t_imp = rear_end_scene()
    fn, cls, _, _ = tracks["B"]
    rec = scene(
        {"A": tracks["A"], "B1": (fn, cls, 0, t_imp - 0.5), "B2": (fn, cls, t_imp + 0.4, 99)}
    )
    # same vehicle, same id after the gap: rename B1/B2 to one id
    names = rec.track_id.astype(str)
    names = np.where(np.char.startswith(names.astype(str), "B"), "B", names)
    rec = Recording.from_columns(rec.timestamp, names, rec.x, rec.y)
    ev = run_both(rec)
    acc = of_type(ev, "accident")
    assert len(acc) == 1 and acc[0].track_ids == ("A", "B")
    assert acc[0].detected_time <= t_imp + 1.5


def test_standing_in_lane_and_on_shoulder_and_breakdowns():
    # traffic flows at 30 m/s in lanes 2 and 3; S stands on the shoulder, L in lane 1, 40 s
    # (a car every 50 m, so the mean speed around L stays far above the jam speed)
    flow = {
        f"f{k}": (mover(k * 50, 30.0, LANE2 if k % 2 else LANE3), "CAR", 0, 99) for k in range(20)
    }
    tracks = {
        **flow,
        "S": (still(400, SHOULDER), "CAR", 0, 99),
        "L": (still(600, LANE1), "CAR", 0, 99),
    }
    ev = run_both(scene(tracks, duration=40.0))
    st = of_type(ev, "standing_shoulder")
    assert [e.track_ids for e in st] == [("S",)]
    sv = of_type(ev, "standing_vehicle")
    assert [e.track_ids for e in sv] == [("L",)]
    # speed known from the 2nd sample (t = 0.1); held 2 s -> detected at 2.1 s
    assert sv[0].start_time == pytest.approx(0.1) and sv[0].detected_time == pytest.approx(2.1)
    bd = of_type(ev, "breakdown")
    assert sorted(e.track_ids for e in bd) == [("L",), ("S",)]
    for e in bd:
        assert e.start_time == pytest.approx(0.1)
        assert e.detected_time == pytest.approx(30.1)
    assert not of_type(ev, "accident") and not of_type(ev, "traffic_jam")


def test_a_breakdown_stays_one_event_over_a_tolerated_blip():
    # L stands in lane 1 for 45 s (a breakdown from 30.1 s). From 34 s Q stands 8.5 m ahead
    # of it (a 4 m gap: L is now queued, so the breakdown condition no longer holds; the
    # breakdown latched in this stop goes on). At 35.0 s one position of L is 2 m off (a
    # tracker blip): its fitted speed exceeds 1 m/s for two samples, under the 0.5 s
    # tolerance, so the stop, and its breakdown, go on: one event to the end, in both drivers
    def blip(t):
        return 600.0 + 2.0 * np.isclose(t, 35.0), np.full(t.shape, LANE1)

    flow = {
        f"f{k}": (mover(k * 50, 30.0, LANE2 if k % 2 else LANE3), "CAR", 0, 99) for k in range(20)
    }
    tracks = {**flow, "L": (blip, "CAR", 0, 99), "Q": (still(608.5, LANE1), "CAR", 34.0, 99)}
    ev = run_both(scene(tracks, duration=45.0))
    (bd,) = [e for e in of_type(ev, "breakdown") if e.track_ids == ("L",)]
    assert (bd.start_time, bd.detected_time, bd.end_time) == pytest.approx((0.1, 30.1, 44.9))


def test_standing_in_a_jam_is_no_standing_vehicle_nor_breakdown_but_a_jam():
    # 12 vehicles crawl at 2 m/s (7.2 km/h < 20) in lanes 1-3; L stands in lane 1 for 45 s
    rows = (LANE1, LANE2, LANE3)
    crawl = {
        f"c{k}": (mover(100 + 12 * (k // 3), 2.0, rows[k % 3]), "CAR", 0, 99) for k in range(12)
    }
    # L stands 240 m along lane 1, just ahead of the crawling queue (which ends below 226 m)
    tracks = {**crawl, "L": (still(240, LANE1), "CAR", 0, 99)}
    ev = run_both(scene(tracks, duration=45.0))
    # mean speed (12 x 2 + 0) / 13 = 1.85 m/s = 6.6 km/h < 20 km/h: the jam explains the stop
    assert not of_type(ev, "standing_vehicle")
    assert not of_type(ev, "breakdown")
    jam = of_type(ev, "traffic_jam")
    assert len(jam) == 1
    # the mean speed is known from t = 0.1; held 30 s -> detected at 30.1 s
    assert jam[0].detected_time == pytest.approx(30.1)
    assert len(jam[0].track_ids) == 13


def test_wrong_way_driver():
    def w(t):
        return 800 - 30 * t, np.full(t.shape, LANE3)

    ev = run_both(scene({"W": (w, "CAR", 0, 99)}))
    ww = of_type(ev, "wrong_way")
    assert [e.track_ids for e in ww] == [("W",)]
    assert ww[0].detected_time == pytest.approx(0.1 + DEFAULT.wrong_way.min_s)
    assert not of_type(ev, "speeding")


def test_right_way_is_not_wrong_way_and_speeding_needs_the_limit_plus_tolerance():
    # 150 km/h > 130 + 10; 138 km/h is within the tolerance
    ev = run_both(
        scene(
            {
                "F": (lambda t: (10 + 150 / 3.6 * t, np.full(t.shape, LANE3)), "CAR", 0, 99),
                "G": (lambda t: (5 + 138 / 3.6 * t, np.full(t.shape, LANE2)), "CAR", 0, 99),
            }
        )
    )
    assert not of_type(ev, "wrong_way")
    sp = of_type(ev, "speeding")
    assert [e.track_ids for e in sp] == [("F",)]
    assert sp[0].detected_time == pytest.approx(0.1 + DEFAULT.speeding.min_s)
    assert sp[0].details["speed_kmh"] == pytest.approx(150.0)


def test_pedestrian_on_the_road_but_not_beside_it():
    ev = run_both(
        scene(
            {
                "P": (lambda t: (500 + 0 * t, LANE1 + 1.0 * t), "PEDESTRIAN", 0, 5),
                "Q": (still(520, -3.0), "PEDESTRIAN", 0, 10),
            }
        )
    )
    ped = of_type(ev, "pedestrian_on_road")
    assert [e.track_ids for e in ped] == [("P",)]
    assert ped[0].start_time == 0.0
    assert ped[0].detected_time == pytest.approx(DEFAULT.pedestrian.min_s)


def test_free_flow_with_noise_raises_nothing():
    rec = free_flow(duration_s=60.0, hz=10.0, n_vehicles=40, noise_m=0.3, seed=4)
    assert run_both(rec, DEFAULT) == []


def test_free_flow_with_noise_paper_preset_raises_no_incident():
    # the paper's speeding threshold (130 km/h, no tolerance, no hold) fires on speed noise of
    # the 33 m/s lane; accidents, breakdowns, wrong way must not
    rec = free_flow(duration_s=60.0, hz=10.0, n_vehicles=40, noise_m=0.3, seed=4)
    types = {e.type for e in run_both(rec, PAPER)}
    assert not types & {"accident", "breakdown", "wrong_way", "standing_vehicle"}


def test_head_on_with_a_wrong_way_driver_is_no_near_miss():
    # W drives -x in lane 3 at 30 m/s, C +x at 20 m/s: gap 695.5 - 50 t, TTC <= 1 s from
    # t = 12.9 s; the scene ends at 13.5 s before they meet
    ev = run_both(
        scene(
            {
                "W": (lambda t: (800 - 30 * t, np.full(t.shape, LANE3)), "CAR", 0, 99),
                "C": (lambda t: (100 + 20 * t, np.full(t.shape, LANE3)), "CAR", 0, 99),
            },
            duration=13.5,
        )
    )
    assert [e.track_ids for e in of_type(ev, "wrong_way")] == [("W",)]
    assert not of_type(ev, "near_miss")


def _braked(x0: float, v: float, t_brake: float, decel: float):
    """x(t) of a vehicle at ``v`` m/s from ``x0`` that brakes at ``decel`` m/s^2 from
    ``t_brake`` s to a stop."""

    def x(t):
        tau = np.clip(t - t_brake, 0.0, v / decel)
        return x0 + v * np.minimum(t, t_brake) + v * tau - 0.5 * decel * tau * tau

    return x


def _graze_scene(v_a: float, v_b: float) -> Recording:
    # A in lane 2, B in lane 1 alongside; from t=5 B drifts left at 1 m/s until t=6.9 (1.9 m):
    # lane centres 3.75 m apart, widths 1.8 m, so the boxes end 3.75 - 1.8 - 1.9 = 0.05 m apart,
    # within the default contact margin (0.1 m each) but never overlapping by 0.2 m. From t=7
    # both brake at 8 m/s^2 to a stop (a wreck's slide).
    xa, xb = _braked(100.0, v_a, 7.0, 8.0), _braked(101.0, v_b, 7.0, 8.0)

    def a(t):
        return xa(t), np.full(t.shape, LANE2)

    def b(t):
        return xb(t), LANE1 + np.clip(t - 5.0, 0.0, 1.9)

    return scene({"A": (a, "CAR", 0, 99), "B": (b, "CAR", 0, 99)})


def test_lateral_graze_side_swipe():
    rec = _graze_scene(25.0, 25.0)
    acc = of_type(run_both(rec), "accident")
    assert len(acc) == 1 and acc[0].track_ids == ("A", "B")
    # raised by the graze; once both brake hard, touching, the braking contact holds too
    assert acc[0].details["kinds"] == ["braking_contact", "lateral_contact"]
    # boxes within 0.2 m once B moved 3.75 - 1.8 - 0.2 = 1.75 m (t = 6.75 s; its box turned
    # atan(1/25) by the drift reaches a little earlier); confirmed once both brake hard
    assert 6.3 <= acc[0].candidate_time <= 6.8
    assert acc[0].detected_time <= 7.0 + DEFAULT.accident.evidence_horizon_s
    # without the graze (and the braking contact) the touch is no lateral contact (no 0.2 m
    # overlap): no accident
    no_graze = replace(
        DEFAULT,
        accident=replace(
            DEFAULT.accident, lateral_graze_enabled=False, braking_contact_enabled=False
        ),
    )
    assert of_type(run_both(rec, no_graze), "accident") == []


def test_lateral_touch_at_different_speeds_is_no_graze():
    # the same touch with A 18 km/h faster (5 m/s > lateral_graze_max_dv_kmh 10 km/h): a close
    # pass, not a side swipe, though both then brake hard
    assert DEFAULT.accident.lateral_graze_max_dv_kmh < 5.0 * 3.6
    assert of_type(run_both(_graze_scene(30.0, 25.0)), "accident") == []
