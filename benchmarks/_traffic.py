"""Synthetic highway traffic for the bag and batch benchmarks (not a benchmark itself).

Three lanes of ``straight_road()`` (1 km), vehicles evenly spaced per lane at 85 / 100 / 115
km/h wrapping around the kilometre (a new track id each lap), plus one car standing on the
shoulder: ``n_objects`` objects in every frame.
"""

from __future__ import annotations

import numpy as np

from roadwatch.recording import Recording

ROAD_LENGTH_M = 1000.0
LANE_Y_M = (5.375, 9.125, 12.875)  # centres of lanes 1, 2, 3 of straight_road()
LANE_SPEED_KMH = (85.0, 100.0, 115.0)
SHOULDER_Y_M = 1.75
TRACK_STRIDE = 100_000  # track id = slot * stride + lap


def traffic(
    minutes: float = 15.0, rate_hz: float = 25.0, n_objects: int = 40, t0: float = 1.7e9
) -> Recording:
    """A recording of ``minutes`` at ``rate_hz`` with ``n_objects`` per frame (timestamps on
    whole nanoseconds from ``t0`` s)."""
    n_frames = round(minutes * 60 * rate_hz)
    frame = np.arange(n_frames)
    t = frame / rate_hz
    movers = n_objects - 1
    slot = np.arange(movers)
    lane = slot % 3
    per_lane = np.bincount(lane, minlength=3)
    rank = slot // 3
    x0 = rank * ROAD_LENGTH_M / per_lane[lane]
    v = np.asarray(LANE_SPEED_KMH)[lane] / 3.6
    dist = x0[None, :] + v[None, :] * t[:, None]
    lap = np.floor(dist / ROAD_LENGTH_M)
    x = dist - lap * ROAD_LENGTH_M
    y = np.broadcast_to(np.asarray(LANE_Y_M)[lane], x.shape)
    tid = slot[None, :] * TRACK_STRIDE + lap.astype(np.int64)
    x = np.concatenate([x, np.full((n_frames, 1), 500.0)], axis=1)
    y = np.concatenate([y, np.full((n_frames, 1), SHOULDER_Y_M)], axis=1)
    tid = np.concatenate([tid, np.full((n_frames, 1), movers * TRACK_STRIDE)], axis=1)
    ts = np.round((t0 + t) * 1e9) / 1e9
    return Recording.from_columns(
        np.repeat(ts, n_objects),
        tid.reshape(-1),
        x.reshape(-1),
        y.reshape(-1),
        frame=np.repeat(frame, n_objects),
    )
