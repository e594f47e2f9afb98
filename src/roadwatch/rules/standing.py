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
from roadwatch.rules.features import Features, local_traffic

KMH = 3.6  # km/h per m/s


def standing(feat: Features, stopped: np.ndarray) -> np.ndarray:
    """A vehicle on any lane with a known speed, in the stopped state (``stopped``, see
    :func:`stopped_state`)."""
    return feat.is_vehicle & feat.on_lane & np.isfinite(feat.frames.speed) & stopped


def speed_bands(speed: np.ndarray, cfg: StandingConfig) -> tuple[np.ndarray, np.ndarray]:
    """Per row: slow enough to enter the stopped state (below ``speed_mps``), fast enough to
    leave it (``leave_speed_mps`` or more); neither for an unknown (NaN) speed."""
    return speed < cfg.speed_mps, speed >= max(cfg.leave_speed_mps, cfg.speed_mps)


def stopped_state(
    key: np.ndarray, t: np.ndarray, speed: np.ndarray, cfg: StandingConfig, gap_s: float
) -> np.ndarray:
    """Batch: the stopped state with hysteresis, per row (sorted by key, t): entered at a speed
    below ``speed_mps``, left at ``leave_speed_mps`` or more, kept in between (measurement noise
    on a standing vehicle's speed does not end its stop), forgotten at a gap of more than
    ``gap_s`` s without samples. The stream keeps the same state per track."""
    n = len(t)
    idx = np.arange(n)
    broken = np.ones(n, dtype=bool)
    broken[1:] = (key[1:] != key[:-1]) | ~(t[1:] - t[:-1] <= gap_s)
    stretch_start = np.maximum.accumulate(np.where(broken, idx, 0))
    lo, hi = speed_bands(speed, cfg)
    last_lo = np.maximum.accumulate(np.where(lo, idx, -1))
    last_hi = np.maximum.accumulate(np.where(hi, idx, -1))
    return (last_lo >= stretch_start) & (last_lo > last_hi)


def explained(stand: np.ndarray, feat: Features, cfg: StandingConfig) -> np.ndarray:
    """Standing in a driving/ramp lane behind a slow vehicle (known speed below
    ``queue_speed_kmh``): the next vehicle ahead in the lane (laterally offset or not) at most
    ``queue_gap_m`` ahead, bumper to bumper; or a vehicle in another lane close beside it
    (a near pair whose boxes could touch) whose centre is ahead of its own along its lane and
    that is itself queued that way in its own lane — one it lets in from a blocked lane.
    ``queue_gap_m`` 0: nothing explains a stop."""
    if cfg.queue_gap_m <= 0 or not stand.any():
        return np.zeros(len(stand), dtype=bool)
    sp = feat.frames.speed
    slow = sp * KMH < cfg.queue_speed_kmh  # NaN (not known yet): no explanation
    ahead = feat.ctx.ahead
    a = np.maximum(ahead, 0)
    in_queue = (ahead >= 0) & slow[a] & (feat.ctx.ahead_gap_m <= cfg.queue_gap_m)
    out = in_queue.copy()
    i, j = feat.pair_i, feat.pair_j
    if len(i):
        fr = feat.frames
        other_lane = (feat.lane[i] != feat.lane[j]) & (feat.lane[j] >= 0) & (feat.lane[i] >= 0)
        hx, hy = np.cos(feat.heading), np.sin(feat.heading)
        dx, dy = fr.x[j] - fr.x[i], fr.y[j] - fr.y[i]
        j_ahead = dx * hx[i] + dy * hy[i] > 0  # j ahead of i along i's lane
        i_ahead = -(dx * hx[j] + dy * hy[j]) > 0
        veh = feat.is_vehicle[i] & feat.is_vehicle[j] & other_lane
        by_j = i[veh & j_ahead & slow[j] & in_queue[j]]
        by_i = j[veh & i_ahead & slow[i] & in_queue[i]]
        out[by_j] = True
        out[by_i] = True
    return stand & feat.on_road_lane & out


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
    speed, count = local_traffic(feat, cfg.jam_other_lanes)
    jammed = (count >= JAM_MIN_VEHICLES) & (speed * KMH < cfg.jam_speed_kmh)
    return feat.on_lane & ~jammed


