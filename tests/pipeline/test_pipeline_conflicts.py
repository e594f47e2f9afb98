"""The conflicts stage (roadwatch.pipeline.stages.conflicts): the live class gives the conflicts
the batch function gives, field by field, on weaving traffic with cut-ins and vehicles moving in
behind others, at 10 and 25 Hz, with noise and dropped detections; a PET worked out in closed
form comes out of both drivers; and a pair followed for minutes keeps a bounded ring."""

from __future__ import annotations

import math

import numpy as np
import pytest

from roadwatch.config import load_config
from roadwatch.pipeline.batch import recording_features, usable_rows
from roadwatch.pipeline.stages.conflicts import conflicts
from roadwatch.pipeline.stream import StreamDetector, iter_frames
from roadwatch.recording import Recording
from roadwatch.road.lanes import straight_road

LANES = straight_road()
LANE_Y = (5.375, 9.125, 12.875)
CAR = 4.5  # a CAR's class length (m)


def _weaving(hz: float, seed: int, duration_s: float = 40.0) -> Recording:
    """Three lanes of close traffic (12-30 m apart, 18-32 m/s) in which every vehicle changes to
    a neighbouring lane once, over 2 s at a random time; positions with 0.15 m of noise, 3 %
    of detections dropped."""
    rng = np.random.default_rng(seed)
    t = np.round(np.arange(0.0, duration_s, 1.0 / hz), 6)
    cols: dict[str, list[np.ndarray]] = {k: [] for k in ("t", "id", "x", "y")}
    k = 0
    for lane in range(3):
        x0 = 0.0
        for _ in range(14):
            x0 -= rng.uniform(12.0, 30.0)
            v = rng.uniform(18.0, 32.0)
            target = lane + (1 if lane == 0 else -1 if lane == 2 else rng.choice([-1, 1]))
            tc = rng.uniform(3.0, duration_s - 5.0)
            y = np.interp(t, [tc, tc + 2.0], [LANE_Y[lane], LANE_Y[target]])
            x = 200.0 + x0 + v * t
            keep = (x > 50.0) & (x < 950.0) & (rng.uniform(size=len(t)) > 0.03)
            n = int(keep.sum())
            cols["t"].append(t[keep])
            cols["id"].append(np.full(n, f"v{k}"))
            cols["x"].append(x[keep] + rng.normal(0.0, 0.15, n))
            cols["y"].append(y[keep] + rng.normal(0.0, 0.15, n))
            k += 1
    tt = np.concatenate(cols["t"])
    return Recording.from_columns(
        timestamp=tt,
        track_id=np.concatenate(cols["id"]),
        x=np.concatenate(cols["x"]),
        y=np.concatenate(cols["y"]),
        frame=np.round(tt * hz).astype(np.int64),
    )


def _batch(rec: Recording, cfg):
    rec = usable_rows(rec, cfg)
    feat, _ = recording_features(rec, LANES, cfg)
    return conflicts(feat, rec, cfg.safety)


def _live(rec: Recording, cfg, det: StreamDetector | None = None):
    det = det or StreamDetector(LANES, cfg)
    out = []
    for t, cols in iter_frames(rec):
        ids = cols.pop("track_id")
        det.push(t, ids, cols.pop("x"), cols.pop("y"), **cols)
        out += det.take_conflicts()
    det.finish()
    out += det.take_conflicts()
    return sorted(out, key=lambda c: (c.time, c.follower, c.leader))


def _same(a, b) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        for f in x.__dataclass_fields__:
            u, v = getattr(x, f), getattr(y, f)
            if isinstance(u, float) and not (math.isnan(u) and math.isnan(v)):
                # the two sum the smoothing windows in other orders
                assert u == pytest.approx(v, rel=1e-6, abs=1e-6), (f, x, y)
            elif not isinstance(u, float):
                assert u == v, (f, x, y)


