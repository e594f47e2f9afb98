"""Near misses from the surrogate safety measures (roadwatch.rules.near_miss and the conflicts
stage): one definition for the ``near_miss`` event and the conflicts table, the smoothed TTC
(not one noisy frame) deciding it, the event known half a smoothing window after its frame, in
the batch and the live driver alike.

Scenes on ``straight_road()`` (lane 1 at y = 5.375 m, travel along +x), velocities given, so
gap and closing speed are exact and their smoothing line reproduces them where they are linear.
"""

from __future__ import annotations

from dataclasses import replace
from itertools import combinations

import numpy as np
import pytest

from roadwatch.config import load_config
from roadwatch.events import Event
from roadwatch.pipeline.batch import recording_features, usable_rows
from roadwatch.pipeline.detect import detect, run_stream
from roadwatch.pipeline.stages.conflicts import conflicts
from roadwatch.recording import Recording
from roadwatch.road.lanes import straight_road

LANES = straight_road()
LANE1 = 5.375
CAR = 4.5  # a CAR's class length (m)
DEFAULT = load_config("default")


def _recording(tracks: dict[str, tuple[np.ndarray, np.ndarray]], t: np.ndarray, hz: float,
               noise_m: float = 0.0, seed: int = 0) -> Recording:  # fmt: skip
    """Cars in lane 1: ``tracks[name] = (x, vx)`` per frame time ``t``; positions with
    ``noise_m`` of noise (velocities then not given: the detector estimates them)."""
    rng = np.random.default_rng(seed)
    cols: dict[str, list[np.ndarray]] = {k: [] for k in ("t", "id", "x", "y", "vx", "vy")}
    for name, (x, vx) in tracks.items():
        n = len(t)
        cols["t"].append(t)
        cols["id"].append(np.full(n, name))
        cols["x"].append(x + rng.normal(0.0, noise_m, n) if noise_m else x)
        cols["y"].append(np.full(n, LANE1) + (rng.normal(0.0, noise_m, n) if noise_m else 0.0))
        cols["vx"].append(np.full(n, np.nan) if noise_m else vx)
        cols["vy"].append(np.full(n, np.nan) if noise_m else np.zeros(n))
    c = {k: np.concatenate(v) for k, v in cols.items()}
    return Recording.from_columns(
        c["t"], c["id"], c["x"], c["y"], classes=np.full(len(c["t"]), "CAR"),
        frame=np.round(c["t"] * hz).astype(np.int64), vx=c["vx"], vy=c["vy"],
    )  # fmt: skip


def _closing_scene(hz: float, duration: float = 12.0) -> tuple[Recording, float, float]:
    """L at 20 m/s; F behind it at 30 m/s, bumper gap ``40.5 - 10 t`` m (TTC ``4.05 - t`` s),
    until the gap is 5.5 m (t = 3.5 s): then F brakes at 12 m/s2 to L's speed (over 10/12 s,
    shedding 10**2 / 24 m of gap) and follows 4/3 m behind. Returns the recording, the time the
    TTC reaches 1 s (3.05 s) and the first frame time after it."""
    t = np.round(np.arange(0.0, duration, 1.0 / hz), 6)
    x_l = 300.0 + 20.0 * t
    tb, dec = 3.5, 12.0
    tau = np.clip(t - tb, 0.0, 10.0 / dec)
    x_f0 = 300.0 - CAR - 40.5
    x_f = np.where(t < tb, x_f0 + 30.0 * t, x_f0 + 30.0 * tb + 30.0 * tau - 0.5 * dec * tau**2)
    x_f = x_f + np.where(t > tb + 10.0 / dec, 20.0 * (t - tb - 10.0 / dec), 0.0)
    v_f = np.where(t < tb, 30.0, 30.0 - dec * tau)
    rec = _recording({"L": (x_l, np.full(len(t), 20.0)), "F": (x_f, v_f)}, t, hz)
    first = float(t[t > 3.05 + 1e-9][0])
    return rec, 3.05, first


def _both(rec: Recording, cfg=DEFAULT) -> list[Event]:
    batch = detect(rec, LANES, cfg)
    live = run_stream(rec, LANES, cfg)
    assert batch == live
    assert [e.details for e in batch] == [e.details for e in live]
    return [e for e in batch if e.type == "near_miss"]


def _conflicts(rec: Recording, cfg=DEFAULT):
    rec = usable_rows(rec, cfg)
    feat, _ = recording_features(rec, LANES, cfg)
    return conflicts(feat, rec, cfg.safety)


@pytest.mark.parametrize("hz", [10.0, 25.0])
def test_a_closing_follower_is_a_near_miss_at_its_first_frame_under_the_threshold(hz: float):
    rec, _, first = _closing_scene(hz)
    (nm,) = _both(rec)
    assert nm.track_ids == ("F", "L") and nm.status == "confirmed" and nm.lane_id == "1"
    # the first frame with TTC <= 1 s, its window (0.4 s each side) all before the braking
    assert nm.start_time == pytest.approx(first)
    gap = 40.5 - 10.0 * first
    assert nm.details["gap_m"] == pytest.approx(gap, abs=1e-3)
    assert nm.details["ttc_s"] == pytest.approx(gap / 10.0, abs=1e-3)
    assert nm.details["speed_kmh"] == pytest.approx(108.0) and nm.details["other_speed_kmh"] == 72.0
    # known once that window is complete: half of smooth_s later, at the next frame at the latest
    half = DEFAULT.safety.smooth_s / 2
    assert first + half <= nm.candidate_time + 1e-9 <= first + half + 1.0 / hz + 1e-9
    assert nm.detected_time - nm.candidate_time == pytest.approx(
        DEFAULT.near_miss.confirm_after_s, abs=1.0 / hz + 1e-9
    )


