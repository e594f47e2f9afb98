"""Kinematics: causal window regression, segments at gaps and jumps, stream == batch."""

from __future__ import annotations

import numpy as np
import pytest

from roadwatch.config import load_config
from roadwatch.road.kinematics import KinematicsState, track_kinematics


@pytest.fixture
def kcfg():
    return load_config("default").kinematics.__class__(
        window_s=1.0,
        max_samples=8,
        accel_window_s=1.0,
        max_gap_s=1.0,
        max_jump_mps=60.0,
        use_given_velocity=True,
        min_heading_speed_mps=1.0,
    )


def _first(n: int) -> np.ndarray:
    f = np.zeros(n, dtype=bool)
    f[0] = True
    return f


def test_constant_velocity_irregular_times(kcfg):
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.05, 0.15, 40))
    x = 3.0 + 20.0 * t
    y = -1.0 - 5.0 * t
    k = track_kinematics(t, x, y, _first(40), kcfg)
    assert np.isnan(k.speed[0])
    np.testing.assert_allclose(k.vx[1:], 20.0, rtol=1e-9)
    np.testing.assert_allclose(k.vy[1:], -5.0, rtol=1e-9)
    np.testing.assert_allclose(k.speed[1:], np.hypot(20, 5), rtol=1e-9)
    # speed is constant: acceleration 0 once two speeds exist
    np.testing.assert_allclose(k.accel[2:], 0.0, atol=1e-6)


def test_constant_acceleration_slope_is_velocity_at_window_mean_time(kcfg):
    t = np.arange(30) * 0.1
    a = 2.0
    x = 0.5 * a * t * t
    k = track_kinematics(t, x, np.zeros(30), _first(30), kcfg)
    # LSQ slope of a quadratic over samples t_i = derivative at the samples' mean time
    for i in (3, 10, 29):
        lo = max(0, i - kcfg.max_samples + 1)
        w = t[lo : i + 1]
        w = w[t[i] - w <= kcfg.window_s]
        assert k.vx[i] == pytest.approx(a * w.mean(), rel=1e-9)
    # speed rises linearly at a after the window is full: accel == a
    assert k.accel[20] == pytest.approx(a, rel=1e-6)


def test_gap_and_jump_restart_the_segment(kcfg):
    t = np.array([0.0, 0.1, 0.2, 1.5, 1.6, 1.7, 1.8])
    x = np.array([0.0, 1.0, 2.0, 15.0, 16.0, 100.0, 101.0])  # gap at 1.5, jump at 1.7
    k = track_kinematics(t, x, np.zeros(7), _first(7), kcfg)
    assert list(k.segment_start) == [True, False, False, True, False, True, False]
    assert np.isnan(k.speed[[0, 3, 5]]).all()
    assert k.vx[4] == pytest.approx(10.0)
    assert k.vx[6] == pytest.approx(10.0)


def test_given_velocity_wins(kcfg):
    t = np.arange(5) * 0.1
    x = 10.0 * t
    vx = np.array([np.nan, 7.0, np.nan, 7.0, 7.0])
    vy = np.array([np.nan, 0.0, np.nan, 0.0, 0.0])
    k = track_kinematics(t, x, np.zeros(5), _first(5), kcfg, vx, vy)
    assert list(np.round(k.vx[1:], 9)) == [7.0, 10.0, 7.0, 7.0]


def test_stream_state_equals_batch_bit_for_bit(kcfg):
    rng = np.random.default_rng(7)
    n_tracks, n = 5, 60
    t = np.cumsum(rng.uniform(0.03, 0.2, n))
    t[30:] += 1.5  # a gap for every track
    xs = rng.normal(0, 0.3, (n_tracks, n)) + 25.0 * t
    ys = rng.normal(0, 0.3, (n_tracks, n))
    state = KinematicsState(kcfg, capacity=2)
    state.grow(n_tracks)
    slots = np.arange(n_tracks)
    live = [state.update(slots, np.full(n_tracks, t[i]), xs[:, i], ys[:, i]) for i in range(n)]
    for tr in range(n_tracks):
        b = track_kinematics(t, xs[tr], ys[tr], _first(n), kcfg)
        s_speed = np.array([k.speed[tr] for k in live])
        s_acc = np.array([k.accel[tr] for k in live])
        np.testing.assert_array_equal(s_speed, b.speed)
        np.testing.assert_array_equal(s_acc, b.accel)
