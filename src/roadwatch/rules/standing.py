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


def queued(stand: np.ndarray, feat: Features, cfg: StandingConfig) -> np.ndarray:
    """Standing right behind a standing vehicle: the next vehicle ahead in the lane (laterally
    offset or not) stands at most ``queue_gap_m`` ahead, bumper to bumper."""
    ahead = feat.ctx.ahead
    has = ahead >= 0
    return has & stand & stand[np.maximum(ahead, 0)] & (feat.ctx.ahead_gap_m <= cfg.queue_gap_m)


#: Vehicles around a stop (itself included) from which a low mean speed counts as a jam.
JAM_MIN_VEHICLES = 5


def traffic_flows(feat: Features, cfg: BreakdownConfig) -> np.ndarray:
    """No jam explains a stop here: fewer than :data:`JAM_MIN_VEHICLES` vehicles around it, or
    their mean speed is at least ``jam_speed_kmh``."""
    jammed = (feat.local_count >= JAM_MIN_VEHICLES) & (feat.local_speed * KMH < cfg.jam_speed_kmh)
    return feat.on_lane & ~jammed


def standing_in_lane(
    stand: np.ndarray, feat: Features, cfg: StandingConfig, bd: BreakdownConfig
) -> np.ndarray:
    """Standing on a driving or ramp lane, not queued, not in a jam (``standing_vehicle``)."""
    return stand & feat.on_road_lane & ~queued(stand, feat, cfg) & traffic_flows(feat, bd)


def standing_on_shoulder(stand: np.ndarray, feat: Features) -> np.ndarray:
    """Standing on the shoulder (event type ``standing_shoulder``)."""
    return stand & feat.on_shoulder


def breakdown_qualifies(
    stand: np.ndarray,
    stand_start: np.ndarray,
    feat: Features,
    cfg: BreakdownConfig,
    standing_cfg: StandingConfig,
) -> np.ndarray:
    """Standing for at least ``min_s`` (``stand_start``: start of the standing run, s), on the
    shoulder, or in a driving lane, not queued, while the carriageway's mean speed is at least
    ``jam_speed_kmh`` (otherwise the stop is explained by a jam). Once this held in a standing
    run, the rest of the run is the breakdown (see :func:`latch`)."""
    t = feat.frames.t
    long_enough = stand & (t - stand_start >= cfg.min_s)
    in_lane = feat.on_road_lane & traffic_flows(feat, cfg) & ~queued(stand, feat, standing_cfg)
    return long_enough & (feat.on_shoulder | in_lane)


def latch(cond: np.ndarray, run: np.ndarray) -> np.ndarray:
    """Batch: per row (sorted by key, time) of a run (``run`` id, -1 outside runs), whether
    ``cond`` held at this or an earlier row of the same run."""
    last = np.maximum.accumulate(np.where(cond & (run >= 0), run, -1))
    return (run >= 0) & (last == run)
