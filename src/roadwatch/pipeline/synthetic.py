"""Synthetic free-flowing traffic on a straight road, built in numpy (tests and benchmarks).

:func:`free_flow` gives a recording of ``n_vehicles`` vehicles spread over the lanes of
:func:`roadwatch.road.lanes.straight_road`, each lane at its own speed with a gentle common speed
wave (so gaps in a lane stay constant and nobody collides), wrapping around at the road's end
with a new track id per lap, optionally with Gaussian position noise. It contains no incident.
"""

from __future__ import annotations

import numpy as np

from roadwatch.recording import Recording
from roadwatch.road.lanes import straight_road

#: Relative amplitude and period of the speed wave.
SPEED_WAVE = 0.05
SPEED_WAVE_PERIOD_S = 40.0


def free_flow(
    duration_s: float = 60.0,
    hz: float = 10.0,
    n_vehicles: int = 40,
    n_lanes: int = 3,
    length_m: float = 1000.0,
    lane_speeds_mps: tuple[float, ...] = (24.0, 29.0, 33.0),
    noise_m: float = 0.0,
    seed: int = 0,
    t0: float = 0.0,
) -> Recording:
    """A recording of free-flowing traffic (see the module docstring).

    ``duration_s`` s at ``hz`` frames per second; vehicles per frame ``n_vehicles``; the road is
    ``length_m`` long with ``n_lanes`` lanes whose speeds cycle through ``lane_speeds_mps``;
    ``noise_m`` standard deviation of position noise (m). Classes: every seventh vehicle a truck.
    """
    rng = np.random.default_rng(seed)
    n_frames = round(duration_s * hz)
    t = t0 + np.arange(n_frames) / hz
    veh = np.arange(n_vehicles)
    lane = veh % n_lanes
    per_lane = np.bincount(lane, minlength=n_lanes)
    rank = veh // n_lanes
    x0 = (rank + 0.5) / per_lane[lane] * length_m + rng.uniform(-2.0, 2.0, n_vehicles)
    v = np.asarray(lane_speeds_mps, dtype=np.float64)[lane % len(lane_speeds_mps)]
    omega = 2 * np.pi / SPEED_WAVE_PERIOD_S
    rel = t - t0
    # x(t) = x0 + v (t + A/omega (1 - cos(omega t)))
    travel = v[None, :] * (rel[:, None] + SPEED_WAVE / omega * (1 - np.cos(omega * rel[:, None])))
    pos = x0[None, :] + travel
    lap = np.floor(pos / length_m).astype(np.int64)
    x = pos - lap * length_m
    road = straight_road(n_lanes, length=length_m)
    centres = np.array([road.lane(road.index_of(str(k + 1))).xy[0, 1] for k in range(n_lanes)])
    y = centres[lane]
    y = np.broadcast_to(y[None, :], x.shape)
    if noise_m > 0:
        x = x + rng.normal(0.0, noise_m, x.shape)
        y = y + rng.normal(0.0, noise_m, x.shape)
    ids = np.char.add(np.char.add(veh.astype(str)[None, :], "_"), lap.astype(str))
    cls = np.where(veh % 7 == 3, "TRUCK", "CAR")
    return Recording.from_columns(
        np.repeat(t, n_vehicles),
        ids.ravel(),
        x.ravel(),
        np.ascontiguousarray(y).ravel(),
        classes=np.tile(cls, n_frames),
        frame=np.repeat(np.arange(n_frames), n_vehicles),
        source="<free_flow>",
    )
