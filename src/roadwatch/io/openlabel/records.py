"""The records the OpenLABEL reader returns: coordinate systems, 2D boxes, the whole file."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from roadwatch.classes import CLASS_NAMES
from roadwatch.errors import InputError
from roadwatch.events import Event
from roadwatch.recording import Recording
from roadwatch.vision.camera import Camera


@dataclass(frozen=True)
class CoordinateSystem:
    """One node of the ``coordinate_systems`` tree.

    ``pose`` is ``pose_wrt_parent`` as a 4x4 matrix (row-major in the file), ``None`` when not
    given. Its direction depends on the node (see :func:`read_openlabel`).
    """

    name: str
    type: str
    parent: str | None
    children: tuple[str, ...]
    pose: np.ndarray | None = field(default=None, compare=False)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "type": self.type,
            "parent": self.parent or "",
            "children": list(self.children),
        }
        if self.pose is not None:
            out["pose_wrt_parent"] = {"matrix4x4": [float(v) for v in self.pose.reshape(-1)]}
        return out


@dataclass(frozen=True, eq=False)
class Boxes2D:
    """2D boxes (``object_data.bbox``) as columns, one row per box.

    ``frame`` is the frame number (as in the recording), ``timestamp`` s, ``track`` the track id
    (object UUID), ``cls`` the class code, ``sensor`` the camera the box belongs to ("" where not
    known), ``name`` the box name (e.g. ``full_bbox``), ``x_center, y_center, width, height`` px.
    """

    frame: np.ndarray
    timestamp: np.ndarray
    track: np.ndarray
    cls: np.ndarray
    sensor: np.ndarray
    name: np.ndarray
    x_center: np.ndarray
    y_center: np.ndarray
    width: np.ndarray
    height: np.ndarray

    @property
    def n(self) -> int:
        return len(self.frame)

    def for_sensor(self, sensor: str) -> np.ndarray:
        """Row indices of the boxes of one camera."""
        return np.flatnonzero(self.sensor == sensor)

    def to_arrow(self) -> pa.Table:
        return pa.table(
            {
                "frame": pa.array(self.frame, pa.int64()),
                "timestamp": pa.array(self.timestamp, pa.float64()),
                "track_id": pa.array(self.track.astype(str), pa.string()),
                "class": pa.array(np.asarray(CLASS_NAMES, dtype=object)[self.cls].astype(str)),
                "sensor": pa.array(self.sensor.astype(str), pa.string()),
                "name": pa.array(self.name.astype(str), pa.string()),
                "x_center": pa.array(self.x_center, pa.float64()),
                "y_center": pa.array(self.y_center, pa.float64()),
                "width": pa.array(self.width, pa.float64()),
                "height": pa.array(self.height, pa.float64()),
            }
        )


@dataclass(frozen=True, eq=False)
class OpenLabelData:
    """What :func:`read_openlabel` found.

    ``frames`` (int64), ``frame_time`` (s) and ``frame_time_ns`` (int64) describe every frame read,
    in time order, including frames without 3D objects; ``frame_properties[frame]`` is each
    frame's raw ``frame_properties``; ``frame_source[frame]`` its ``(file, frame key)``.
    ``label_frame`` is the coordinate system the cuboids are in (``None`` where unknown),
    ``sensor`` the sensor named by the file names.
    """

    source: str
    recording_or_none: Recording | None
    boxes2d: Boxes2D
    cameras: dict[str, Camera]
    coordinate_systems: dict[str, CoordinateSystem]
    streams: dict[str, Any]
    frames: np.ndarray
    frame_time: np.ndarray
    frame_time_ns: np.ndarray
    frame_properties: dict[int, dict[str, Any]]
    frame_source: dict[int, tuple[str, str]]
    label_frame: str | None
    sensor: str | None
    metadata: dict[str, Any]
    events: tuple[Event, ...] = ()
    warnings: tuple[str, ...] = ()

    @property
    def has_recording(self) -> bool:
        return self.recording_or_none is not None

    @property
    def recording(self) -> Recording:
        """The 3D detections; :class:`InputError` if the labels hold no 3D cuboid at all."""
        if self.recording_or_none is None:
            raise InputError(
                f"no 3D cuboids to track (camera-only labels: {self.boxes2d.n} 2D boxes)",
                source=self.source,
                field="object_data.cuboid",
            )
        return self.recording_or_none

    @property
    def coordinate_systems_json(self) -> dict[str, Any]:
        """``coordinate_systems`` ready to be written again."""
        return {name: cs.to_dict() for name, cs in self.coordinate_systems.items()}


@dataclass
class FrameIn:
    """One frame as found in a file, before sorting."""

    file: Path
    key: str
    body: dict[str, Any]
    ns: int | None
    ts: float | None
    top_objects: dict[str, Any]
