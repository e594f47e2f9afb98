"""Per-frame features shared by the batch and the live driver.

:func:`compute_features` takes the rows of one frame (stream) or of all frames at once (batch,
rows grouped by an integer frame key) with their kinematics and returns every column the rules
read: lane, ``s``, ``d``, lane heading, lane kind and road; the box orientation; the along-lane
speed; the lane context (leader, gap, closing speed, TTC, headway, fastest vehicle ahead); the
carriageway's vehicle count and mean speed in that frame; and the pairs of nearby objects with
their contact tests. Everything is vectorised and elementwise, so a frame gives the same values
alone or inside a whole recording.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from roadwatch.classes import CLASS_CODE, VEHICLE_CODES
from roadwatch.config import Config
from roadwatch.road.context import LaneContext, lane_context
from roadwatch.road.lanes import KIND_RAMP, KIND_SHOULDER, LaneMap
from roadwatch.road.proximity import boxes_overlap, near_pairs

PEDESTRIAN_CODE = CLASS_CODE["PEDESTRIAN"]
#: Largest key space for which per-bin sums use direct tables instead of a sorted lookup.
DENSE_KEYS_MAX = 1 << 22
_IS_VEHICLE = np.zeros(256, dtype=bool)
_IS_VEHICLE[VEHICLE_CODES.astype(np.int64)] = True


@lru_cache(maxsize=8)
def _open_sides(lanes: LaneMap) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per lane, with one more entry for off-lane points (all False): whether its left / right
    edge borders unmapped space (no lane of its road running its way beside it) and whether its
    start / end opens onto unmapped space."""
    nb = lanes.neighbour_table
    ends = lanes.open_ends

    def col(v: np.ndarray) -> np.ndarray:
        return np.append(v, False)

    return col(nb[:, 0] < 0), col(nb[:, 1] < 0), col(ends[:, 0]), col(ends[:, 1])