def standing_in_lane(
    stand: np.ndarray, queued: np.ndarray, flows: np.ndarray, feat: Features
) -> np.ndarray:
    """Standing on a driving or ramp lane, not queued, not in a jam (``flows``, see
    :func:`traffic_flows`): ``standing_vehicle``."""
    return stand & feat.on_road_lane & ~queued & flows


def merge_waiting(stand: np.ndarray, feat: Features, cfg: StandingConfig) -> np.ndarray:
    """Standing within ``merge_end_m`` of the end of a lane that merges into a neighbour while a
    vehicle moves on that neighbour in the same frame (faster than ``queue_speed_kmh``): a
    vehicle waiting for a gap to merge (an acceleration lane's end). So does one standing in that
    neighbour whose box reaches over the merging lane (caught halfway over, anywhere along it) or
    comes within ``merge_beside_m`` of its last ``merge_end_m`` (beside the end, letting a merger
    in)."""
    out = np.zeros(len(stand), dtype=bool)
    if cfg.merge_end_m <= 0 or not stand.any():
        return out
    lanes = feat.lanes
    targets = lanes.merge_targets
    padded = np.append(targets, -1)  # index -1 (off-lane): merges into nothing
    lengths = np.append(lanes.lengths, np.inf)
    target = padded[feat.lane]
    near_end = stand & (target >= 0) & (lengths[feat.lane] - feat.s <= cfg.merge_end_m)
    cand = stand & ~near_end & np.isin(feat.lane, targets[targets >= 0])
    for margin, end_m in ((0.0, np.inf), (cfg.merge_beside_m, cfg.merge_end_m)):
        rows, px, py = _merging_over(cand, feat, margin)
        if not len(rows):
            break
        merging = lanes.locate(px, py)
        k = merging.lane
        over = (k >= 0) & (padded[k] == feat.lane[rows])
        over &= lengths[k] - merging.s <= end_m
        rows = rows[over]
        near_end[rows] = True
        target[rows] = feat.lane[rows]
        cand[rows] = False
    if not near_end.any():
        return out
    fkey = feat.frames.fkey
    moving = feat.is_vehicle & (feat.lane >= 0) & (feat.frames.speed * KMH >= cfg.queue_speed_kmh)
    n = len(lanes)
    # (frame, lane) pairs with a moving vehicle; a waiting row asks for (its frame, its target)
    busy = np.unique(fkey[moving] * n + feat.lane[moving])
    if not len(busy):
        return out
    ask = fkey[near_end] * n + target[near_end]
    pos = np.minimum(np.searchsorted(busy, ask), len(busy) - 1)
    out[near_end] = busy[pos] == ask
    return out


def _merging_over(
    cand: np.ndarray, feat: Features, margin_m: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rows of ``cand`` (twice: probing either side) and the points (x, y m) of their boxes' side
    edges grown by ``margin_m``: half a box width plus the margin left and right of the centre,
    across the box heading."""
    rows = np.flatnonzero(cand)
    fr = feat.frames
    half = 0.5 * fr.width[rows] + margin_m
    nx, ny = -feat.uy[rows], feat.ux[rows]
    both = np.concatenate([rows, rows])
    side = np.concatenate([half, -half])
    px = fr.x[both] + side * np.concatenate([nx, nx])
    py = fr.y[both] + side * np.concatenate([ny, ny])
    return both, px, py


def standing_on_shoulder(stand: np.ndarray, feat: Features) -> np.ndarray:
    """Standing on the shoulder (event type ``standing_shoulder``)."""
    return stand & feat.on_shoulder


def breakdown_qualifies(
    stand: np.ndarray,
    stand_start: np.ndarray,
    unexplained: np.ndarray,
    flows: np.ndarray,
    feat: Features,
    cfg: BreakdownConfig,
) -> np.ndarray:
    """Standing for at least ``min_s`` (``stand_start``: start of the stop, s) with nothing
    ahead explaining the stop for ``min_s`` (``unexplained`` s, see :func:`unexplained_s`): on
    the shoulder (where nothing explains a stop: a queued vehicle that noise places on the
    shoulder for a moment stays explained by its lane's queue), or in a driving lane with no
    jam around it. Once this held in a stop, the rest of the stop is the breakdown (see
    :func:`latch`); ``flows``: see :func:`traffic_flows`."""
    t = feat.frames.t
    long_enough = stand & (t - stand_start >= cfg.min_s) & (unexplained >= cfg.min_s)
    return long_enough & (feat.on_shoulder | (feat.on_road_lane & flows))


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
