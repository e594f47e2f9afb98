"""SUMO floating-car data → ground-truth tracks as the roadside sensors would see them.

SUMO reports the front bumper and a compass angle; the contract wants the box centre and a yaw
counter-clockwise from +x. Wrecks settle into a rest pose: after the impact each crashed vehicle
turns by a drawn yaw offset and slides sideways by a drawn lateral offset within
:data:`WRECK_SETTLE_S` (SUMO keeps vehicles aligned with their lane; the rotated box is what a
sensor would see of a wreck across lanes). Only detections whose centre lies in the sensors'
field of view are kept: tracks enter and leave it.

Units: s, m, rad, m/s.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np
import pyarrow as pa

from roadwatch.classes import CLASS_CODE, CLASS_NAMES
from roadwatch.recording import Recording
from roadwatch.sim.geometry import Bend
from roadwatch.sim.network import RoadSpec
from roadwatch.sim.scenarios import (
    BARRIER_TYPE,
    LAT_SPEED_FACTOR,
    VEHICLE_TYPE,
    WARMUP_S,
    WRONG_WAY_TYPE,
    ScenarioPlan,
    recording_time,
)

#: s: a wreck reaches its rest pose this long after the impact.
WRECK_SETTLE_S = 1.2
#: rad: magnitude range of a wreck's yaw change (the sign is drawn too).
WRECK_YAW_RAD = (np.deg2rad(4.0), np.deg2rad(35.0))
#: m: magnitude range of a wreck's lateral shift.
WRECK_SHIFT_M = (0.1, 0.9)
#: rad: largest angle between a (non-wrecked) vehicle and the road: atan of SUMO's lateral speed
#: factor (0.3), about 17 degrees.
MAX_YAW_OFF_ROAD = float(np.arctan(LAT_SPEED_FACTOR))
#: Random stream of the wreck poses (mixed with the scenario seed).
WRECK_STREAM = 0x3EC
_TYPES = {**VEHICLE_TYPE, WRONG_WAY_TYPE.type_id: WRONG_WAY_TYPE}


@dataclass(frozen=True)
class SimTracks:
    """Every vehicle state of the recording period (all of the road, not only the FOV).

    Per row: ``t`` s (recording clock, 0 at the start), ``frame``, ``vid`` SUMO id, ``cls`` class
    code, ``x, y`` box centre m, ``front_x`` m, ``yaw`` rad, ``speed`` m/s, ``length, width,
    height`` m, ``lane`` SUMO lane index by the centre's lateral position (0 shoulder, -1 off),
    ``in_fov`` whether the sensors see it. Rows sorted by (frame, vid).
    """

    t: np.ndarray
    frame: np.ndarray
    vid: np.ndarray
    cls: np.ndarray
    x: np.ndarray
    y: np.ndarray
    front_x: np.ndarray
    yaw: np.ndarray
    speed: np.ndarray
    length: np.ndarray
    width: np.ndarray
    height: np.ndarray
    lane: np.ndarray
    in_fov: np.ndarray

    @cached_property
    def _rows_by_vid(self) -> dict[str, np.ndarray]:
        names, inv = np.unique(self.vid.astype(str), return_inverse=True)
        order = np.argsort(inv, kind="stable")  # rows are in frame order: stays time order
        cuts = np.searchsorted(inv[order], np.arange(names.size + 1))
        return {str(n): order[cuts[i] : cuts[i + 1]] for i, n in enumerate(names)}

    def where(self, keep: np.ndarray) -> SimTracks:
        """The rows where ``keep`` (a bool mask) holds."""
        return replace(self, **{f: getattr(self, f)[keep] for f in self.__dataclass_fields__})

    def rows_of(self, vid: str) -> np.ndarray:
        """Row indices of one vehicle, in time order (empty if it never appears)."""
        return self._rows_by_vid.get(vid, np.empty(0, dtype=np.int64))

    def to_recording(self, source: str = "<sumo>") -> Recording:
        """The detections in the field of view as a clean :class:`Recording` (ids = SUMO ids)."""
        m = self.in_fov
        yaw = self.yaw[m]
        return Recording.from_columns(
            self.t[m],
            self.vid[m],
            self.x[m],
            self.y[m],
            classes=np.asarray(CLASS_NAMES)[self.cls[m]],
            frame=self.frame[m],
            z=self.height[m] / 2.0,
            yaw=yaw,
            length=self.length[m],
            width=self.width[m],
            height=self.height[m],
            vx=self.speed[m] * np.cos(yaw),
            vy=self.speed[m] * np.sin(yaw),
            source=source,
        )


def drop_unmapped_conflicts(
    tr: SimTracks, prefix: str, edge_y: float, clearance_m: float
) -> tuple[SimTracks, int]:
    """Without the vehicles on unmapped roads (SUMO ids starting with ``prefix``) whose box
    comes within ``clearance_m`` of a vehicle on the carriageway (inner edge at ``edge_y``) (axis-aligned boxes in SUMO's
    straight frame, at the same frame), and how many were dropped.

    SUMO runs the unmapped roads as separate edges: their vehicles would pass through the
    mapped traffic where the slip road sweeps across the inner lane's edge. Nobody reacts to
    them (they only follow each other), so leaving such a vehicle out keeps the rest consistent.
    """
    unm = np.char.startswith(tr.vid.astype(str), prefix)
    if not unm.any():
        return tr, 0
    mapped = np.flatnonzero(~unm & (tr.lane >= 1))
    cand = np.flatnonzero(unm & (tr.lane >= 1))  # the centre is on the carriageway ...
    reach = unm & (tr.lane < 0) & (tr.y - 0.5 * tr.width - clearance_m < edge_y)
    cand = np.union1d(cand, np.flatnonzero(reach))  # ... or the box may reach it
    mf = tr.frame[mapped]  # rows are in frame order
    lo = np.searchsorted(mf, tr.frame[cand], side="left")
    hi = np.searchsorted(mf, tr.frame[cand], side="right")
    n = hi - lo
    a = np.repeat(cand, n)
    start = np.repeat(lo - np.concatenate([[0], np.cumsum(n)[:-1]]), n)
    b = mapped[start + np.arange(int(n.sum()))]
    c, sn = np.abs(np.cos(tr.yaw)), np.abs(np.sin(tr.yaw))
    ex = 0.5 * (tr.length * c + tr.width * sn)  # half extents of the rotated boxes' bounds
    ey = 0.5 * (tr.length * sn + tr.width * c)
    hit = (np.abs(tr.x[a] - tr.x[b]) < ex[a] + ex[b] + clearance_m) & (
        np.abs(tr.y[a] - tr.y[b]) < ey[a] + ey[b] + clearance_m
    )
    bad = np.unique(tr.vid[a[hit]].astype(str))
    if bad.size == 0:
        return tr, 0
    return tr.where(~np.isin(tr.vid.astype(str), bad)), int(bad.size)


def bend_tracks(tr: SimTracks, bend: Bend | None) -> SimTracks:
    """The tracks on the bent road (:mod:`roadwatch.sim.geometry`): box centres mapped, each
    heading turned with the road and its velocity mapped by the transform's Jacobian (``yaw`` the
    direction of the mapped heading, ``speed`` scaled by the length factor along it). ``lane``,
    ``in_fov`` and ``front_x`` stay those of the straight frame (SUMO's). ``None``: unchanged."""
    if bend is None:
        return tr
    x, y = bend.points(tr.x, tr.y)
    ux, uy = bend.velocities(tr.x, tr.y, np.cos(tr.yaw), np.sin(tr.yaw))
    yaw = wrap_angle(np.arctan2(uy, ux))
    return replace(tr, x=x, y=y, yaw=yaw, speed=tr.speed * np.hypot(ux, uy))


def lane_index(x: np.ndarray, y: np.ndarray, road: RoadSpec) -> np.ndarray:
    """Lane index by position in the straight frame (0 shoulder, 1..n driving, -1 off the
    carriageway; the acceleration lane of an on-ramp, ``road.ramp_index``, lies in the
    shoulder's place from the FOV's start to ``road.ramp_end_m``)."""
    k = np.floor((y - road.shoulder_width_m) / road.lane_width_m).astype(np.int64) + 1
    outer = y < road.shoulder_width_m
    k = np.where(outer, 0, k)
    if road.ramp_end_m:
        k = np.where(outer & (x >= road.fov_start_m) & (x < road.ramp_end_m), road.ramp_index, k)
    return np.where((y < 0.0) | (y > road.total_width_m) | (k > road.n_lanes) & ~outer, -1, k)


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Angles to (-pi, pi]."""
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


def sim_tracks(
    fcd: pa.Table, plan: ScenarioPlan, collisions: list[dict], lookahead_s: float = 0.0
) -> SimTracks:
    """Convert SUMO's FCD table to :class:`SimTracks` for the recording period of ``plan`` (and
    ``lookahead_s`` beyond it)."""
    t_sim = fcd.column("timestep_time").to_numpy()
    frame = np.round((t_sim - WARMUP_S) * plan.rate_hz).astype(np.int64)
    n_frames = round((plan.duration_s + lookahead_s) * plan.rate_hz)
    keep = (frame >= 0) & (frame < n_frames)
    # the work zone's barriers (lane_closure) are no vehicles the sensors see
    vtype = fcd.column("vehicle_type").to_numpy(zero_copy_only=False).astype(str)
    keep &= vtype != BARRIER_TYPE.type_id
    idx = np.flatnonzero(keep)

    def col(name: str) -> np.ndarray:
        return fcd.column(name).take(pa.array(idx)).to_numpy(zero_copy_only=False)

    frame = frame[idx]
    vid = col("vehicle_id").astype(object)
    raw_types, raw_inv = np.unique(col("vehicle_type").astype(str), return_inverse=True)
    # a vehicle whose class was changed (broken down onto the shoulder) reports "type@vehicle"
    base = np.array([t.split("@", 1)[0] for t in raw_types])
    uniq, base_inv = np.unique(base, return_inverse=True)
    inv = base_inv.reshape(-1)[raw_inv.reshape(-1)]
    unknown = [u for u in uniq if u not in _TYPES]
    if unknown:
        raise RuntimeError(f"SUMO reported unknown vehicle types {unknown}")
    spec = [_TYPES[u] for u in uniq]
    cls = np.array([CLASS_CODE[s.cls] for s in spec], dtype=np.int8)[inv]
    length = np.array([s.length for s in spec])[inv]
    width = np.array([s.width for s in spec])[inv]
    height = np.array([s.height for s in spec])[inv]
    fx = col("vehicle_x").astype(np.float64)
    fy = col("vehicle_y").astype(np.float64)
    yaw = wrap_angle(np.deg2rad(90.0 - col("vehicle_angle").astype(np.float64)))
    # SUMO's angle is the direction of motion; a vehicle edging sideways at a crawl would point
    # far off its lane. A car cannot: keep the yaw within MAX_YAW_OFF_ROAD of the travel direction
    # (+x, or -x for the wrong-way driver).
    along = np.where(np.cos(yaw) >= 0.0, 0.0, np.pi)
    yaw = wrap_angle(along + np.clip(wrap_angle(yaw - along), -MAX_YAW_OFF_ROAD, MAX_YAW_OFF_ROAD))
    speed = col("vehicle_speed").astype(np.float64)
    x = fx - 0.5 * length * np.cos(yaw)
    y = fy - 0.5 * length * np.sin(yaw)
    t = frame / float(plan.rate_hz)
    yaw, x, y = _settle_wrecks(t, vid, yaw, x, y, plan, collisions)
    order = np.lexsort((vid.astype(str), frame))
    road = plan.road
    cols = {
        "t": t,
        "frame": frame,
        "vid": vid,
        "cls": cls,
        "x": x,
        "y": y,
        "front_x": fx,
        "yaw": yaw,
        "speed": speed,
        "length": length,
        "width": width,
        "height": height,
    }
    cols = {k: v[order] for k, v in cols.items()}
    cols["lane"] = lane_index(cols["x"], cols["y"], road)
    cols["in_fov"] = (cols["x"] >= road.fov_start_m) & (cols["x"] <= road.fov_end_m)
    return SimTracks(**cols)


def impact_times(collisions: list[dict], rate_hz: int) -> dict[str, float]:
    """SUMO id -> first collision time (recording clock, s)."""
    first: dict[str, float] = {}
    for c in collisions:
        for vid in (c["collider"], c["victim"]):
            first[vid] = min(first.get(vid, np.inf), recording_time(c["time"], rate_hz))
    return first


def _settle_wrecks(
    t: np.ndarray,
    vid: np.ndarray,
    yaw: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    plan: ScenarioPlan,
    collisions: list[dict],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    first = impact_times(collisions, plan.rate_hz)
    if not first:
        return yaw, x, y
    rng = np.random.default_rng(np.random.SeedSequence([plan.seed, WRECK_STREAM, plan.attempt]))
    yaw, x, y = yaw.copy(), x.copy(), y.copy()
    for name in sorted(first):
        d_yaw = rng.uniform(*WRECK_YAW_RAD) * rng.choice([-1.0, 1.0])
        d_lat = rng.uniform(*WRECK_SHIFT_M) * rng.choice([-1.0, 1.0])
        rows = np.flatnonzero(vid == name)
        if rows.size == 0:
            continue
        ramp = np.clip((t[rows] - first[name]) / WRECK_SETTLE_S, 0.0, 1.0)
        ramp = ramp * ramp * (3.0 - 2.0 * ramp)  # smoothstep
        heading = yaw[rows]
        yaw[rows] = wrap_angle(heading + ramp * d_yaw)
        x[rows] += -np.sin(heading) * ramp * d_lat
        y[rows] += np.cos(heading) * ramp * d_lat
    return yaw, x, y
