"""Standing vehicles (driving lane / shoulder) and breakdowns: per-row predicates.

The temporal part ("held for ``min_s``") is a run of :mod:`roadwatch.rules.temporal`; these
functions give the per-frame conditions. Units: m/s, km/h.
"""

from __future__ import annotations

import numpy as np

from roadwatch.config import BreakdownConfig, StandingConfig
from roadwatch.pipeline.features import Features

KMH = 3.6  # km/h per m/s


def standing(feat: Features, cfg: StandingConfig) -> np.ndarray:
    """A vehicle on any lane with a known speed below ``speed_mps``."""
    sp = feat.frames.speed
    slow = sp < cfg.speed_mps
    return feat.is_vehicle & feat.on_lane & slow & np.isfinite(sp)


def standing_in_lane(stand: np.ndarray, feat: Features) -> np.ndarray:
    """Standing on a driving or ramp lane (event type ``standing_vehicle``)."""
    return stand & feat.on_road_lane


def standing_on_shoulder(stand: np.ndarray, feat: Features) -> np.ndarray:
    """Standing on the shoulder (event type ``standing_shoulder``)."""
    return stand & feat.on_shoulder


def breakdown(
    stand: np.ndarray, stand_start: np.ndarray, feat: Features, cfg: BreakdownConfig
) -> np.ndarray:
    """Standing for at least ``min_s`` (``stand_start``: start of the standing run, s), on the
    shoulder, or in a driving lane while the carriageway's mean speed is at least
    ``jam_speed_kmh`` (otherwise the stop is explained by a jam)."""
    t = feat.frames.t
    long_enough = stand & (t - stand_start >= cfg.min_s)
    traffic_flows = feat.road_speed * KMH >= cfg.jam_speed_kmh
    return long_enough & (feat.on_shoulder | (feat.on_road_lane & traffic_flows))