@pytest.mark.parametrize("preset", ["default", "paper"])
@pytest.mark.parametrize(("hz", "seed"), [(10.0, 1), (25.0, 2)])
def test_live_conflicts_are_the_batch_conflicts(preset: str, hz: float, seed: int) -> None:
    cfg = load_config(preset).with_(safety={"ttc_max_s": 4.0, "pet_max_s": 1.0})
    rec = _weaving(hz, seed)
    batch = _batch(rec, cfg)
    assert len(batch) >= 20
    assert sum(c.type == "lane_change" for c in batch) >= 5
    assert sum(math.isfinite(c.pet_s) for c in batch) >= 3
    _same(batch, _live(rec, cfg))


def _two(t: np.ndarray, f: tuple, lead: tuple) -> Recording:
    (xf, yf), (xl, yl) = f, lead
    n = len(t)
    return Recording.from_columns(
        timestamp=np.concatenate([t, t]),
        track_id=np.array(["f"] * n + ["l"] * n),
        x=np.concatenate([xf, xl]),
        y=np.concatenate([yf, yl]),
        frame=np.concatenate([np.arange(n)] * 2),
    )


@pytest.mark.parametrize("who", ["leader cuts in", "follower moves in"])
def test_pet_of_a_lane_change_from_both_drivers(who: str) -> None:
    """At 10 Hz, follower 30 m/s, leader 28 m/s; one of them changes lanes over t = 2..4 s.
    Cut-in: the PET runs from the frame the leader is in the follower's path until the
    follower's front reaches the leader's rear of that frame. Moving in: from the leader's rear
    passing the follower's front of its first frame in the lane until that frame."""
    hz = 10.0
    t = np.round(np.arange(0.0, 6.0, 1.0 / hz), 6)
    xf = 100.0 + 30.0 * t
    xl = 100.0 + 30.0 * 3.0 + 12.0 + 28.0 * (t - 3.0)
    moving = np.interp(t, [2.0, 4.0], [LANE_Y[1], LANE_Y[0]])
    still = np.full(len(t), LANE_Y[0])
    cut_in = who == "leader cuts in"
    rec = _two(t, (xf, still if cut_in else moving), (xl, moving if cut_in else still))
    cfg = load_config().with_(safety={"ttc_max_s": 3.0, "smooth_s": 0.0})
    (c,) = _batch(rec, cfg)
    assert c.type == "lane_change"
    # the first frame the mover's centre is in lane 1 (its boundary at y = 7.25 m) and the boxes
    # overlap laterally by 0.3 m (lanes.leader_lateral_margin_m)
    width = float(rec.width[0])
    k = int(np.flatnonzero((moving < 7.25) & (np.abs(moving - still) <= width - 0.3))[0])
    t0 = float(t[k])
    if cut_in:
        expected = (xl[k] - CAR / 2 - CAR / 2 - 100.0) / 30.0 - t0
    else:
        expected = t0 - (xf[k] + CAR / 2 - (100.0 + 90.0 + 12.0 - CAR / 2 - 28.0 * 3.0)) / 28.0
    assert c.pet_s == pytest.approx(expected, abs=1e-6)
    _same([c], _live(rec, cfg))
    # beyond the PET horizon the PET is not looked for, by either driver
    short = load_config().with_(
        safety={"ttc_max_s": 3.0, "smooth_s": 0.0, "pet_horizon_s": 0.5 * expected}
    )
    (c2,) = _batch(rec, short)
    assert math.isnan(c2.pet_s)
    _same([c2], _live(rec, short))


def test_a_pair_followed_for_minutes_keeps_a_bounded_ring() -> None:
    """Closing at 0.2 m/s behind a leader for 3 min at 25 Hz (4,500 frames of one encounter,
    the gap from 36.5 m to 0.5 m): one conflict, the same live, from a ring of at most 64
    frames."""
    hz = 25.0
    t = np.round(np.arange(0.0, 180.0, 1.0 / hz), 6)
    y = np.full(len(t), LANE_Y[0])
    rec = _two(t, (100.0 + 4.0 * t, y), (141.0 + 3.8 * t, y))
    cfg = load_config().with_(safety={"ttc_max_s": 3.0})
    det = StreamDetector(LANES, cfg)
    (c,) = live = _live(rec, cfg, det)
    assert c.end_s - c.start_s == pytest.approx(180.0 - 1.0 / hz)
    _same(_batch(rec, cfg), live)
    assert det._conflicts._ring.shape[1] <= 64