@lru_cache(maxsize=8)
def _lane_tables(lanes: LaneMap) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per lane: kind code, road index and speed limit (km/h), each with one more entry for
    off-lane points (lane index -1): -1, -1 and NaN."""
    kind = np.append(lanes.kind_codes, -1).astype(np.int8)
    road = np.append(lanes.road_index, -1).astype(np.int32)
    limit = np.append(lanes.speed_limits, np.nan)
    return kind, road, limit


@dataclass(frozen=True, eq=False, kw_only=True)
class Frames:
    """Input rows for :func:`compute_features` (one entry per row; units s, m, m/s, rad).

    ``fkey``: int64 frame key (rows of one frame share it); ``t``: the frame's time;
    ``cls``: class codes; ``yaw`` NaN where not given; ``vx, vy, speed, accel`` and
    ``segment_start`` (the row starts a track segment) and ``given_v`` (the velocity is the
    input's, not estimated) from :mod:`roadwatch.road.kinematics`.
    """

    fkey: np.ndarray
    t: np.ndarray
    cls: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    length: np.ndarray
    width: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    speed: np.ndarray
    accel: np.ndarray
    segment_start: np.ndarray
    given_v: np.ndarray


@dataclass(frozen=True, eq=False, kw_only=True)
class Features:
    """Per-row features (see the module docstring) and near pairs.

    ``lane`` int32 (-1 off-lane), ``kind`` int8 lane kind (-1 off-lane), ``road`` int32 (-1),
    ``on_road_lane`` (on a driving or ramp lane), ``on_shoulder``, ``is_vehicle``;
    ``ux, uy`` unit box heading; ``v_along`` m/s; ``road_count`` vehicles on the carriageway's
    driving/ramp lanes in this frame and ``road_speed`` their mean speed (m/s, NaN off-road);
    :meth:`local_traffic` the same within about ``breakdown.local_window_m`` along the road
    (computed on demand: only stops need it).
    ``lanes``: the map; ``window_m``: ``breakdown.local_window_m``.
    ``pair_i, pair_j``: nearby pairs (row indices, i < j); ``pair_lateral``: their boxes overlap by
    the lateral threshold; ``pair_contact``: touching within the evidence margin;
    ``pair_neighbour``: touching within the missed-impact margin; ``pair_deep``: interpenetrating
    by the penetration threshold.
    """

    frames: Frames
    lane: np.ndarray
    s: np.ndarray
    d: np.ndarray
    heading: np.ndarray
    kind: np.ndarray
    road: np.ndarray
    on_lane: np.ndarray
    on_road_lane: np.ndarray
    on_shoulder: np.ndarray
    is_vehicle: np.ndarray
    is_pedestrian: np.ndarray
    ux: np.ndarray
    uy: np.ndarray
    v_along: np.ndarray
    speed_limit_kmh: np.ndarray
    ctx: LaneContext
    road_count: np.ndarray
    road_speed: np.ndarray
    lanes: LaneMap
    window_m: float
    pair_i: np.ndarray
    pair_j: np.ndarray
    pair_lateral: np.ndarray
    pair_contact: np.ndarray
    pair_neighbour: np.ndarray
    pair_deep: np.ndarray


def _headings(
    fr: Frames, on_lane: np.ndarray, lane_heading: np.ndarray, cfg: Config
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per row: the speed along the lane (m/s) and the unit box heading ``ux, uy``. The box
    heading of a moving vehicle is its yaw where given, else its direction of motion; of a fast
    one (``accident.box_velocity_speed_mps``) its direction of motion (a noisy yaw swings a
    truck's ends by metres, the velocity's direction at speed by far less); of a slow one (the
    yaw of standing objects is unreliable) the lane's, off-lane its yaw. (A function of its
    own, so that its temporaries are freed before the lane context is built.)"""
    heading = np.where(on_lane, lane_heading, 0.0)  # off-lane: (1, 0) below
    hx = np.cos(heading)
    hy = np.sin(heading)
    v_along = fr.vx * hx + fr.vy * hy
    has_yaw = np.isfinite(fr.yaw)
    yaw0 = np.where(has_yaw, fr.yaw, 0.0)
    moving = fr.speed >= cfg.kinematics.min_heading_speed_mps
    sp = np.where(moving, fr.speed, 1.0)
    v_box = cfg.accident.box_velocity_speed_mps
    use_yaw = has_yaw & (moving | ~on_lane)
    if v_box > 0:
        use_yaw &= ~(fr.speed >= max(v_box, cfg.kinematics.min_heading_speed_mps))
    ux = np.where(use_yaw, np.cos(yaw0), np.where(moving, fr.vx / sp, hx))
    uy = np.where(use_yaw, np.sin(yaw0), np.where(moving, fr.vy / sp, hy))
    return v_along, ux, uy


def compute_features(fr: Frames, lanes: LaneMap, cfg: Config) -> Features:
    """All per-row features of ``fr`` (rows of one or many frames)."""
    n = len(fr.x)
    loc = lanes.locate(fr.x, fr.y, margin=cfg.lanes.margin_m)
    lane = loc.lane
    on_lane = lane >= 0
    li = np.maximum(lane, 0)
    kind_of, road_of, limit_of = _lane_tables(lanes)
    kind = kind_of[lane]
    road = road_of[lane]
    is_vehicle = _IS_VEHICLE[fr.cls]
    is_ped = fr.cls == PEDESTRIAN_CODE
    on_shoulder = on_lane & (kind == KIND_SHOULDER)
    on_road_lane = on_lane & ~on_shoulder
    v_along, ux, uy = _headings(fr, on_lane, loc.heading, cfg)
    limit = limit_of[lane]
    eligible = on_lane & is_vehicle
    group = fr.fkey * len(lanes) + li
    ctx = lane_context(
        group,
        loc.s,
        fr.length,
        fr.speed,
        v_along,
        eligible,
        cfg.lanes.max_leader_gap_m,
        loc.d,
        fr.width,
        cfg.lanes.leader_lateral_margin_m,
    )

    # carriageway statistics per (frame, road) over vehicles on driving / ramp lanes
    counted = eligible & on_road_lane & np.isfinite(fr.speed)
    n_roads = len(lanes.road_names)
    rkey = fr.fkey * n_roads + np.maximum(road, 0)
    road_count = np.zeros(n, dtype=np.int64)
    road_speed = np.full(n, np.nan)
    if counted.any():
        span = int(rkey.max()) + 1
        if span <= DENSE_KEYS_MAX:  # direct tables (same sums, in the same row order)
            kc = rkey[counted]
            cnt = np.bincount(kc, minlength=span)
            tot = np.bincount(kc, weights=fr.speed[counted], minlength=span)
            pos_c = rkey
            hit = on_road_lane & (cnt[rkey] > 0)
        else:
            uk, inv = np.unique(rkey[counted], return_inverse=True)
            cnt = np.bincount(inv, minlength=len(uk))
            tot = np.bincount(inv, weights=fr.speed[counted], minlength=len(uk))
            pos_c = np.minimum(np.searchsorted(uk, rkey), len(uk) - 1)
            hit = on_road_lane & (uk[pos_c] == rkey)
        road_count = np.where(hit, cnt[pos_c], 0)
        road_speed = np.where(hit, tot[pos_c] / np.maximum(cnt[pos_c], 1), np.nan)

    # nearby pairs and contact tests
    acc = cfg.accident
    margin_max = max(acc.contact_margin_m, acc.neighbour_margin_m, 0.0)
    reach = 0.5 * np.sqrt(fr.length * fr.length + fr.width * fr.width) + margin_max
    pi, pj = near_pairs(fr.fkey, fr.x, fr.y, reach)

    if len(pi):
        lateral, contact, neighbour, deep = boxes_overlap(
            fr.x[pi], fr.y[pi], ux[pi], uy[pi], fr.length[pi], fr.width[pi],
            fr.x[pj], fr.y[pj], ux[pj], uy[pj], fr.length[pj], fr.width[pj],
            (
                -0.5 * acc.lateral_overlap_m,
                acc.contact_margin_m,
                acc.neighbour_margin_m,
                -0.5 * acc.penetration_m,
            ),
        )  # fmt: skip
    else:  # no pair near enough to touch (most live frames)
        lateral = contact = neighbour = deep = np.zeros(0, dtype=bool)

    return Features(
        frames=fr,
        lane=lane,
        s=loc.s,
        d=loc.d,
        heading=loc.heading,
        kind=kind,
        road=road,
        on_lane=on_lane,
        on_road_lane=on_road_lane,
        on_shoulder=on_shoulder,
        is_vehicle=is_vehicle,
        is_pedestrian=is_ped,
        ux=ux,
        uy=uy,
        v_along=v_along,
        speed_limit_kmh=limit,
        ctx=ctx,
        road_count=road_count,
        road_speed=road_speed,
        lanes=lanes,
        window_m=cfg.breakdown.local_window_m,
        pair_i=pi,
        pair_j=pj,
        pair_lateral=lateral,
        pair_contact=contact,
        pair_neighbour=neighbour,
        pair_deep=deep,
    )


def clearance(feat: Features, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per row of ``rows`` (on a lane): how far (m) its centre lies inside the nearer lane edge
    that borders unmapped space, and how far along the lane it is from an end that opens onto
    unmapped space (+inf where no edge / end does)."""
    left_open, right_open, start_open, end_open = _open_sides(feat.lanes)
    lane = feat.lane[rows]
    li = np.maximum(lane, 0)
    d, s = feat.d[rows], feat.s[rows]
    half_w = 0.5 * feat.lanes.widths[li]
    inf = np.inf
    edge = np.minimum(
        np.where(left_open[lane], half_w - d, inf), np.where(right_open[lane], half_w + d, inf)
    )
    end = np.minimum(
        np.where(start_open[lane], s, inf),
        np.where(end_open[lane], feat.lanes.lengths[li] - s, inf),
    )
    return edge, end


def local_traffic(feat: Features, other_lanes: bool) -> tuple[np.ndarray, np.ndarray]:
    """Per row on a road lane: mean speed (m/s) and number of the vehicles on the driving/ramp
    lanes of its frame and carriageway within about ``window_m`` along the road (NaN, 0 where
    none); with ``other_lanes`` without those of the row's own lane (the lanes beside it)."""
    fr = feat.frames
    counted = feat.is_vehicle & feat.on_road_lane & np.isfinite(fr.speed)
    w = feat.window_m
    speed, count = _local_speed(fr, feat.s, feat.road, counted, len(feat.lanes.road_names), w)
    if not other_lanes:
        return speed, count
    lane_speed, lane_count = _local_speed(fr, feat.s, feat.lane, counted, len(feat.lanes), w)
    other_count = count - lane_count
    other_speed = np.full(len(count), np.nan)
    has = other_count > 0
    tot = speed * count - np.where(lane_count > 0, lane_speed * lane_count, 0.0)
    other_speed[has] = tot[has] / other_count[has]
    return other_speed, other_count


def _local_speed(
    fr: Frames,
    s: np.ndarray,
    road: np.ndarray,
    counted: np.ndarray,
    n_roads: int,
    window_m: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Per row on a road lane: mean speed (m/s) and number of the counted vehicles of its frame
    and road (or lane: any grouping with -1 for none) in its bin of ``window_m / 3`` along ``s`` and the two bins beside (NaN, 0 where
    none)."""
    n = len(s)
    out = np.full(n, np.nan)
    if not counted.any():
        return out, np.zeros(n, dtype=np.int64)
    bin_m = window_m / 3.0
    b = np.floor(np.where(road >= 0, s, 0.0) / bin_m).astype(np.int64) + 1
    n_bins = int(b.max()) + 2
    key = (fr.fkey * n_roads + np.maximum(road, 0)) * n_bins + b
    kc = key[counted]
    span = int(key.max()) + 2
    if span <= DENSE_KEYS_MAX:  # direct tables (same sums, in the same row order)
        cnt = np.bincount(kc, minlength=span).astype(np.float64)
        tot = np.bincount(kc, weights=fr.speed[counted], minlength=span)
        c_sum = (cnt[key - 1] + cnt[key]) + cnt[key + 1]
        t_sum = (tot[key - 1] + tot[key]) + tot[key + 1]
    else:
        uk, inv = np.unique(kc, return_inverse=True)
        cnt = np.bincount(inv, minlength=len(uk)).astype(np.float64)
        tot = np.bincount(inv, weights=fr.speed[counted], minlength=len(uk))
        c_sum = np.zeros(n)
        t_sum = np.zeros(n)
        for off in (-1, 0, 1):
            k = key + off
            pos = np.minimum(np.searchsorted(uk, k), len(uk) - 1)
            hit = uk[pos] == k
            c_sum = c_sum + np.where(hit, cnt[pos], 0.0)
            t_sum = t_sum + np.where(hit, tot[pos], 0.0)
    ok = (road >= 0) & (c_sum > 0)
    out[ok] = t_sum[ok] / c_sum[ok]
    return out, np.where(road >= 0, c_sum, 0.0).astype(np.int64)


__all__ = ["KIND_RAMP", "Features", "Frames", "compute_features"]
