"""Surrogate safety measures on a straight road (lanes 1-3 at y = 5.375, 9.125, 12.875 m), with
vehicles whose TTC, DRAC, TET and PET follow from their motion in closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from roadwatch.config import load_config
from roadwatch.pipeline.batch import recording_features
from roadwatch.pipeline.stages.conflicts import conflicts
from roadwatch.recording import Recording
from roadwatch.road.lanes import straight_road
from roadwatch.rules.ssm import drac, mttc

LANE_Y = {"1": 5.375, "2": 9.125}
CAR = 4.5  # the class length of a CAR (m)
LANES = straight_road()


def _cfg(**safety):
    return load_config().with_(safety=safety).safety


def _recording(t, tracks):
    """``tracks``: {id: (x(t), y(t), speed(t))} arrays over ``t``; velocities given along +x."""
    ts, ids, xs, ys, vx = [], [], [], [], []
    for tid, (x, y, v) in tracks.items():
        ts.append(t)
        ids.append(np.full(len(t), tid))
        xs.append(x)
        ys.append(y)
        vx.append(v)
    n = len(t) * len(tracks)
    return Recording.from_columns(
        np.concatenate(ts),
        np.concatenate(ids),
        np.concatenate(xs),
        np.concatenate(ys),
        classes=np.full(n, "CAR"),
        vx=np.concatenate(vx),
        vy=np.zeros(n),
    )


def _found(rec, cfg):
    feat, _ = recording_features(rec, LANES, load_config())
    return conflicts(feat, rec, cfg)


def _braking_approach(t: np.ndarray):
    """Follower at 30 m/s brakes at 6 m/s2 from t = 1 s to the leader's 20 m/s; the leader
    drives 20 m/s, 30 m ahead (centre to centre) at t = 0."""
    tb, a = 1.0, 6.0
    te = tb + 10.0 / a  # reaches 20 m/s
    vf = np.where(t < tb, 30.0, np.where(t < te, 30.0 - a * (t - tb), 20.0))
    xf = np.where(
        t < tb,
        100.0 + 30.0 * t,
        np.where(
            t < te,
            100.0 + 30.0 * tb + 30.0 * (t - tb) - 0.5 * a * (t - tb) ** 2,
            100.0 + 30.0 * tb + 30.0 * (te - tb) - 0.5 * a * (te - tb) ** 2 + 20.0 * (t - te),
        ),
    )
    xl = 130.0 + 20.0 * t
    y = np.full(len(t), LANE_Y["1"])
    return t, xf, xl, vf, y


@pytest.mark.parametrize("hz", [10.0, 25.0])
def test_braking_approach_gives_its_minimum_ttc_drac_and_tet(hz):
    t = np.arange(0.0, 12.0, 1.0 / hz)
    t, xf, xl, vf, y = _braking_approach(t)
    rec = _recording(t, {"f": (xf, y, vf), "l": (xl, y, np.full(len(t), 20.0))})
    cfg = _cfg(ttc_max_s=3.0, smooth_s=0.0)
    (c,) = _found(rec, cfg)
    # the truth on a fine clock: gap = distance between centres - a car length
    tt = np.linspace(0.0, 11.0, 200001)
    _, xf_f, xl_f, vf_f, _ = _braking_approach(tt)
    gap = xl_f - xf_f - CAR
    dv = vf_f - 20.0
    ttc = np.where(dv > 0, gap / np.where(dv > 0, dv, 1.0), np.inf)
    assert c.type == "rear_end" and (c.follower, c.leader) == ("f", "l")
    assert c.min_ttc_s == pytest.approx(ttc.min(), abs=0.02)
    assert c.min_ttc_s == pytest.approx(c.gap_m / c.closing_mps)  # the row's own two values
    # the minimum is flat: the TTC at the reported time is the minimum
    assert ttc[np.searchsorted(tt, c.time)] == pytest.approx(ttc.min(), abs=0.02)
    assert c.max_drac_mps2 == pytest.approx((dv**2 / (2 * gap)).max(), rel=0.02)
    dt = tt[1] - tt[0]
    assert c.tet_s == pytest.approx((ttc <= 3.0).sum() * dt, abs=1.5 / hz)
    assert c.tit_s2 == pytest.approx(np.where(ttc <= 3.0, 3.0 - ttc, 0.0).sum() * dt, rel=0.1)
    assert c.severity == ("high" if ttc.min() <= 0.5 else "medium" if ttc.min() <= 1.0 else "low")
    assert math.isnan(c.pet_s)  # no lane change: PET is not defined
    # a threshold just above the minimum finds it, one just below does not
    assert len(_found(rec, _cfg(ttc_max_s=ttc.min() + 0.05, smooth_s=0.0))) == 1
    assert _found(rec, _cfg(ttc_max_s=ttc.min() - 0.05, smooth_s=0.0)) == []


def test_opening_gap_and_equal_speeds_are_no_conflict():
    t = np.arange(0.0, 20.0, 0.1)
    y = np.full(len(t), LANE_Y["1"])
    rec = _recording(
        t,
        {
            "slow": (100.0 + 20.0 * t, y, np.full(len(t), 20.0)),  # 12 m behind "fast", opening
            "fast": (116.5 + 25.0 * t, y, np.full(len(t), 25.0)),
        },
    )
    assert _found(rec, _cfg(ttc_max_s=3.0)) == []


def test_cut_in_is_a_lane_change_conflict_with_its_pet():
    hz = 10.0
    t = np.arange(0.0, 6.0, 1.0 / hz)
    # follower in lane 1 at 30 m/s; the leader at 28 m/s in lane 2 changes into lane 1 over
    # t = 2..4 s, its centre 12 m ahead of the follower's at t = 3 s (gap 7.5 m, closing 2 m/s)
    xf = 100.0 + 30.0 * t
    xl = 100.0 + 30.0 * 3.0 + 12.0 + 28.0 * (t - 3.0)
    yl = np.interp(t, [2.0, 4.0], [LANE_Y["2"], LANE_Y["1"]])
    y1 = np.full(len(t), LANE_Y["1"])
    rec = _recording(
        t, {"f": (xf, y1, np.full(len(t), 30.0)), "l": (xl, yl, np.full(len(t), 28.0))}
    )
    found = _found(rec, _cfg(ttc_max_s=3.0, smooth_s=0.0))
    assert len(found) == 1
    c = found[0]
    assert c.type == "lane_change" and (c.follower, c.leader) == ("f", "l")
    # the first frame with the leader's centre in lane 1 (boundary at y = 7.25 m) and its box
    # in the follower's path (overlapping it laterally by 0.3 m: lanes.leader_lateral_margin_m)
    width = float(rec.width[0])
    k = int(np.flatnonzero((yl < 7.25) & (np.abs(yl - y1) <= width - 0.3))[0])
    t0 = t[k]
    rear = xl[k] - CAR / 2  # the merge point: the leader's rear then
    pet = (rear - CAR / 2 - 100.0) / 30.0 - t0  # when the follower's front gets there
    assert c.pet_s == pytest.approx(pet, abs=1e-6)
    # TTC: after the cut-in gap / 2 m/s, smallest at the end of the run
    gap_end = xl[-1] - xf[-1] - CAR
    assert c.min_ttc_s == pytest.approx(gap_end / 2.0, abs=0.02)
    # PET alone makes it a conflict when the threshold allows it
    assert len(_found(rec, _cfg(ttc_max_s=0.1, pet_max_s=pet + 0.01, smooth_s=0.0))) == 1
    assert _found(rec, _cfg(ttc_max_s=0.1, pet_max_s=pet - 0.01, smooth_s=0.0)) == []


@pytest.mark.parametrize(
    ("gap", "dv", "da", "expected"),
    [
        (20.0, 5.0, 0.0, 4.0),  # the plain TTC
        (20.0, 5.0, 1.0, -5.0 + math.sqrt(25.0 + 40.0)),  # 0.5 t^2 + 5 t - 20 = 0
        (20.0, 5.0, -2.0, math.inf),  # -t^2 + 5 t - 20 = 0 has no root: never closes
        (20.0, -1.0, 2.0, 5.0),  # opening now, closing later: t^2 - t - 20 = 0
        (-0.5, 3.0, 0.0, 0.0),  # overlapping already
    ],
)
def test_mttc_roots(gap, dv, da, expected):
    assert float(mttc(np.array([gap]), np.array([dv]), np.array([da]))[0]) == pytest.approx(
        expected
    )


@pytest.mark.parametrize(
    ("gap", "dv", "expected"),
    [(10.0, 4.0, 0.8), (2.0, 6.0, 9.0), (10.0, -3.0, 0.0), (0.0, 2.0, math.inf)],
)
def test_drac(gap, dv, expected):
    assert float(drac(np.array([gap]), np.array([dv]))[0]) == pytest.approx(expected)


def test_smoothing_keeps_a_steady_approach_and_damps_noise():
    """Closing at a steady 2 m/s from 20 m: noise of 0.5 m/s on the follower's given speed digs
    a deeper false minimum without the 0.8-s mean than with it."""
    hz = 10.0
    t = np.arange(0.0, 6.0, 1.0 / hz)
    rng = np.random.default_rng(3)
    y = np.full(len(t), LANE_Y["1"])
    xf = 100.0 + 22.0 * t
    rec = _recording(
        t,
        {
            "f": (xf, y, 22.0 + rng.normal(0.0, 0.5, len(t))),
            "l": (124.5 + 20.0 * t, y, np.full(len(t), 20.0)),
        },
    )
    truth = (124.5 + 20.0 * t[-1] - xf[-1] - CAR) / 2.0  # the smallest true TTC: at the end
    raw = _found(rec, _cfg(ttc_max_s=20.0, smooth_s=0.0))[0].min_ttc_s
    smooth = _found(rec, _cfg(ttc_max_s=20.0, smooth_s=0.8))[0].min_ttc_s
    assert raw < smooth
    assert abs(smooth - truth) < abs(raw - truth) and smooth == pytest.approx(truth, rel=0.1)
