"""What the figures read from a recording: lane position and speed of every row, the rows of a
time window, the detector's per-row features over a window, and the speed scale of a site.

Speeds come from the detector's own kinematics (:func:`roadwatch.road.kinematics.
track_kinematics`, given velocities where the recording has them), lanes from
:meth:`roadwatch.road.lanes.LaneMap.locate`; so a figure shows the numbers the rules saw.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from shapely.geometry import LineString, Point

from roadwatch.config import Config
from roadwatch.events import Event
from roadwatch.pipeline.batch import recording_features, usable_rows
from roadwatch.recording import Recording
from roadwatch.report.style import DEFAULT_SPEED_MAX_KMH
from roadwatch.road.kinematics import track_kinematics
from roadwatch.road.lanes import LaneMap
from roadwatch.rules.features import Features

#: km/h per m/s.
KMH = 3.6


@dataclass(frozen=True, eq=False)
class LanePositions:
    """Per row of a recording (its row order): ``lane`` index into the lane map (-1 off-lane),
    ``s`` m along that lane (NaN off-lane), smoothed ``x, y`` m and ``speed`` m/s (NaN where the
    kinematics could not tell)."""

    lane: np.ndarray
    s: np.ndarray
    x: np.ndarray
    y: np.ndarray
    speed: np.ndarray


def lane_positions(rec: Recording, lanes: LaneMap, cfg: Config) -> LanePositions:
    """Lane, position along the lane and speed of every row of ``rec``."""
    kin = track_kinematics(
        rec.timestamp, rec.x, rec.y, rec.track_start, cfg.kinematics, rec.vx, rec.vy
    )
    loc = lanes.locate(kin.x, kin.y, margin=cfg.lanes.margin_m)
    return LanePositions(lane=loc.lane, s=loc.s, x=kin.x, y=kin.y, speed=kin.speed)


def speed_max_kmh(lanes: LaneMap) -> float:
    """Top of the speed colour scale: the highest speed limit of the map (km/h), else the
    default."""
    limits = np.asarray(lanes.speed_limits, dtype=np.float64)
    limits = limits[np.isfinite(limits)]
    return float(limits.max()) if limits.size else DEFAULT_SPEED_MAX_KMH


def window_rows(rec: Recording, t0: float, t1: float) -> np.ndarray:
    """Row indices (ascending) with ``t0 <= timestamp <= t1`` (s)."""
    return np.flatnonzero((rec.timestamp >= t0) & (rec.timestamp <= t1))


@dataclass(frozen=True, eq=False)
class WindowFeatures:
    """The detector's features over a time window: ``rec`` the window's usable rows, ``feat``
    their features (row order of ``rec``)."""

    rec: Recording
    feat: Features

    def rows_of(self, track_id: str) -> np.ndarray:
        """Rows of one track (time order); empty when the track is not in the window."""
        names = list(self.rec.track_names)
        if track_id not in names:
            return np.array([], dtype=np.int64)
        return np.arange(*self.rec.track_slice(names.index(track_id)).indices(self.rec.n_rows))


def window_features(
    rec: Recording, lanes: LaneMap, cfg: Config, t0: float, t1: float
) -> WindowFeatures | None:
    """Features of the rows in ``[t0, t1]`` s (``None`` when the window holds no row)."""
    rows = window_rows(rec, t0, t1)
    if not rows.size:
        return None
    sub = usable_rows(rec.take(rows), cfg)
    if not sub.n_rows:
        return None
    feat, _ = recording_features(sub, lanes, cfg)
    return WindowFeatures(rec=sub, feat=feat)


def event_time(event: Event) -> float:
    """When an operator learnt of the event (s): its ``detected_time``, else its start."""
    return event.detected_time if event.detected_time is not None else event.start_time


def locate_event(event: Event, lanes: LaneMap, cfg: Config) -> tuple[int, float]:
    """Lane index and position along it (m) of an event's place; the lane named by the event
    wins when the place lies on it. ``(-1, nan)`` off every lane."""
    if event.lane_id is not None and event.lane_id in lanes.lane_ids:
        i = lanes.index_of(event.lane_id)
        lane = lanes.lane(i)
        return i, float(LineString(lane.xy).project(Point(event.x, event.y)))
    loc = lanes.locate(np.array([event.x]), np.array([event.y]), margin=cfg.lanes.margin_m)
    return int(loc.lane[0]), float(loc.s[0])
