"""Accidents under heavy noise and at a scene (issue 11, item 5), batch and stream alike.

Hand-built scenes on ``straight_road()`` (lane 1 centred at y = 5.375, lane 2 at 9.125: 3.75 m
apart; travel along +x), 10 Hz, with given yaw and velocities where said. Each false alarm
pinned here is one seen on the heavy-noise tuning scenes: long trucks side by side whose noisy
yaw swings their boxes into each other; a hard "braking" read off a track segment two samples
old; a vehicle passing a wreck listed as a participant; a bare contact at the end of the input.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from roadwatch.config import load_config
from roadwatch.events import Event
from roadwatch.pipeline.batch import recording_features
from roadwatch.pipeline.detect import detect, run_stream
from roadwatch.pipeline.events import AssemblerRules, Evidence, Hit, PairAssembler
from roadwatch.pipeline.stages import pairs, segment_age
from roadwatch.recording import Recording
from roadwatch.road.lanes import straight_road

HZ = 10.0
LANE1, LANE2 = 5.375, 9.125
LANES = straight_road()
DEFAULT = load_config("default")
T_LEN, T_WID = 16.5, 2.55  # a semi-trailer truck, m


def scene(tracks: dict[str, dict], duration: float = 20.0) -> Recording:
    """``tracks[name] = {"fn": t -> dict of columns (x, y and optionally yaw, vx, vy),
    "cls": ..., "t": (t_from, t_to), "size": (length, width) or None, "hide": [(t0, t1)]}``."""
    t = np.round(np.arange(0.0, duration, 1 / HZ), 6)
    cols: dict[str, list] = {k: [] for k in ("t", "id", "cls", "x", "y", "yaw", "vx", "vy")}
    cols.update(length=[], width=[])
    for name, spec in tracks.items():
        t0, t1 = spec.get("t", (0.0, 99.0))
        keep = (t >= t0) & (t <= t1)
        for h0, h1 in spec.get("hide", ()):
            keep &= ~((t > h0) & (t < h1))
        tt = t[keep]
        c = spec["fn"](tt)
        n = len(tt)
        cols["t"].append(tt)
        cols["id"].append(np.full(n, name))
        cols["cls"].append(np.full(n, spec.get("cls", "CAR")))
        for k in ("x", "y", "yaw", "vx", "vy"):
            cols[k].append(np.broadcast_to(c.get(k, np.nan), tt.shape).astype(float))
        length, width = spec.get("size") or (np.nan, np.nan)
        cols["length"].append(np.full(n, length))
        cols["width"].append(np.full(n, width))
    c = {k: np.concatenate(v) for k, v in cols.items()}
    return Recording.from_columns(
        c["t"], c["id"], c["x"], c["y"], classes=c["cls"],
        yaw=c["yaw"], vx=c["vx"], vy=c["vy"], length=c["length"], width=c["width"],
    )  # fmt: skip


def run_both(rec: Recording, cfg=DEFAULT) -> list[Event]:
    batch = detect(rec, LANES, cfg)
    stream = run_stream(rec, LANES, cfg)
    assert batch == stream
    assert [e.details for e in batch] == [e.details for e in stream]
    return batch


def accidents(events: list[Event], *, counted: bool = True) -> list[Event]:
    return [e for e in events if e.type == "accident" and (e.counts or not counted)]


def _ls_slope(v: np.ndarray, dt: float) -> float:
    """Least-squares slope of samples ``v`` spaced ``dt`` s apart."""
    return float(np.polyfit(np.arange(len(v)) * dt, v, 1)[0])


# ----------------------------------------------------------------- trucks side by side
THETA = 0.12  # rad: 1.5 sigma of the heavy noise level's yaw


def _truck(y: float, v: float, sign: float):
    """A truck at ``v`` m/s along +x in the lane at ``y``, its reported yaw alternating
    +-THETA frame by frame (``sign`` picks the phase)."""

    def fn(t):
        k = np.round(t * HZ).astype(int)
        yaw = sign * THETA * np.where(k % 2 == 0, 1.0, -1.0)
        return {"x": 100 + v * t, "y": np.full(t.shape, y), "yaw": yaw, "vx": v, "vy": 0.0}

    return fn


def test_long_trucks_side_by_side_with_yaw_noise_raise_nothing():
    # Two trucks abreast, centres 3.75 m apart: 3.75 - 2.55 = 1.2 m between them. Turned by
    # +THETA and -THETA their near front (or rear) corners lie L/2 sin + W/2 cos = 2.254 m off
    # each centre line, so the boxes cross by 2 * 2.254 - 3.75 = 0.757 m: far more than
    # lateral_overlap_m, in every frame.
    reach = T_LEN / 2 * np.sin(THETA) + T_WID / 2 * np.cos(THETA)
    assert 2 * reach - 3.75 == pytest.approx(0.757, abs=0.001)
    assert 2 * reach - 3.75 > DEFAULT.accident.lateral_overlap_m
    size = (T_LEN, T_WID)
    rec = scene({
        "A": {"fn": _truck(LANE1, 25.0, 1.0), "cls": "TRUCK", "size": size},
        "B": {"fn": _truck(LANE2, 25.0, -1.0), "cls": "TRUCK", "size": size},
    })  # fmt: skip
    # boxes along the velocity (25 m/s >= box_velocity_speed_mps): 1.2 m apart, no hit at all
    assert DEFAULT.accident.box_velocity_speed_mps <= 25.0
    assert accidents(run_both(rec), counted=False) == []
    # along the noisy yaw they cross: lateral-contact candidates, withdrawn for want of evidence
    by_yaw = replace(DEFAULT, accident=replace(DEFAULT.accident, box_velocity_speed_mps=0.0))
    cands = accidents(run_both(rec, by_yaw), counted=False)
    assert cands and {e.status for e in cands} == {"withdrawn"}
    assert all(e.details["kinds"] == ["lateral_contact"] for e in cands)


def test_side_swipe_of_trucks_with_yaw_noise_is_found_within_a_second():
    # B (lane 1) drifts left at 1 m/s from t = 5 s until its box touches A's (1.2 m: t = 6.2 s),
    # then both brake at 8 m/s^2 to a stop; yaw noise as above, speeds given.
    t_touch, decel, v0 = 6.2, 8.0, 25.0

    def speed(t):
        return np.maximum(v0 - decel * np.maximum(t - t_touch, 0.0), 0.0)

    def x(t):
        tau = np.clip(t - t_touch, 0.0, v0 / decel)
        return 100 + v0 * np.minimum(t, t_touch) + v0 * tau - 0.5 * decel * tau * tau

    def a(t):
        k = np.round(t * HZ).astype(int)
        yaw = THETA * np.where(k % 2 == 0, 1.0, -1.0)
        return {"x": x(t), "y": np.full(t.shape, LANE2), "yaw": yaw, "vx": speed(t), "vy": 0.0}

    def b(t):
        k = np.round(t * HZ).astype(int)
        drift = (t > 5.0) & (t < t_touch)
        y = LANE1 + np.clip(t - 5.0, 0.0, t_touch - 5.0)
        yaw = -THETA * np.where(k % 2 == 0, 1.0, -1.0)
        return {"x": x(t), "y": y, "yaw": yaw, "vx": speed(t), "vy": np.where(drift, 1.0, 0.0)}

    size = (T_LEN, T_WID)
    rec = scene({
        "A": {"fn": a, "cls": "TRUCK", "size": size},
        "B": {"fn": b, "cls": "TRUCK", "size": size},
    })  # fmt: skip
    (acc,) = accidents(run_both(rec))
    assert acc.status == "confirmed" and acc.track_ids == ("A", "B")
    # raised as a graze once the boxes are within 2 x contact_margin_m (B turned atan(1/25)
    # along its velocity: its front corner leads by 8.25 sin(2.3 deg) = 0.33 m), before the touch
    assert 5.0 < acc.candidate_time <= t_touch
    # confirmed when both decelerations (slopes of the speed over the 0.8 s window: 8 or 9
    # samples) reach hard_decel_mps2: worked out here from the speeds
    hard = DEFAULT.accident.hard_decel_mps2
    first = []
    for n in (8, 9):
        k = next(
            k
            for k in range(1, 20)
            if _ls_slope(speed(t_touch + (k - np.arange(n)[::-1]) / HZ), 1 / HZ) <= -hard
        )
        first.append(round(t_touch + k / HZ, 6))
    assert min(first) <= acc.detected_time <= max(first)
    assert acc.detected_time - t_touch <= 1.0


# ------------------------------------------------------------ braking of a young segment
def test_braking_read_off_a_two_sample_segment_is_no_evidence():
    # Two cars alongside graze at 25 m/s (B drifts 1.9 m towards A from t = 5 s, their boxes
    # 3.75 - 1.8 - 1.9 = 0.05 m apart). Both are then lost for 1.2 s (> max_gap_s: their
    # segments restart) and come back reporting 25 then 24 m/s: a slope of -10 m/s^2 from two
    # samples 0.1 s apart, read at a segment age of 0.1 s < brake_min_span_s. No crash: the
    # candidate is withdrawn (it was confirmed before the settled-braking rule).
    assert DEFAULT.accident.brake_min_span_s > 0.1

    def v(t):
        return np.where(np.isclose(t, 8.2), 24.0, 25.0)

    def a(t):
        return {"x": 100 + 25 * t, "y": np.full(t.shape, LANE2), "vx": v(t), "vy": 0.0}

    def b(t):
        y = LANE1 + np.clip(t - 5.0, 0.0, 1.9)
        vy = np.where((t > 5.0) & (t < 6.9), 1.0, 0.0)
        return {"x": 101 + 25 * t, "y": y, "vx": v(t), "vy": vy}

    hide = [(6.9, 8.1)]
    rec = scene({"A": {"fn": a, "hide": hide}, "B": {"fn": b, "hide": hide}})
    ev = run_both(rec)
    assert accidents(ev) == []
    assert {e.status for e in accidents(ev, counted=False)} == {"withdrawn"}
    no_span = replace(DEFAULT, accident=replace(DEFAULT.accident, brake_min_span_s=0.0))
    (false_alarm,) = accidents(run_both(rec, no_span))
    assert false_alarm.detected_time == pytest.approx(8.2)


# -------------------------------------------------------------------- the scene of a wreck
def _rear_end():
    """B (4.5 m car) at 25 m/s from x = 100 hits A standing at x = 300 in lane 1 and stops at
    contact (centre 295.5 m) at t = (295.5 - 100) / 25 = 7.82 s."""

    def b(t):
        return {"x": np.minimum(100 + 25 * t, 295.5), "y": np.full(t.shape, LANE1)}

    return {
        "A": {"fn": lambda t: {"x": np.full(t.shape, 300.0), "y": np.full(t.shape, LANE1)}},
        "B": {"fn": b},
    }


def test_a_vehicle_closing_in_on_a_wreck_and_passing_it_is_no_participant():
    # C at 25 m/s in lane 1 behind the wreck B: B's rear at 295.5 - 2.25 = 293.25 m, C's
    # front at x_C + 2.25, gap 291 - x_C. At x_C = 276 (t = 12 s) the gap is 15 m, TTC 0.6 s
    # and 15 < (90 km/h / 20)^2 = 20.25: the six rules hold against B (a hit sharing a wreck).
    # C then changes to lane 2 over 0.8 s (4.69 m/s sideways) and passes without touching:
    # laterally clear of B (1.8 m) at t = 12.1 + 1.8 / 4.69 = 12.48 s, 3 m short of B's rear.
    def c(t):
        y = LANE1 + np.clip((t - 12.1) / 0.8, 0.0, 1.0) * 3.75
        return {"x": 276 + 25 * (t - 12.0), "y": y}

    rec = scene({**_rear_end(), "C": {"fn": c, "t": (5.0, 99.0)}})
    # the scene does what is said: six-rules hits of C against B from t = 12 s
    feat, _ = recording_features(rec, LANES, DEFAULT)
    fr = feat.frames
    lf_t, lf_v = pairs.last_fast(rec.track, fr.t, fr.speed, fr.speed * 3.6 >= 30.0)
    never = np.full(len(fr.t), -np.inf)  # no vehicle kicked forward
    age = segment_age(fr.t, fr.segment_start)
    hits = pairs.accident_hits(feat, lf_t, lf_v, DEFAULT, age, never)
    names = rec.track_names[rec.track]
    c_hits = (hits.kind == 0) & (names[hits.a] == "C") & (names[hits.b] == "B")
    assert fr.t[hits.a[c_hits]].min() == pytest.approx(12.0)
    (acc,) = accidents(run_both(rec))
    assert acc.status == "confirmed" and acc.track_ids == ("A", "B")


def test_a_vehicle_crashing_into_the_wreck_joins_the_accident():
    # D at 10 m/s in lane 1 runs into the wreck B at 12 s and stops touching it: front at
    # 293.25 when its centre is at 291.0; a pile-up participant (touching B, both stopped)
    def d(t):
        return {"x": np.minimum(291.0 + 10 * (t - 12.0), 291.0), "y": np.full(t.shape, LANE1)}

    ev = run_both(scene({**_rear_end(), "D": {"fn": d, "t": (8.0, 99.0)}}))
    (acc,) = accidents(ev)
    assert acc.track_ids == ("A", "B", "D")


def test_an_impact_nobody_saw_is_found_by_the_wrecks_sliding_together():
    # A at 15 m/s in lane 1 is hit from behind at t = 5 s by B (25 m/s), unseen from 4.6 s to
    # 5.7 s (seen at 4.5 and 5.8 s: 1.3 s > max_gap_s, a new segment; at 4.5 s B is 5 m behind,
    # closing at 10 m/s: TTC 0.5 s but 5 m > (36 km/h / 20)^2 = 3.24 m, no rule held). Locked
    # together (B's front 0.3 m into A's rear) they move at 20 m/s, then from 5.3 s brake at
    # 8 m/s^2 to a stop (speeds given). B's braking counts once its segment is
    # brake_min_span_s old: 5.8 + 0.5 = 6.3 s, when both do 20 - 8 * 1.0 = 12 m/s >=
    # min_speed_kmh and both deceleration slopes (over braking samples only) are -8 m/s^2:
    # the braking-contact hit, evidence by itself.
    t_imp, t_brake, v1, decel = 5.0, 5.3, 20.0, 8.0
    assert 5.8 + DEFAULT.accident.brake_min_span_s == pytest.approx(6.3)

    def va(t):
        after = np.maximum(v1 - decel * np.maximum(t - t_brake, 0.0), 0.0)
        return np.where(t <= t_imp, 15.0, after)

    def xa(t):
        tau = np.clip(t - t_brake, 0.0, v1 / decel)
        after = (
            275.0 + v1 * np.clip(t - t_imp, 0.0, t_brake - t_imp) + v1 * tau - 0.5 * decel * tau**2
        )
        return np.where(t <= t_imp, 200.0 + 15.0 * t, after)

    def a(t):
        return {"x": xa(t), "y": np.full(t.shape, LANE1), "vx": va(t), "vy": 0.0}

    def b(t):
        before = 275.0 - 4.2 - 25.0 * (t_imp - t)
        x = np.where(t <= t_imp, before, xa(t) - 4.2)
        return {
            "x": x,
            "y": np.full(t.shape, LANE1),
            "vx": np.where(t <= t_imp, 25.0, va(t)),
            "vy": 0.0,
        }

    rec = scene({"A": {"fn": a}, "B": {"fn": b, "hide": [(4.55, 5.75)]}})
    (acc,) = accidents(run_both(rec))
    assert acc.status == "confirmed" and acc.track_ids == ("A", "B")
    # (the boxes, smoothed causally, also overlap by lateral_overlap_m when B reappears at 5.8 s:
    # a lateral-contact candidate; and A was kicked from 15 to 20 m/s at 5.0 s, push_dv_mps,
    # with B 0.3 m into it 0.8 s later: a pushed candidate, a rear contact, which A's braking
    # since 5.3 s, in a segment seen all along, confirms at the next frame)
    assert acc.candidate_time == pytest.approx(5.8)
    assert {"pushed", "braking_contact"} <= set(acc.details["kinds"])
    assert acc.detected_time == pytest.approx(5.9)
    # the braking-contact hit alone finds it at 6.3 s; without it (and the lateral and pushed
    # rules) nothing does
    a_cfg = replace(DEFAULT.accident, lateral_enabled=False, pushed_enabled=False)
    (alone,) = accidents(run_both(rec, replace(DEFAULT, accident=a_cfg)))
    assert alone.details["kinds"] == ["braking_contact"]
    assert alone.candidate_time is None  # raised and confirmed in one frame
    assert alone.detected_time == pytest.approx(6.3)
    off = replace(DEFAULT, accident=replace(a_cfg, braking_contact_enabled=False))
    assert accidents(run_both(rec, off)) == []


# ------------------------------------------------------------------- the end of the input
RULES = AssemblerRules(
    type="accident", mode="evidence", horizon_s=2.5, require_evidence=True,
    merge_radius_m=30.0, merge_gap_s=5.0, confidence=0.9, scene_hold_s=300.0, successor_s=3.0,
)  # fmt: skip


def _side_hit(t: float) -> Hit:
    return Hit("lateral_contact", "A", "B", 500.0, 7.0, "2", t, False, contact=True)


def _ev(braking=()) -> Evidence:
    return Evidence((), (), frozenset(), frozenset(braking))


def test_a_bare_contact_the_input_ends_on_is_withdrawn_one_with_evidence_stays_a_candidate():
    asm = PairAssembler(RULES)
    asm.step(89.5, [_side_hit(89.5)], lambda: _ev())
    asm.finish(89.9)  # 0.4 s later: nothing but the touch was seen
    assert [e.status for e in asm.events()] == ["withdrawn"]
    asm = PairAssembler(RULES)
    asm.step(89.5, [_side_hit(89.5)], lambda: _ev(braking=("A",)))
    asm.finish(89.9)  # one of two vehicles braking hard: a side contact still undecided
    assert [e.status for e in asm.events()] == ["candidate"]
