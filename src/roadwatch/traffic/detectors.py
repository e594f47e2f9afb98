"""Virtual detectors: a cross-section of the road, and the loop-detector figures per lane and
interval from the vehicles that cross it.

A :class:`VirtualDetector` is a point on the map; its line runs through the point across the
road, perpendicular to the direction of the lane the point lies on, ``half_length_m`` to each
side. A vehicle *crosses* it between two consecutive detections of its track whose positions
lie on either side of the line (in the lane's direction of travel) and whose interpolated
crossing point lies on the line; the crossing time is interpolated linearly between the two
detections, so the figures do not depend on the frame rate, and the crossing's lane is the lane
of the interpolated point (a vehicle changing lanes across the line counts once, in the lane it
is in there). Vehicles of non-vehicle classes (pedestrians, bicycles) are not counted. A
vehicle whose id switches at the line (its track ends just before it, a new one starts just
after it, where it would be) is counted once too (:func:`_switched_crossings`).

Per lane and interval ``[t0 + k * interval_s, t0 + (k + 1) * interval_s)`` of the crossing times
(:func:`lane_statistics`): vehicles, flow (veh/h), time-mean speed (arithmetic mean of the spot
speeds, km/h), space-mean speed (their harmonic mean, km/h: the estimator loop stations use),
density (flow / space-mean speed, veh/km), mean time headway (s, between consecutive crossings
in the lane, the later one in the interval), heavy vehicles (trucks, trailers, buses) and V85
(85th percentile of the spot speeds, km/h, linear interpolation). Every interval from the first
to the last crossing is listed, the empty ones with zero vehicles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from roadwatch.classes import CLASS_CODE, VEHICLE_CODES
from roadwatch.errors import InputError
from roadwatch.recording import Recording
from roadwatch.road.lanes import LaneMap

#: Classes counted as heavy vehicles.
HEAVY_CODES = np.array([CLASS_CODE[n] for n in ("TRUCK", "TRAILER", "BUS")], dtype=np.int8)
#: Default interval of the statistics (s): one minute, as motorway control stations report.
DEFAULT_INTERVAL_S = 60.0
#: Default half length of a detector's line (m): wide enough for a six-lane carriageway.
DEFAULT_HALF_LENGTH_M = 15.0
#: An id switch at the line (one track ends before it, another starts after it) is one vehicle
#: when the second starts at most this long after the first ends (s), this far beside it (m),
#: and within this of where the first's speed would have taken it (m).
SWITCH_GAP_S = 1.0
SWITCH_LATERAL_M = 1.5
SWITCH_ALONG_M = 5.0
#: m: only tracks that end or start this close to the line are looked at (50 m/s x 1 s).
SWITCH_REACH_M = 50.0
#: Rows to each side of a crossing (the two around the line included) over which a speed is
#: measured where the recording gives no velocity.
SPOT_SAMPLES = 3
#: The percentile of the spot speeds reported as V85.
V85_PERCENTILE = 85.0
_KMH = 3.6


@dataclass(frozen=True)
class VirtualDetector:
    """A cross-section through ``x, y`` (m, map frame), ``half_length_m`` to each side."""

    name: str
    x: float
    y: float
    half_length_m: float = DEFAULT_HALF_LENGTH_M


@dataclass(frozen=True)
class Crossings:
    """Crossings of one detector, in time order: ``time`` s, ``track`` (index into the
    recording's tracks), ``lane`` (index into the lane map; -1 off every lane), ``speed`` m/s
    (the spot speed at the line: :func:`spot_speeds`), ``cls`` class code."""

    detector: VirtualDetector
    time: np.ndarray
    track: np.ndarray
    lane: np.ndarray
    speed: np.ndarray
    cls: np.ndarray

    def __len__(self) -> int:
        return len(self.time)


@dataclass(frozen=True)
class LaneInterval:
    """The figures of one lane and interval (units in the names; NaN where no vehicle gives
    one)."""

    detector: str
    lane_id: str
    start_s: float
    end_s: float
    vehicles: int
    flow_veh_h: float
    time_mean_speed_kmh: float
    space_mean_speed_kmh: float
    density_veh_km: float
    mean_headway_s: float
    heavy_vehicles: int
    v85_kmh: float


def default_detector(lanes: LaneMap) -> VirtualDetector:
    """The middle of the field of view: halfway along the longest driving lane."""
    driving = [lane for lane in lanes if lane.kind == "driving"] or list(lanes)
    if not driving:
        raise InputError("the lane map has no lane to put a detector on", field="lanes")
    lane = max(driving, key=lambda ln: ln.length)
    x, y = lane.point_at(lane.length / 2.0)
    return VirtualDetector("mid", float(x), float(y))


def spot_speeds(rec: Recording, k: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Speed (m/s) of each crossing between rows ``k`` and ``k + 1`` of one track, ``w`` of the
    way: the given velocity interpolated there where both rows have one, else the distance
    over the time across up to :data:`SPOT_SAMPLES` rows to each side within the track (one
    step's displacement would turn 0.15 m of position noise into 8 km/h at 10 Hz)."""
    vk = np.hypot(rec.vx[k], rec.vy[k])
    v1 = np.hypot(rec.vx[k + 1], rec.vy[k + 1])
    given = vk + w * (v1 - vk)
    offsets = rec.track_offsets
    tr = rec.track[k]
    lo = np.maximum(k - (SPOT_SAMPLES - 1), offsets[tr])
    hi = np.minimum(k + SPOT_SAMPLES, offsets[tr + 1] - 1)
    dist = np.hypot(rec.x[hi] - rec.x[lo], rec.y[hi] - rec.y[lo])
    measured = dist / (rec.timestamp[hi] - rec.timestamp[lo])
    return np.where(np.isfinite(given), given, measured)


def detector_crossings(rec: Recording, lanes: LaneMap, det: VirtualDetector) -> Crossings:
    """The vehicles of ``rec`` that cross ``det``'s line in its lane's direction (vectorised
    over all detections)."""
    at = lanes.locate(np.array([det.x]), np.array([det.y]))
    if not at.on_lane[0]:
        raise InputError(
            f"detector {det.name!r} at ({det.x:g}, {det.y:g}) is on no lane", field="--at"
        )
    h = float(at.heading[0])
    tx, ty = math.cos(h), math.sin(h)
    ax = rec.x - det.x
    ay = rec.y - det.y
    along = ax * tx + ay * ty
    across = -ax * ty + ay * tx
    same = rec.track[1:] == rec.track[:-1]  # rows are by track, then time
    a0, a1 = along[:-1], along[1:]
    hit = same & (a0 < 0.0) & (a1 >= 0.0) & np.isin(rec.cls[:-1], VEHICLE_CODES)
    k = np.flatnonzero(hit)
    w = -a0[k] / (a1[k] - a0[k])  # share of the step before the line
    lateral = across[k] + w * (across[k + 1] - across[k])
    ok = np.abs(lateral) <= det.half_length_m
    k, w = k[ok], w[ok]
    t0, t1 = rec.timestamp[k], rec.timestamp[k + 1]
    time = t0 + w * (t1 - t0)
    px = rec.x[k] + w * (rec.x[k + 1] - rec.x[k])
    py = rec.y[k] + w * (rec.y[k + 1] - rec.y[k])
    speed = spot_speeds(rec, k, w)
    track, cls = rec.track[k], rec.cls[k]
    sw = _switched_crossings(rec, along, across, det, track)
    if sw is not None:
        time = np.concatenate([time, sw[0]])
        px, py = np.concatenate([px, sw[1]]), np.concatenate([py, sw[2]])
        speed = np.concatenate([speed, sw[3]])
        track, cls = np.concatenate([track, sw[4]]), np.concatenate([cls, sw[5]])
    lane = lanes.locate(px, py).lane
    order = np.argsort(time, kind="stable")
    return Crossings(det, time[order], track[order], lane[order], speed[order], cls[order])


def _switched_crossings(
    rec: Recording, along: np.ndarray, across: np.ndarray, det: VirtualDetector, crossed: np.ndarray
) -> tuple[np.ndarray, ...] | None:
    """Crossings hidden by an id switch at the line: a vehicle track that ends before the line
    (without crossing it) and one that starts after it, at most :data:`SWITCH_GAP_S` later,
    :data:`SWITCH_LATERAL_M` beside it and where the first's speed would have taken it, are
    one vehicle; it crossed in between (time, position and speed interpolated). Each track
    ends or starts at most one such pair, matched in order of the time gap. Returns (time, x,
    y, speed, track, class) or None."""
    offsets = rec.track_offsets
    first, last = offsets[:-1], offsets[1:] - 1
    has = last >= first
    first, last = first[has], last[has]
    tracks = np.flatnonzero(has)
    vehicle = np.isin(rec.cls[first], VEHICLE_CODES)
    fresh = ~np.isin(tracks, crossed) & vehicle  # ``crossed``: tracks that cross by themselves
    beside = np.abs(across) <= det.half_length_m
    ends = np.flatnonzero(
        fresh & (along[last] < 0.0) & (along[last] >= -SWITCH_REACH_M) & beside[last]
    )
    starts = np.flatnonzero(
        fresh & (along[first] >= 0.0) & (along[first] <= SWITCH_REACH_M) & beside[first]
    )
    if not len(ends) or not len(starts):
        return None
    e_row, s_row = last[ends], first[starts]
    dt = rec.timestamp[s_row][None, :] - rec.timestamp[e_row][:, None]
    # the ending track's speed at its last row: given, else over its last rows (0 for one row)
    back = np.maximum(e_row - (SPOT_SAMPLES - 1), first[ends])
    span = rec.timestamp[e_row] - rec.timestamp[back]
    with np.errstate(divide="ignore", invalid="ignore"):
        measured = np.hypot(rec.x[e_row] - rec.x[back], rec.y[e_row] - rec.y[back]) / span
    v = np.hypot(rec.vx[e_row], rec.vy[e_row])
    v = np.where(np.isfinite(v), v, np.where(span > 0, measured, 0.0))
    expect = along[e_row][:, None] + v[:, None] * dt
    ok = (
        (dt > 0)
        & (dt <= SWITCH_GAP_S)
        & (np.abs(across[s_row][None, :] - across[e_row][:, None]) <= SWITCH_LATERAL_M)
        & (np.abs(along[s_row][None, :] - expect) <= SWITCH_ALONG_M)
    )
    pairs = sorted(zip(*np.nonzero(ok), strict=True), key=lambda ij: dt[ij])
    used_e, used_s, out = set(), set(), []
    for i, j in pairs:
        if i in used_e or j in used_s:
            continue
        used_e.add(i)
        used_s.add(j)
        a, b = int(e_row[i]), int(s_row[j])
        w = -along[a] / (along[b] - along[a])
        t = rec.timestamp[a] + w * (rec.timestamp[b] - rec.timestamp[a])
        x = rec.x[a] + w * (rec.x[b] - rec.x[a])
        y = rec.y[a] + w * (rec.y[b] - rec.y[a])
        speed = math.hypot(rec.x[b] - rec.x[a], rec.y[b] - rec.y[a]) / (
            rec.timestamp[b] - rec.timestamp[a]
        )
        out.append((t, x, y, speed, rec.track[a], rec.cls[a]))
    if not out:
        return None
    cols = list(zip(*out, strict=True))
    return tuple(np.asarray(c) for c in cols)


def lane_statistics(
    crossings: Crossings,
    lanes: LaneMap,
    *,
    interval_s: float = DEFAULT_INTERVAL_S,
    t0: float | None = None,
) -> list[LaneInterval]:
    """Per lane (with a crossing) and interval, the figures of the module docstring. ``t0``
    (s): the start of the first interval (default: the first crossing's time, floored to a
    whole interval)."""
    if not (math.isfinite(interval_s) and interval_s > 0):
        raise InputError(
            f"must be a positive number of seconds, got {interval_s}", field="--interval"
        )
    c = crossings
    on = c.lane >= 0
    if not on.any():
        return []
    t = c.time[on]
    start = math.floor(t.min() / interval_s) * interval_s if t0 is None else float(t0)
    n_int = max(1, math.floor((t.max() - start) / interval_s) + 1)
    out: list[LaneInterval] = []
    for li in np.unique(c.lane[on]):
        sel = np.flatnonzero(c.lane == li)  # in time order
        lt, ls = c.time[sel], c.speed[sel] * _KMH
        bins = np.floor((lt - start) / interval_s).astype(np.int64)
        keep = (bins >= 0) & (bins < n_int)
        head = np.concatenate([[np.nan], np.diff(lt)])
        g = _grouped(
            bins[keep], ls[keep], head[keep], np.isin(c.cls[sel][keep], HEAVY_CODES), n_int
        )
        lane_id = str(lanes[int(li)].lane_id)
        for b in range(n_int):
            n = int(g["n"][b])
            flow = n * 3600.0 / interval_s
            sms = float(g["sms"][b])
            out.append(
                LaneInterval(
                    detector=c.detector.name,
                    lane_id=lane_id,
                    start_s=start + b * interval_s,
                    end_s=start + (b + 1) * interval_s,
                    vehicles=n,
                    flow_veh_h=flow,
                    time_mean_speed_kmh=float(g["tms"][b]),
                    space_mean_speed_kmh=sms,
                    density_veh_km=0.0 if not n else (flow / sms if sms > 0 else math.nan),
                    mean_headway_s=float(g["headway"][b]),
                    heavy_vehicles=int(g["heavy"][b]),
                    v85_kmh=float(g["v85"][b]),
                )
            )
    return out


def _grouped(
    bins: np.ndarray, kmh: np.ndarray, headway: np.ndarray, heavy: np.ndarray, n_bins: int
) -> dict[str, np.ndarray]:
    """Per interval (vectorised over the crossings, O(n log n)): count, time-mean and
    harmonic-mean speed, mean finite headway, heavy count, V85; NaN where undefined."""
    n = np.bincount(bins, minlength=n_bins).astype(np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        tms = np.bincount(bins, kmh, n_bins) / n
        inv = np.bincount(bins, 1.0 / kmh, n_bins)
        sms = np.where(np.bincount(bins, kmh <= 0, n_bins) > 0, np.nan, n / inv)
        fin = np.isfinite(headway)
        hw = np.bincount(bins[fin], headway[fin], n_bins) / np.bincount(bins[fin], None, n_bins)
    v85 = np.full(n_bins, np.nan)
    order = np.lexsort((kmh, bins))  # by interval, then speed
    sb, sv = bins[order], kmh[order]
    first = np.searchsorted(sb, np.arange(n_bins))
    has = n > 0
    pos = first[has] + V85_PERCENTILE / 100.0 * (n[has] - 1)  # numpy's linear percentile
    lo = np.floor(pos).astype(np.int64)
    hi = np.minimum(lo + 1, first[has] + n[has].astype(np.int64) - 1)
    v85[has] = sv[lo] + (pos - lo) * (sv[hi] - sv[lo])
    return {
        "n": n,
        "tms": tms,
        "sms": np.where(has, sms, np.nan),
        "headway": hw,
        "heavy": np.bincount(bins, heavy, n_bins),
        "v85": v85,
    }
