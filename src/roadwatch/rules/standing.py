"""Standing vehicles (driving lane / shoulder) and breakdowns: per-row predicates and the scene
reasoning that tells a breakdown from a queue.

A stop in a driving lane is **explained** at a sample when the next vehicle ahead in its lane
(laterally offset or not: a wreck straddling lanes counts) is at most ``queue_gap_m`` ahead,
bumper to bumper, and slower than ``queue_speed_kmh``: the vehicle stands because of what is
ahead (a queue, a wreck, a broken-down vehicle). The drivers keep, per stop (carried over a
stitched id switch), the time of its last explained sample; from it follow

* **queued** (:func:`queued_now`): explained within the last ``queue_hold_s`` — the hysteresis
  that keeps a creeping queue's vehicle queued while the one ahead has just crept away;
* the time the stop has gone **unexplained** (:func:`unexplained_s`): since its last explained
  sample, or since the stop began; a breakdown needs ``breakdown.min_s`` of it.

The temporal part ("held for ``min_s``") is a run of :mod:`roadwatch.rules.temporal`; these
functions give the per-frame conditions. Units: m/s, km/h, s.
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


def explained(stand: np.ndarray, feat: Features, cfg: StandingConfig) -> np.ndarray:
    """Standing in a driving/ramp lane behind a slow vehicle: the next vehicle ahead in the lane
    (laterally offset or not) is at most ``queue_gap_m`` ahead, bumper to bumper, with a known
    speed below ``queue_speed_kmh`` (``queue_gap_m`` 0: nothing explains a stop)."""
    if cfg.queue_gap_m <= 0:
        return np.zeros(len(stand), dtype=bool)
    ahead = feat.ctx.ahead
    has = ahead >= 0
    v_ahead = feat.frames.speed[np.maximum(ahead, 0)]
    slow = v_ahead * KMH < cfg.queue_speed_kmh  # NaN (not known yet): no explanation
    near = feat.ctx.ahead_gap_m <= cfg.queue_gap_m
    return stand & feat.on_road_lane & has & slow & near


def queued_now(t: np.ndarray, last_explained: np.ndarray, cfg: StandingConfig) -> np.ndarray:
    """Queued: the stop was explained at most ``queue_hold_s`` ago (``last_explained`` s, -inf
    when never in this stop)."""
    return t - last_explained <= cfg.queue_hold_s


def unexplained_s(t: np.ndarray, stop_start: np.ndarray, last_explained: np.ndarray) -> np.ndarray:
    """s the stop (begun at ``stop_start``) has gone without an explanation."""
    return t - np.maximum(stop_start, last_explained)


#: Vehicles around a stop from which a low mean speed counts as a jam.
JAM_MIN_VEHICLES = 5


def traffic_flows(feat: Features, cfg: BreakdownConfig) -> np.ndarray:
    """No jam explains a stop here: fewer than :data:`JAM_MIN_VEHICLES` vehicles around it, or
    their mean speed is at least ``jam_speed_kmh``. With ``jam_other_lanes`` only the vehicles
    of the carriageway's other lanes count (a queue in the stop's own lane is no jam while the
    lanes beside it flow; the queue is told by :func:`explained`)."""
    if cfg.jam_other_lanes:
        count, speed = feat.other_count, feat.other_speed
    else:
        count, speed = feat.local_count, feat.local_speed
    jammed = (count >= JAM_MIN_VEHICLES) & (speed * KMH < cfg.jam_speed_kmh)
    return feat.on_lane & ~jammed


def standing_in_lane(
    stand: np.ndarray, queued: np.ndarray, feat: Features, bd: BreakdownConfig
) -> np.ndarray:
    """Standing on a driving or ramp lane, not queued, not in a jam (``standing_vehicle``)."""
    return stand & feat.on_road_lane & ~queued & traffic_flows(feat, bd)


def standing_on_shoulder(stand: np.ndarray, feat: Features) -> np.ndarray:
    """Standing on the shoulder (event type ``standing_shoulder``)."""
    return stand & feat.on_shoulder


def breakdown_qualifies(
    stand: np.ndarray,
    stand_start: np.ndarray,
    unexplained: np.ndarray,
    feat: Features,
    cfg: BreakdownConfig,
) -> np.ndarray:
    """Standing for at least ``min_s`` (``stand_start``: start of the stop, s) on the shoulder,
    or in a driving lane with nothing ahead explaining the stop for ``min_s``
    (``unexplained`` s, see :func:`unexplained_s`) and no jam around it. Once this held in a
    stop, the rest of the stop is the breakdown (see :func:`latch`)."""
    t = feat.frames.t
    long_enough = stand & (t - stand_start >= cfg.min_s)
    in_lane = feat.on_road_lane & traffic_flows(feat, cfg) & (unexplained >= cfg.min_s)
    return long_enough & (feat.on_shoulder | in_lane)


def latch(cond: np.ndarray, run: np.ndarray) -> np.ndarray:
    """Batch: per row (sorted by key, time) of a run (``run`` id, -1 outside runs), whether
    ``cond`` held at this or an earlier row of the same run."""
    last = np.maximum.accumulate(np.where(cond & (run >= 0), run, -1))
    return (run >= 0) & (last == run)


def last_true_time(cond: np.ndarray, t: np.ndarray, new: np.ndarray) -> np.ndarray:
    """Batch: per row (sorted by key, time), the time of the last row at or before it, since the
    latest ``new`` row (a run's first), where ``cond`` held; -inf if none."""
    idx = np.arange(len(t))
    first = np.maximum.accumulate(np.where(new, idx, -1))
    last = np.maximum.accumulate(np.where(cond, idx, -1))
    ok = (last >= first) & (first >= 0) & (last >= 0)
    return np.where(ok, t[np.maximum(last, 0)], -np.inf)
