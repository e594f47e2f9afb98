"""Map checks: does a lane map fit a recording? Catches a bad map before it makes bad alarms.

:func:`check_map` places every detection on the map (:meth:`LaneMap.locate`, contract rule) and
measures, from the detector's own kinematics (:func:`~roadwatch.road.kinematics.track_kinematics`):

* the share of detections that lie on a lane;
* per lane, the **moving vehicles** on it (a vehicle = one track on one lane; moving = faster
  than the wrong-way rule's ``min_speed_kmh`` in at least one detection there) and how many of
  them drive **against** its direction (most of their moving detections on the lane head more
  than 90 degrees away from the lane heading).

A lane with at least :data:`MIN_VEHICLES` moving vehicles of which more than
:data:`REVERSED_SHARE` drive against it gets a warning ("lane 30004: 97 % of moving vehicles
drive against its direction; is the map reversed?"). Units: m, s, km/h.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from roadwatch.config import Config
from roadwatch.recording import Recording
from roadwatch.road.kinematics import track_kinematics
from roadwatch.road.lanes import LaneMap

#: A lane is flagged when more than this share of its moving vehicles drive against it ...
REVERSED_SHARE = 0.5
#: ... and at least this many moving vehicles were seen on it.
MIN_VEHICLES = 3
#: km/h per m/s.
KMH_PER_MS = 3.6


@dataclass(frozen=True)
class LaneCheck:
    """One lane: ``vehicles`` moving vehicles seen on it, ``against`` of them against it."""

    lane_id: str
    vehicles: int
    against: int

    @property
    def share_against(self) -> float:
        """Share (0..1) of the moving vehicles driving against the lane; NaN with none."""
        return self.against / self.vehicles if self.vehicles else float("nan")


@dataclass(frozen=True, kw_only=True)
class MapCheck:
    """The result of :func:`check_map`; ``warnings`` one line each, in map order."""

    detections: int
    on_lane: int
    lanes: tuple[LaneCheck, ...]
    warnings: tuple[str, ...]

    @property
    def share_on_lane(self) -> float:
        """Share (0..1) of the detections on a lane; NaN for an empty recording."""
        return self.on_lane / self.detections if self.detections else float("nan")

    @property
    def vehicles(self) -> int:
        """Moving vehicles over all lanes (a track counts once per lane it drove on)."""
        return sum(c.vehicles for c in self.lanes)

    @property
    def share_with(self) -> float:
        """Share (0..1) of the moving vehicles that drive with their lane; NaN with none."""
        total = self.vehicles
        return 1.0 - sum(c.against for c in self.lanes) / total if total else float("nan")


def check_map(lane_map: LaneMap, rec: Recording, cfg: Config) -> MapCheck:
    """Check ``lane_map`` against the detections of ``rec`` (module docstring)."""
    where = lane_map.locate(rec.x, rec.y)
    kin = track_kinematics(
        rec.timestamp, rec.x, rec.y, rec.track_start, cfg.kinematics, rec.vx, rec.vy
    )
    return check_located(
        lane_map, rec.track, where.lane, where.heading, kin.vx, kin.vy, kin.speed, cfg
    )


def check_located(
    lane_map: LaneMap,
    track: np.ndarray,
    lane: np.ndarray,
    heading: np.ndarray,
    vx: np.ndarray,
    vy: np.ndarray,
    speed: np.ndarray,
    cfg: Config,
) -> MapCheck:
    """:func:`check_map` from detections already placed on the map and their kinematics (per
    row: track code, lane index (-1: none), lane heading rad, velocity m/s, speed m/s), so a
    caller that has them (the detector's features) does not compute them again."""
    on_lane = lane >= 0
    moving = on_lane & (speed * KMH_PER_MS > cfg.wrong_way.min_speed_kmh)
    cos = np.cos(np.arctan2(vy[moving], vx[moving]) - heading[moving])
    pair = track[moving].astype(np.int64) * len(lane_map) + lane[moving]
    keys, inverse = np.unique(pair, return_inverse=True)
    against_votes = np.bincount(
        inverse, weights=(cos < 0.0).astype(np.float64), minlength=len(keys)
    )
    votes = np.bincount(inverse, minlength=len(keys))
    pair_lane = keys % len(lane_map)
    against = against_votes * 2 > votes
    vehicles = np.bincount(pair_lane, minlength=len(lane_map))
    n_against = np.bincount(pair_lane, weights=against.astype(np.float64), minlength=len(lane_map))
    lanes = tuple(
        LaneCheck(lane_id, int(vehicles[i]), int(n_against[i]))
        for i, lane_id in enumerate(lane_map.lane_ids)
    )
    warnings = tuple(
        f"lane {c.lane_id}: {100 * c.share_against:.0f} % of moving vehicles drive against its "
        "direction; is the map reversed?"
        for c in lanes
        if c.vehicles >= MIN_VEHICLES and c.share_against > REVERSED_SHARE
    )
    return MapCheck(
        detections=len(track), on_lane=int(on_lane.sum()), lanes=lanes, warnings=warnings
    )