def test_the_near_miss_is_a_conflict_of_the_same_pair():
    rec, _, _ = _closing_scene(10.0)
    (nm,) = _both(rec)
    (c,) = [c for c in _conflicts(rec) if (c.follower, c.leader) == ("F", "L")]
    assert c.type == "rear_end"
    assert c.start_s <= nm.start_time <= c.end_s
    # the smallest TTC comes later, while F brakes: below the near miss's first frame's
    assert c.min_ttc_s <= nm.details["ttc_s"] + 1e-3 <= DEFAULT.near_miss.ttc_s + 1e-3


def test_a_threshold_between_the_frames_moves_the_near_miss():
    # at 1.5 s the TTC (4.05 - t) is reached at 2.55 s: first frame 2.6 s
    cfg = replace(DEFAULT, near_miss=replace(DEFAULT.near_miss, ttc_s=1.5))
    rec, _, _ = _closing_scene(10.0)
    (nm,) = _both(rec, cfg)
    assert nm.start_time == pytest.approx(2.6)


def test_closing_too_slowly_or_too_slow_is_no_near_miss():
    rec, _, _ = _closing_scene(10.0)
    cfg = replace(DEFAULT, near_miss=replace(DEFAULT.near_miss, min_closing_mps=10.5))
    assert not _both(rec, cfg)  # closing at 10 m/s at most
    cfg = replace(DEFAULT, near_miss=replace(DEFAULT.near_miss, min_speed_kmh=110.0))
    assert not _both(rec, cfg)  # F at 108 km/h at most


def test_a_recording_that_ends_before_the_window_is_complete_has_no_near_miss():
    # the first frame under 1 s is 3.1 s; its window completes at 3.5 s, after the end
    rec, _, first = _closing_scene(10.0, duration=3.35)
    assert first == pytest.approx(3.1)
    assert not _both(rec)


@pytest.mark.parametrize("seed", [1, 7])
def test_noise_alone_raises_no_near_miss(seed: int):
    """Two cars at 8 m/s, 4 m apart, never closing; 0.5 m of position noise at 25 Hz digs the
    raw per-frame TTC below 1 s while closing at 3 m/s, after the tracks' first second too, and
    restarts a track now and then (a jump over ``kinematics.max_jump_mps``), whose first speeds
    are far off; the smoothed TTC over settled speeds does not go there."""
    hz, v = 25.0, 8.0
    t = np.round(np.arange(0.0, 30.0, 1.0 / hz), 6)
    x_l = 300.0 + v * t
    rec = _recording({"L": (x_l, t * 0 + v), "F": (x_l - CAR - 4.0, t * 0 + v)}, t, hz,
                     noise_m=0.5, seed=seed)  # fmt: skip
    feat, _ = recording_features(usable_rows(rec, DEFAULT), LANES, DEFAULT)
    m = DEFAULT.near_miss
    raw = (
        (feat.ctx.ttc_s <= m.ttc_s)
        & (feat.ctx.closing_mps >= m.min_closing_mps)
        & (feat.frames.t >= 1.0)
    )
    assert raw.any()  # what the raw per-frame TTC says
    assert not _both(rec)


@pytest.mark.parametrize(("hz", "seed"), [(10.0, 1), (25.0, 2)])
def test_every_near_miss_of_weaving_traffic_is_a_conflict(hz: float, seed: int):
    from tests.pipeline.test_pipeline_conflicts import _weaving

    rec = _weaving(hz, seed)
    nms = _both(rec)
    assert len(nms) >= 10
    by_pair: dict[frozenset[str], list] = {}
    for c in _conflicts(rec):
        by_pair.setdefault(frozenset((c.follower, c.leader)), []).append(c)
    for nm in nms:  # its first hit's pair (hits sharing a vehicle join one near miss)
        cs = [
            c for a, b in combinations(nm.track_ids, 2) for c in by_pair.get(frozenset((a, b)), [])
        ]
        assert any(
            c.start_s <= nm.start_time <= c.end_s and c.min_ttc_s <= nm.details["ttc_s"] + 5e-4
            for c in cs
        ), nm


@pytest.mark.parametrize(("hold_s", "found"), [(0.3, True), (2.0, False)])
def test_a_near_miss_can_ask_its_ttc_to_hold(hold_s: float, found: bool):
    # the TTC is under 1 s from 3.1 s while F closes at 3 m/s or more: until it has braked
    # (10 - 12 (t - 3.5)) to 3 m/s at 4.08 s, about a second
    cfg = replace(DEFAULT, near_miss=replace(DEFAULT.near_miss, min_duration_s=hold_s))
    rec, _, first = _closing_scene(10.0)
    nms = _both(rec, cfg)
    assert bool(nms) == found
    if found:
        (nm,) = nms
        assert nm.start_time == pytest.approx(first)  # where the run began
        half = DEFAULT.safety.smooth_s / 2
        assert nm.candidate_time >= first + hold_s + half - 1e-9
