"""Traffic rules per row: speeding, wrong-way driving, traffic jams, pedestrians on the road.

Per-frame predicates only; the temporal part is a run (:mod:`roadwatch.rules.temporal`).
Units: km/h in the config, m/s in the features.
"""

from __future__ import annotations

import math

import numpy as np

from roadwatch.config import PedestrianConfig, SpeedingConfig, TrafficJamConfig, WrongWayConfig
from roadwatch.rules.features import Features, clearance

KMH = 3.6  # km/h per m/s


def speed_limit_kmh(feat: Features, cfg: SpeedingConfig) -> np.ndarray:
    """The limit in force per row: the lane's where configured and given, else ``limit_kmh``."""
    if not cfg.use_lane_limit:
        return np.full(len(feat.lane), cfg.limit_kmh)
    lim = feat.speed_limit_kmh
    return np.where(np.isfinite(lim), lim, cfg.limit_kmh)


def speeding(feat: Features, cfg: SpeedingConfig) -> np.ndarray:
    """A vehicle on a lane faster than its limit plus ``tolerance_kmh``."""
    sp = feat.frames.speed
    fast = sp * KMH > speed_limit_kmh(feat, cfg) + cfg.tolerance_kmh
    return feat.is_vehicle & feat.on_lane & fast


def wrong_way(feat: Features, cfg: WrongWayConfig) -> np.ndarray:
    """A vehicle on a lane, faster than ``min_speed_kmh``, whose velocity is more than
    ``min_angle_deg`` away from the lane's direction of travel, in the lane beyond doubt: at
    least ``edge_margin_m`` inside an edge that borders unmapped space (a road the map leaves
    out may run beside it) and ``end_margin_m`` from an open end of the lane (traffic turning
    off or onto the map). The distance it must cover is the drivers' (see :func:`far_enough`)."""
    sp = feat.frames.speed
    cos_limit = math.cos(math.radians(cfg.min_angle_deg))
    moving = sp * KMH >= cfg.min_speed_kmh
    against = feat.v_along < cos_limit * sp
    out = feat.is_vehicle & feat.on_lane & moving & against
    rows = np.flatnonzero(out)
    if len(rows):  # rare: only where a vehicle moves against its lane
        edge, end = clearance(feat, rows)
        out[rows] = (edge >= cfg.edge_margin_m) & (end >= cfg.end_margin_m)
    return out


def far_enough(
    x: np.ndarray, y: np.ndarray, x0: np.ndarray, y0: np.ndarray, cfg: WrongWayConfig
) -> np.ndarray:
    """The wrong-way driver is at least ``min_distance_m`` (straight line, m) from where its
    wrong-way run began (``x0, y0``)."""
    dx = x - x0
    dy = y - y0
    return dx * dx + dy * dy >= cfg.min_distance_m * cfg.min_distance_m


def pedestrian_on_road(feat: Features, cfg: PedestrianConfig) -> np.ndarray:
    """A pedestrian on a driving or ramp lane (or the shoulder with ``include_shoulder``)."""
    where = feat.on_road_lane | (feat.on_shoulder if cfg.include_shoulder else False)
    return feat.is_pedestrian & where


def traffic_jam(
    count: np.ndarray, mean_speed_mps: np.ndarray, queued: np.ndarray, cfg: TrafficJamConfig
) -> np.ndarray:
    """Per (frame, carriageway): at least ``min_vehicles`` vehicles with a mean speed below
    ``speed_kmh``, or (``queues``) at least ``min_vehicles`` of them queued (``queued``: how
    many)."""
    slow = (count >= cfg.min_vehicles) & (mean_speed_mps * KMH < cfg.speed_kmh)
    return slow | (cfg.queues & (queued >= cfg.min_vehicles))
