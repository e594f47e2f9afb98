"""ASAM OpenLABEL 1.0 as published by the TUM Traffic (TUMTraf / A9) datasets: reader and writer.

Read: one file with one or many frames, or a folder of per-frame files
``<sec>_<nsec>_<sensor>.json``. 3D cuboids become a :class:`~roadwatch.recording.Recording`
(object UUID = track id), 2D boxes a :class:`Boxes2D` table, calibrations
:class:`~roadwatch.vision.camera.Camera` objects. Write: a recording (and events) back to
OpenLABEL, one file per frame or one multi-frame file. Conventions: ``docs/openlabel.md``.
"""

from __future__ import annotations

import itertools
import math
import re
import uuid as uuidlib
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from decimal import ROUND_HALF_EVEN, Decimal, InvalidOperation
from pathlib import Path
from typing import Any

import numpy as np
import orjson
import pyarrow as pa

from roadwatch.classes import CLASS_CODE, CLASS_NAMES, normalize_class
from roadwatch.errors import InputError
from roadwatch.events import Event
from roadwatch.io.atomic import atomic_dir, atomic_path
from roadwatch.io.jsonfile import load_json
from roadwatch.recording import CONTRACT_COLUMNS, Recording
from roadwatch.vision.camera import Camera

SCHEMA_VERSION = "1.0.0"
#: ``<sec>_<nsec>`` at the start of a TUMTraf file name, then ``_<sensor>`` (``.json`` removed).
FILE_TIME_RE = re.compile(r"^(\d+)_(\d{9})(?:_(.+))?$")
#: Length of a cuboid ``val``: x, y, z, qx, qy, qz, qw, length, width, height.
CUBOID_LEN = 10
#: The camera-only placeholder cuboid: no 3D pose.
PLACEHOLDER_CUBOID = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
#: Length of a 2D ``bbox`` ``val``: x_center, y_center, width, height (px).
BBOX_LEN = 4
NS_PER_S = 10**9
#: Tolerance when placing event times on frame times, s.
FRAME_TIME_TOL_S = 1e-6
#: Extras with a fixed meaning (not attributes): exact frame time, object name, original track id.
TIMESTAMP_NS = "timestamp_ns"
NAME_EXTRA = "name"
TRACK_ID_ATTR = "track_id"
#: Attribute names that would collide with contract columns get this prefix as extras.
ATTR_PREFIX = "attr_"
#: ``vec`` attribute read into ``vx, vy`` (and the extra ``vz``), m/s in the label frame.
VELOCITY_ATTR = "velocity"
#: Sensor name used in written file names when none is given or found.
DEFAULT_SENSOR = "roadwatch"
_UUID_RE = re.compile(
    r"^[0-9a-fA-F]{8}-[0-9a-fA-F]{4}-[0-9a-fA-F]{4}-[0-9a-fA-F]{4}-[0-9a-fA-F]{12}$"
)
_UID_RE = re.compile(r"^(-?[0-9]+)$")
#: Namespace of the deterministic UUIDs the writer gives track ids that are no valid OpenLABEL uid.
_TRACK_NAMESPACE = uuidlib.UUID("6f1d3a52-1c1e-4d0b-9a55-6b1e4e0c7a11")


# ---------------------------------------------------------------------------- records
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


# ---------------------------------------------------------------------------- helpers
def quaternion_to_yaw(qx: np.ndarray, qy: np.ndarray, qz: np.ndarray, qw: np.ndarray) -> np.ndarray:
    """Yaw (rad, about z, in (-pi, pi]) of scalar-last quaternions (normalised first)."""
    q = np.stack(np.broadcast_arrays(*(np.asarray(v, np.float64) for v in (qx, qy, qz, qw))))
    norm = np.sqrt((q * q).sum(axis=0))
    x, y, z, w = q / norm
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def yaw_to_quaternion(yaw: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Scalar-last quaternion ``(0, 0, sin(yaw/2), cos(yaw/2))`` of a rotation about z by ``yaw`` rad."""
    half = np.asarray(yaw, np.float64) / 2.0
    zero = np.zeros_like(half)
    return zero, zero, np.sin(half), np.cos(half)


def _ns_from_decimal_text(text: str) -> int | None:
    try:
        d = Decimal(text.strip())
    except InvalidOperation:
        return None
    if not d.is_finite():
        return None
    return int((d * NS_PER_S).to_integral_value(rounding=ROUND_HALF_EVEN))


def _ns_from_float(t: float) -> int:
    """The float ``t`` s (exactly as stored) in ns, rounded half-even."""
    return int((Decimal(t) * NS_PER_S).to_integral_value(rounding=ROUND_HALF_EVEN))


def _seconds_from_ns(ns: int) -> float:
    """Correctly rounded float seconds of an integer ns time."""
    sign = "-" if ns < 0 else ""
    sec, nsec = divmod(abs(ns), NS_PER_S)
    return float(f"{sign}{sec}.{nsec:09d}")


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _frame_label(key: str) -> str:
    return f"frame '{key}'"


def _matrix(value: Any, shape: tuple[int, int]) -> np.ndarray | None:
    """A matrix of ``shape`` from a flat or nested list of numbers, ``None`` when it does not fit."""
    if not isinstance(value, list):
        return None
    flat: list[Any] = []
    for v in value:
        if isinstance(v, list):
            flat.extend(v)
        else:
            flat.append(v)
    if len(flat) != shape[0] * shape[1] or not all(_is_number(v) for v in flat):
        return None
    return np.array(flat, dtype=np.float64).reshape(shape)


def _pose_from_json(pose: Any) -> np.ndarray | None:
    """``pose_wrt_parent``: ``matrix4x4`` (16 numbers, row-major) or ``quaternion`` + ``translation``."""
    if not isinstance(pose, dict):
        return None
    if "matrix4x4" in pose:
        return _matrix(pose["matrix4x4"], (4, 4))
    q, t = pose.get("quaternion"), pose.get("translation")
    if isinstance(q, list) and isinstance(t, list) and len(q) == 4 and len(t) == 3:
        if not all(_is_number(v) for v in (*q, *t)):
            return None
        x, y, z, w = np.asarray(q, np.float64) / np.linalg.norm(q)
        m = np.eye(4)
        m[:3, :3] = [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
        m[:3, 3] = t
        return m
    return None


# ---------------------------------------------------------------------------- file access
def _load(path: Path) -> dict[str, Any]:
    """The ``openlabel`` object of one file (errors name the file and the field)."""
    doc = load_json(path)
    if not isinstance(doc, dict) or "openlabel" not in doc:
        raise InputError(
            "no top-level 'openlabel' object (not an OpenLABEL file)",
            source=path,
            field="openlabel",
        )
    ol = doc["openlabel"]
    if not isinstance(ol, dict):
        raise InputError("expected a JSON object", source=path, field="openlabel")
    frames = ol.get("frames")
    if not isinstance(frames, dict) or not frames:
        raise InputError("no frames", source=path, field="openlabel.frames")
    for key, frame in frames.items():
        if not isinstance(frame, dict):
            raise InputError(
                f"{_frame_label(key)}: expected a JSON object", source=path, field="frames"
            )
    return ol


@dataclass
class _FrameIn:
    """One frame as found in a file, before sorting."""

    file: Path
    key: str
    body: dict[str, Any]
    ns: int | None
    ts: float | None
    top_objects: dict[str, Any]


def _frame_time(
    path: Path, key: str, body: dict[str, Any], name_ns: int | None
) -> tuple[int | None, float | None]:
    """(exact ns or None, float s or None) of a frame: file name, then ``frame_properties``."""
    if name_ns is not None:
        return name_ns, _seconds_from_ns(name_ns)
    fp = body.get("frame_properties")
    if fp is None:
        return None, None
    if not isinstance(fp, dict):
        raise InputError(
            f"{_frame_label(key)}: expected a JSON object", source=path, field="frame_properties"
        )
    ns_val = fp.get(TIMESTAMP_NS)
    if isinstance(ns_val, int) and not isinstance(ns_val, bool):
        return ns_val, _seconds_from_ns(ns_val)
    ts = fp.get("timestamp")
    if ts is None:
        return None, None
    if isinstance(ts, str):
        ns = _ns_from_decimal_text(ts)
        if ns is None:
            raise InputError(
                f"{_frame_label(key)}: not a number: {ts!r}",
                source=path,
                field="frame_properties.timestamp",
            )
        return ns, _seconds_from_ns(ns)
    if not _is_number(ts):
        raise InputError(
            f"{_frame_label(key)}: expected a finite number, got {ts!r}",
            source=path,
            field="frame_properties.timestamp",
        )
    return _ns_from_float(float(ts)), float(ts)


def _key_order(key: str) -> tuple[int, int | str]:
    return (0, int(key)) if _UID_RE.match(key) else (1, key)


# ---------------------------------------------------------------------------- reader
def read_openlabel(
    path: str | Path,
    *,
    z_is_bottom: bool = False,
    frame_rate_hz: float | None = None,
    label_frame: str | None = None,
) -> OpenLabelData:
    """Read OpenLABEL labels: a file (one or many frames) or a folder of per-frame ``.json`` files.

    - Time of a frame: ``<sec>_<nsec>`` at the start of the file name (single-frame files; exact,
      kept as the int64 extra ``timestamp_ns``), else ``frame_properties.timestamp_ns``, else
      ``frame_properties.timestamp`` (s). Frames are sorted by that time in integer ns, then file
      name, then frame key. A frame without any time is an error unless ``frame_rate_hz`` is
      given: then frames are ordered by file name and frame key and timed ``index / rate`` s.
    - Frame numbers: the frame keys when they are distinct integers that increase with time,
      else the position (0, 1, ...) in time order.
    - ``z_is_bottom``: the cuboid z is the bottom of the box (A9 highway); height/2 is added.
    - ``label_frame``: the coordinate system the cuboids are in; by default the sensor of the file
      name, else the most common ``sensor_id`` attribute, when that is a node of the tree.

    Raises :class:`InputError` naming the file, the field and the frame key for bad input.
    """
    path = Path(path)
    if path.is_dir():
        files = sorted(p for p in path.glob("*.json") if p.is_file())
        if not files:
            raise InputError("folder holds no OpenLABEL .json files", source=path)
    elif path.exists():
        files = [path]
    else:
        raise InputError("no such file or folder", source=path)

    frames_in: list[_FrameIn] = []
    coordinate_systems: dict[str, CoordinateSystem] = {}
    streams: dict[str, Any] = {}
    metadata: dict[str, Any] = {}
    events_raw: dict[str, tuple[Path, dict[str, Any]]] = {}
    sensors: Counter[str] = Counter()
    for file in files:
        ol = _load(file)
        if not metadata and isinstance(ol.get("metadata"), dict):
            metadata = dict(ol["metadata"])
        coordinate_systems.update(_parse_coordinate_systems(file, ol.get("coordinate_systems")))
        if isinstance(ol.get("streams"), dict):
            streams.update(ol["streams"])
        if isinstance(ol.get("actions"), dict):
            for uid, action in ol["actions"].items():
                if isinstance(action, dict):
                    events_raw.setdefault(str(uid), (file, action))
        top_objects = ol.get("objects") if isinstance(ol.get("objects"), dict) else {}
        m = FILE_TIME_RE.match(file.stem)
        name_ns = None
        if m:
            if m.group(3):
                sensors[m.group(3)] += 1
            if len(ol["frames"]) == 1:
                name_ns = int(m.group(1)) * NS_PER_S + int(m.group(2))
        for key, body in ol["frames"].items():
            ns, ts = _frame_time(file, str(key), body, name_ns)
            frames_in.append(_FrameIn(file, str(key), body, ns, ts, top_objects))

    source = str(path)
    missing = [f for f in frames_in if f.ns is None]
    if missing and frame_rate_hz is None:
        f = missing[0]
        raise InputError(
            f"{_frame_label(f.key)}: no frame time (the file name has no <sec>_<nsec> and "
            "frame_properties.timestamp is missing); pass frame_rate_hz (CLI: --frame-rate) "
            "to time frames by index",
            source=f.file,
            field="frame_properties.timestamp",
        )
    if missing:
        if not (isinstance(frame_rate_hz, int | float) and frame_rate_hz > 0):
            raise InputError(f"must be positive, got {frame_rate_hz!r}", field="frame_rate_hz")
        frames_in.sort(key=lambda f: (str(f.file), _key_order(f.key)))
        for i, f in enumerate(frames_in):
            f.ts = i / float(frame_rate_hz)
            f.ns = _ns_from_float(f.ts)
    else:
        frames_in.sort(key=lambda f: (f.ns, str(f.file), _key_order(f.key)))

    keys = [f.key for f in frames_in]
    numbers: list[int]
    if all(_UID_RE.match(k) and int(k) >= 0 for k in keys):
        ints = [int(k) for k in keys]
        numbers = ints if all(b > a for a, b in itertools.pairwise(ints)) else []
    else:
        numbers = []
    if not numbers:
        numbers = list(range(len(frames_in)))

    sensor = sensors.most_common(1)[0][0] if sensors else None
    parsed = _parse_objects(frames_in, numbers, z_is_bottom=z_is_bottom)

    warnings: list[str] = []
    lf = label_frame
    if lf is None:
        for cand in (sensor, parsed.common_sensor_id):
            if cand and cand in coordinate_systems:
                lf = cand
                break
    elif lf not in coordinate_systems:
        raise InputError(
            f"label frame {lf!r} is not in coordinate_systems", source=path, field="label_frame"
        )
    cameras = _build_cameras(path, streams, coordinate_systems, lf, warnings)
    events = _parse_events(events_raw, numbers, frames_in, warnings)

    return OpenLabelData(
        source=source,
        recording_or_none=parsed.recording(source),
        boxes2d=parsed.boxes(),
        cameras=cameras,
        coordinate_systems=coordinate_systems,
        streams=streams,
        frames=np.asarray(numbers, dtype=np.int64),
        frame_time=np.array([f.ts for f in frames_in], dtype=np.float64),
        frame_time_ns=np.array([f.ns for f in frames_in], dtype=np.int64),
        frame_properties={
            n: dict(f.body.get("frame_properties") or {})
            for n, f in zip(numbers, frames_in, strict=True)
        },
        frame_source={n: (str(f.file), f.key) for n, f in zip(numbers, frames_in, strict=True)},
        label_frame=lf,
        sensor=sensor,
        metadata=metadata,
        events=tuple(events),
        warnings=tuple(warnings),
    )


def _parse_coordinate_systems(path: Path, raw: Any) -> dict[str, CoordinateSystem]:
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        raise InputError("expected a JSON object", source=path, field="coordinate_systems")
    out = {}
    for name, node in raw.items():
        where = f"coordinate_systems.{name}"
        if not isinstance(node, dict):
            raise InputError("expected a JSON object", source=path, field=where)
        pose = None
        if "pose_wrt_parent" in node:
            pose = _pose_from_json(node["pose_wrt_parent"])
            if pose is None:
                raise InputError(
                    "expected matrix4x4 with 16 numbers (row-major) or quaternion + translation",
                    source=path,
                    field=f"{where}.pose_wrt_parent",
                )
        children = node.get("children") or []
        parent = node.get("parent") or None
        out[str(name)] = CoordinateSystem(
            name=str(name),
            type=str(node.get("type", "")),
            parent=None if parent is None else str(parent),
            children=tuple(str(c) for c in children) if isinstance(children, list) else (),
            pose=pose,
        )
    return out


def _is_camera_node(name: str, streams: Mapping[str, Any]) -> bool:
    """Camera nodes' poses map parent -> camera; all other nodes' poses map node -> parent."""
    st = streams.get(name)
    if isinstance(st, dict):
        if str(st.get("type", "")).lower() == "camera":
            return True
        props = st.get("stream_properties")
        if isinstance(props, dict) and "intrinsics_pinhole" in props:
            return True
    return "camera" in name.lower()


def _to_root(
    name: str, cs: Mapping[str, CoordinateSystem], streams: Mapping[str, Any]
) -> tuple[np.ndarray, str]:
    """Transform node -> root of its tree (4x4) and the root's name.

    Raises ``KeyError``/``ValueError`` where the chain is broken (missing node or pose, or a cycle).
    """
    m = np.eye(4)
    seen = set()
    node = cs[name]
    while node.parent:
        if node.name in seen:
            raise ValueError(f"cycle at {node.name!r}")
        seen.add(node.name)
        if node.pose is None:
            raise ValueError(f"{node.name!r} has no pose_wrt_parent")
        up = np.linalg.inv(node.pose) if _is_camera_node(node.name, streams) else node.pose
        m = up @ m
        if node.parent not in cs:
            raise KeyError(f"parent {node.parent!r} of {node.name!r} is not defined")
        node = cs[node.parent]
    return m, node.name


def _build_cameras(
    path: Path,
    streams: Mapping[str, Any],
    cs: Mapping[str, CoordinateSystem],
    label_frame: str | None,
    warnings: list[str],
) -> dict[str, Camera]:
    cameras: dict[str, Camera] = {}
    for name, st in streams.items():
        if not isinstance(st, dict):
            continue
        props = st.get("stream_properties")
        intr = props.get("intrinsics_pinhole") if isinstance(props, dict) else None
        if not isinstance(intr, dict):
            continue
        where = f"streams.{name}.stream_properties.intrinsics_pinhole"
        p_mat = _matrix(intr.get("camera_matrix_3x4"), (3, 4))
        if p_mat is None:
            raise InputError(
                "expected camera_matrix_3x4 with 3x4 numbers", source=path, field=where
            )
        w, h = intr.get("width_px"), intr.get("height_px")
        if not (_is_number(w) and _is_number(h) and w > 0 and h > 0):
            raise InputError(
                f"expected positive width_px and height_px, got {w!r}, {h!r}",
                source=path,
                field=where,
            )
        dist_raw = intr.get("distortion_coeffs_1xN") or []
        dist = (
            np.asarray(dist_raw, dtype=np.float64)
            if isinstance(dist_raw, list) and all(_is_number(v) for v in dist_raw)
            else np.zeros(0)
        )
        frame: str | None
        if name in cs and label_frame is not None:
            try:
                cam_root, r1 = _to_root(name, cs, streams)
                lab_root, r2 = _to_root(label_frame, cs, streams)
                if r1 != r2:
                    raise ValueError(f"{name!r} and {label_frame!r} are in different trees")
            except (KeyError, ValueError) as err:
                warnings.append(f"camera {name}: no pose to the label frame ({err})")
                continue
            pose = np.linalg.inv(cam_root) @ lab_root
            frame = label_frame
        elif name in cs and cs[name].pose is not None:
            pose = cs[name].pose
            frame = cs[name].parent
        else:
            pose, frame = np.eye(4), name
            warnings.append(f"camera {name}: not in coordinate_systems; points taken in its frame")
        cameras[str(name)] = Camera(
            name=str(name),
            width_px=int(w),
            height_px=int(h),
            P=p_mat,
            pose=pose,
            distortion=dist,
            frame=frame,
        )
    return cameras


class _Columns:
    """Accumulates the rows of the 3D table and of the 2D boxes."""

    def __init__(self) -> None:
        self.ts: list[float] = []
        self.ns: list[int] = []
        self.frame: list[int] = []
        self.track: list[str] = []
        self.cls: list[str] = []
        self.name: list[str | None] = []
        self.cuboid: list[list[float]] = []
        self.where: list[tuple[Path, str, str]] = []  # (file, frame key, uid) per row
        # attribute name -> (kind, {row: value})
        self.attrs: dict[str, tuple[str, dict[int, Any]]] = {}
        self.b_frame: list[int] = []
        self.b_ts: list[float] = []
        self.b_track: list[str] = []
        self.b_cls: list[int] = []
        self.b_sensor: list[str] = []
        self.b_name: list[str] = []
        self.b_val: list[list[float]] = []
        self.sensor_ids: Counter[str] = Counter()
        self.z_is_bottom = False

    @property
    def common_sensor_id(self) -> str | None:
        return self.sensor_ids.most_common(1)[0][0] if self.sensor_ids else None

    def add_attr(self, name: str, kind: str, row: int, value: Any) -> None:
        slot = self.attrs.get(name)
        if slot is None:
            self.attrs[name] = (kind, {row: value})
        elif slot[0] == kind:
            slot[1][row] = value
        # a name seen before with another kind is malformed: skipped

    def recording(self, source: str) -> Recording | None:
        n = len(self.ts)
        if n == 0:
            return None
        cub = np.asarray(self.cuboid, dtype=np.float64).reshape(n, CUBOID_LEN)
        _check_cuboids(cub, self.where)
        yaw = quaternion_to_yaw(cub[:, 3], cub[:, 4], cub[:, 5], cub[:, 6])
        z = cub[:, 2] + cub[:, 9] / 2.0 if self.z_is_bottom else cub[:, 2]
        floats: dict[str, np.ndarray] = {
            "z": z,
            "yaw": yaw,
            "length": cub[:, 7],
            "width": cub[:, 8],
            "height": cub[:, 9],
        }
        extras: dict[str, np.ndarray] = {TIMESTAMP_NS: np.asarray(self.ns, dtype=np.int64)}
        if any(v is not None for v in self.name):
            extras[NAME_EXTRA] = np.asarray(self.name, dtype=object)
        for name, (kind, values) in self.attrs.items():
            rows = np.fromiter(values.keys(), dtype=np.int64, count=len(values))
            if kind == "velocity":
                vel = np.full((n, 3), np.nan)
                vel[rows] = np.asarray(list(values.values()), dtype=np.float64)
                floats["vx"], floats["vy"] = vel[:, 0], vel[:, 1]
                if np.any(vel[rows, 2] != 0):
                    extras["vz"] = vel[:, 2]
                continue
            if kind == "num":
                col = np.full(n, np.nan)
                col[rows] = np.fromiter(values.values(), dtype=np.float64, count=len(values))
            else:
                col = np.full(n, None, dtype=object)
                col[rows] = np.asarray(list(values.values()), dtype=object)
            if name == "score" and kind == "num":
                floats["score"] = col
            else:
                reserved = name in CONTRACT_COLUMNS or name in (
                    TIMESTAMP_NS,
                    NAME_EXTRA,
                    "vz",
                    TRACK_ID_ATTR,
                )
                extras[ATTR_PREFIX + name if reserved else name] = col
        try:
            return Recording.from_columns(
                np.asarray(self.ts, dtype=np.float64),
                np.asarray(self.track, dtype=object),
                cub[:, 0],
                cub[:, 1],
                classes=np.asarray(self.cls, dtype=object),
                frame=np.asarray(self.frame, dtype=np.int64),
                extras=extras,
                source=source,
                **floats,
            )
        except InputError as err:  # name the file, frame and object instead of an inner row
            if err.row is None or not 1 <= err.row <= n:
                raise
            file, key, uid = self.where[err.row - 1]
            raise InputError(
                f"{_frame_label(key)}, object {uid}: {err.reason}", source=file, field=err.field
            ) from None

    def boxes(self) -> Boxes2D:
        val = np.asarray(self.b_val, dtype=np.float64).reshape(-1, BBOX_LEN)
        return Boxes2D(
            frame=np.asarray(self.b_frame, dtype=np.int64),
            timestamp=np.asarray(self.b_ts, dtype=np.float64),
            track=np.asarray(self.b_track, dtype=object),
            cls=np.asarray(self.b_cls, dtype=np.int8),
            sensor=np.asarray(self.b_sensor, dtype=object),
            name=np.asarray(self.b_name, dtype=object),
            x_center=val[:, 0],
            y_center=val[:, 1],
            width=val[:, 2],
            height=val[:, 3],
        )


def _parse_attributes(cols: _Columns, row: int, attrs: Any) -> str | None:
    """Read ``text`` / ``num`` / ``boolean`` / ``vec`` attributes of one cuboid into ``cols``.

    Malformed groups or entries are skipped. Returns the ``track_id`` text attribute, if any.
    """
    track_id = None
    if not isinstance(attrs, dict):
        return None
    for kind in ("text", "num", "boolean", "vec"):
        group = attrs.get(kind)
        if not isinstance(group, list):
            continue
        for entry in group:
            if not isinstance(entry, dict):
                continue
            name, val = entry.get("name"), entry.get("val")
            if not isinstance(name, str) or not name:
                continue
            if kind == "text" and isinstance(val, str):
                if name == TRACK_ID_ATTR:
                    track_id = val
                    continue
                if name == "sensor_id" and val:
                    cols.sensor_ids[val] += 1
                cols.add_attr(name, "text", row, val)
            elif kind == "num" and _is_number(val):
                cols.add_attr(name, "num", row, float(val))
            elif kind == "boolean" and isinstance(val, bool):
                cols.add_attr(name, "boolean", row, val)
            elif (
                kind == "vec"
                and name == VELOCITY_ATTR
                and isinstance(val, list)
                and len(val) in (2, 3)
                and all(_is_number(v) for v in val)
            ):
                cols.add_attr(VELOCITY_ATTR, "velocity", row, [*map(float, val), 0.0][:3])
            # other vec attributes (track_history, ...) do not fit a column: skipped
    return track_id


_NUMERIC = frozenset((int, float))
_PLACEHOLDER_LIST = list(PLACEHOLDER_CUBOID)


def _cuboid_val(file: Path, key: str, uid: str, cuboid: Any) -> list[float] | None:
    """The 10 numbers of a cuboid, ``None`` for no 3D pose (absent or the placeholder).

    Checks the structure and the types here; finiteness, sizes and quaternions are checked for
    all rows at once in :func:`_check_cuboids`.
    """
    if cuboid is None:
        return None
    if isinstance(cuboid, list):  # OpenLABEL allows a list of cuboids: take the first
        if not cuboid:
            return None
        cuboid = cuboid[0]
    if not isinstance(cuboid, dict) or "val" not in cuboid:
        raise InputError(
            f"{_frame_label(key)}, object {uid}: expected {{'name': ..., 'val': [...]}}",
            source=file,
            field="object_data.cuboid",
        )
    val = cuboid["val"]
    if not isinstance(val, list) or len(val) != CUBOID_LEN:
        got = len(val) if isinstance(val, list) else type(val).__name__
        raise InputError(
            f"{_frame_label(key)}, object {uid}: expected {CUBOID_LEN} numbers [x, y, z, qx, qy, "
            f"qz, qw, length, width, height], got {got}",
            source=file,
            field="object_data.cuboid.val",
        )
    if not all(type(v) in _NUMERIC for v in val):  # bool is not a number here
        bad = next(i for i, v in enumerate(val) if type(v) not in _NUMERIC)
        raise InputError(
            f"{_frame_label(key)}, object {uid}: value {bad} is not a finite number: {val[bad]!r}",
            source=file,
            field="object_data.cuboid.val",
        )
    if val == _PLACEHOLDER_LIST:
        return None
    return val


def _check_cuboids(cub: np.ndarray, where: Sequence[tuple[Path, str, str]]) -> None:
    """Finite values, positive sizes and non-zero quaternions in every row of ``cub`` (n, 10)."""
    checks = (
        (~np.isfinite(cub).all(axis=1), "values must be finite numbers"),
        ((cub[:, 7:] <= 0).any(axis=1), "length, width, height must be positive"),
        ((cub[:, 3:7] == 0).all(axis=1), "zero quaternion"),
    )
    for bad, what in checks:
        if bad.any():
            r = int(np.flatnonzero(bad)[0])
            file, key, uid = where[r]
            raise InputError(
                f"{_frame_label(key)}, object {uid}: {what}, got {cub[r].tolist()}",
                source=file,
                field="object_data.cuboid.val",
            )


def _parse_objects(
    frames_in: Sequence[_FrameIn], numbers: Sequence[int], *, z_is_bottom: bool
) -> _Columns:
    cols = _Columns()
    cols.z_is_bottom = z_is_bottom
    class_of: dict[str, str] = {}
    for number, fr in zip(numbers, frames_in, strict=True):
        objects = fr.body.get("objects") or {}
        if not isinstance(objects, dict):
            raise InputError(
                f"{_frame_label(fr.key)}: expected a JSON object keyed by object UUID",
                source=fr.file,
                field="objects",
            )
        m = FILE_TIME_RE.match(fr.file.stem)
        file_sensor = m.group(3) if m and m.group(3) else ""
        for uid, obj in objects.items():
            od = obj.get("object_data", {}) if isinstance(obj, dict) else None
            if not isinstance(od, dict):
                raise InputError(
                    f"{_frame_label(fr.key)}, object {uid}: expected a JSON object",
                    source=fr.file,
                    field="object_data",
                )
            top = fr.top_objects.get(uid) if fr.top_objects else None
            top = top if isinstance(top, dict) else {}
            raw_type = od.get("type", top.get("type"))
            cls_name = class_of.get(raw_type) if isinstance(raw_type, str) else None
            if cls_name is None:
                if not isinstance(raw_type, str):
                    raise InputError(
                        f"{_frame_label(fr.key)}, object {uid}: missing class",
                        source=fr.file,
                        field="object_data.type",
                    )
                try:
                    cls_name = class_of[raw_type] = normalize_class(raw_type)
                except ValueError as err:
                    raise InputError(
                        f"{_frame_label(fr.key)}, object {uid}: {err}",
                        source=fr.file,
                        field="object_data.type",
                    ) from None
            name = od.get("name", top.get("name"))
            cuboid = od.get("cuboid")
            nums = _cuboid_val(fr.file, fr.key, uid, cuboid)
            track = str(uid)
            if nums is not None:
                row = len(cols.ts)
                attrs = cuboid[0] if isinstance(cuboid, list) else cuboid
                tid = _parse_attributes(cols, row, attrs.get("attributes"))
                if tid:
                    track = tid
                cols.ts.append(fr.ts)
                cols.ns.append(fr.ns)
                cols.frame.append(number)
                cols.track.append(track)
                cols.cls.append(cls_name)
                cols.name.append(name if isinstance(name, str) else None)
                cols.cuboid.append(nums)
                cols.where.append((fr.file, fr.key, str(uid)))
            bboxes = od.get("bbox")
            if bboxes:
                _parse_bboxes(cols, fr, number, track, cls_name, bboxes, file_sensor)
    return cols


def _parse_bboxes(
    cols: _Columns,
    fr: _FrameIn,
    number: int,
    track: str,
    cls_name: str,
    bboxes: Any,
    file_sensor: str,
) -> None:
    if isinstance(bboxes, dict):
        bboxes = [bboxes]
    if not isinstance(bboxes, list):
        raise InputError(
            f"{_frame_label(fr.key)}, object {track}: expected a list of boxes",
            source=fr.file,
            field="object_data.bbox",
        )
    for box in bboxes:
        val = box.get("val") if isinstance(box, dict) else None
        if not (isinstance(val, list) and len(val) == BBOX_LEN and all(map(_is_number, val))):
            raise InputError(
                f"{_frame_label(fr.key)}, object {track}: expected {BBOX_LEN} numbers "
                f"[x_center, y_center, width, height], got {val!r}",
                source=fr.file,
                field="object_data.bbox.val",
            )
        sensor = box.get("stream") or box.get("coordinate_system")
        if not isinstance(sensor, str) or not sensor:
            sensor = None
            attrs = box.get("attributes")
            text = attrs.get("text") if isinstance(attrs, dict) else None
            for entry in text if isinstance(text, list) else []:
                if (
                    isinstance(entry, dict)
                    and entry.get("name") == "sensor_id"
                    and isinstance(entry.get("val"), str)
                ):
                    sensor = entry["val"]
                    break
        cols.b_frame.append(number)
        cols.b_ts.append(fr.ts)
        cols.b_track.append(track)
        cols.b_cls.append(CLASS_CODE[cls_name])
        cols.b_sensor.append(sensor or file_sensor or "")
        cols.b_name.append(str(box.get("name", "")))
        cols.b_val.append([float(v) for v in val])


# ---------------------------------------------------------------------------- events
def _data_items(data: Any, kind: str) -> dict[str, Any]:
    group = data.get(kind) if isinstance(data, dict) else None
    out: dict[str, Any] = {}
    for entry in group if isinstance(group, list) else []:
        if isinstance(entry, dict) and isinstance(entry.get("name"), str) and "val" in entry:
            out.setdefault(entry["name"], entry["val"])
    return out


def _parse_events(
    raw: Mapping[str, tuple[Path, dict[str, Any]]],
    numbers: Sequence[int],
    frames_in: Sequence[_FrameIn],
    warnings: list[str],
) -> list[Event]:
    """Contract events back from ``actions`` written by :func:`write_openlabel`.

    An action without ``start_time`` / ``end_time`` in its ``action_data`` is taken over the
    times of the frames its ``frame_intervals`` cover. Actions that do not fit are skipped with a
    warning.
    """
    times = {n: f.ts for n, f in zip(numbers, frames_in, strict=True)}
    events = []
    for uid, (file, action) in sorted(raw.items(), key=lambda kv: _key_order(kv[0])):
        data = action.get("action_data")
        num, text, vec = (_data_items(data, k) for k in ("num", "text", "vec"))
        obj: dict[str, Any] = {"type": action.get("type"), "track_ids": vec.get("track_ids", [])}
        for key in ("start_time", "end_time", "x", "y", "detected_time", "candidate_time"):
            if key in num:
                obj[key] = num[key]
        if "confidence" in num:
            obj["confidence"] = num["confidence"]
        for key in ("status", "lane_id"):
            if key in text:
                obj[key] = text[key]
        if "sources" in vec:
            obj["sources"] = vec["sources"]
        if "details" in text:
            try:
                obj["details"] = orjson.loads(text["details"])
            except (orjson.JSONDecodeError, TypeError):
                warnings.append(f"action {uid}: details are not JSON; dropped")
        if "start_time" not in obj or "end_time" not in obj:
            covered = [
                times[f]
                for iv in action.get("frame_intervals") or []
                if isinstance(iv, dict)
                for f in (iv.get("frame_start"), iv.get("frame_end"))
                if f in times
            ]
            if covered:
                obj.setdefault("start_time", min(covered))
                obj.setdefault("end_time", max(covered))
        obj.setdefault("x", float("nan"))
        obj.setdefault("y", float("nan"))
        try:
            if not (_is_number(obj["x"]) and _is_number(obj["y"])):
                raise InputError("no position (x, y)", field="action_data")
            events.append(Event.from_dict(obj, source=str(file), row=None))
        except InputError as err:
            warnings.append(f"action {uid} is not a roadwatch event: {err.reason}; skipped")
    return events


def _frame_span(times: np.ndarray, frames: np.ndarray, start: float, end: float) -> tuple[int, int]:
    """First and last frame numbers covering ``start..end`` s.

    The first is the last frame at or before ``start`` (the first frame if ``start`` precedes it),
    the last is the last frame at or before ``end`` (at least the first).
    """
    i0 = int(np.searchsorted(times, start + FRAME_TIME_TOL_S, side="right")) - 1
    i1 = int(np.searchsorted(times, end + FRAME_TIME_TOL_S, side="right")) - 1
    i0 = min(max(i0, 0), len(times) - 1)
    i1 = min(max(i1, i0), len(times) - 1)
    return int(frames[i0]), int(frames[i1])


def _element_data(event: Event) -> dict[str, list[dict[str, Any]]]:
    num = [
        {"name": k, "val": float(getattr(event, k))}
        for k in (
            "start_time",
            "end_time",
            "x",
            "y",
            "detected_time",
            "candidate_time",
            "confidence",
        )
        if getattr(event, k) is not None and math.isfinite(getattr(event, k))
    ]
    text = [{"name": "status", "val": event.status}]
    if event.lane_id is not None:
        text.append({"name": "lane_id", "val": event.lane_id})
    if event.details:
        text.append({"name": "details", "val": orjson.dumps(event.details, default=str).decode()})
    vec = [{"name": "track_ids", "val": list(event.track_ids)}]
    if event.sources:
        vec.append({"name": "sources", "val": list(event.sources)})
    return {"num": num, "text": text, "vec": vec}


@dataclass
class _EventTables:
    """Top-level ``events``/``actions``/``relations``/``objects`` and which frames refer to them."""

    events: dict[str, Any]
    actions: dict[str, Any]
    relations: dict[str, Any]
    objects: dict[str, Any]
    span: dict[str, tuple[int, int]]


def _event_tables(
    events: Sequence[Event],
    rec: Recording,
    key_of: Mapping[str, str],
    cls_of: Mapping[str, str],
    name_of: Mapping[str, str],
) -> _EventTables:
    times, frames = rec.frame_times, rec.frame_ids
    ev: dict[str, Any] = {}
    ac: dict[str, Any] = {}
    rel: dict[str, Any] = {}
    objs: dict[str, Any] = {}
    span: dict[str, tuple[int, int]] = {}
    for i, e in enumerate(events):
        uid = str(i)
        f0, f1 = _frame_span(times, frames, e.start_time, e.end_time)
        span[uid] = (f0, f1)
        data = _element_data(e)
        name = f"{e.type}_{i}"
        ac[uid] = {
            "name": name,
            "type": e.type,
            "frame_intervals": [{"frame_start": f0, "frame_end": f1}],
            "action_data": data,
        }
        ev[uid] = {
            "name": name,
            "type": e.type,
            "frame_intervals": [{"frame_start": f0, "frame_end": f0}],
            "event_data": data,
        }
        subjects = [{"type": "event", "uid": uid}, {"type": "action", "uid": uid}]
        targets = []
        for t in e.track_ids:
            key = key_of.get(t)
            if key is None:
                continue
            targets.append({"type": "object", "uid": key})
            objs[key] = {"name": name_of[t], "type": cls_of[t]}
        rel[uid] = {
            "name": f"{name}_involves",
            "type": "involves",
            "frame_intervals": [{"frame_start": f0, "frame_end": f1}],
            "rdf_subjects": subjects,
            "rdf_objects": targets,
        }
    return _EventTables(ev, ac, rel, objs, span)


# ---------------------------------------------------------------------------- writer
def _object_key(track_id: str) -> str:
    """The OpenLABEL uid of a track: itself if a UUID or an integer, else a deterministic UUID."""
    if _UUID_RE.match(track_id) or _UID_RE.match(track_id):
        return track_id
    return str(uuidlib.uuid5(_TRACK_NAMESPACE, track_id))


def _attribute_columns(rec: Recording) -> list[tuple[str, str, list[Any]]]:
    """(attribute name, kind, per-row values) of the extras that are written as attributes."""
    out = []
    for name, col in rec.extras.items():
        if name in (TIMESTAMP_NS, NAME_EXTRA, "vz"):
            continue
        attr = name[len(ATTR_PREFIX) :] if name.startswith(ATTR_PREFIX) else name
        arr = np.asarray(col)
        if arr.dtype.kind == "b":
            out.append((attr, "boolean", arr.tolist()))
        elif arr.dtype.kind in "iuf":
            out.append((attr, "num", arr.astype(np.float64).tolist()))
        elif arr.dtype.kind in "OUS":
            vals = arr.tolist()
            kinds = {type(v) for v in vals if v is not None}
            if kinds <= {bool}:
                out.append((attr, "boolean", vals))
            elif kinds <= {str}:
                out.append((attr, "text", vals))
            elif kinds <= {int, float}:
                out.append((attr, "num", vals))
            else:
                out.append((attr, "text", [None if v is None else str(v) for v in vals]))
    return out


def _num_json(v: float) -> float | int:
    """Integral values as JSON integers (``134`` not ``134.0``), others as floats."""
    return int(v) if float(v).is_integer() and abs(v) < 2**53 else float(v)


def write_openlabel(
    recording: Recording,
    path: str | Path,
    *,
    per_frame: bool = True,
    events: Iterable[Event] | None = None,
    coordinate_systems: Mapping[str, Any] | None = None,
    streams: Mapping[str, Any] | None = None,
    frame_properties: Mapping[int, Mapping[str, Any]] | None = None,
    sensor: str | None = None,
    z_is_bottom: bool = False,
) -> Path:
    """Write a recording (and events) as OpenLABEL 1.0, atomically.

    ``per_frame=True``: a folder ``path`` of files ``<sec>_<nsec>_<sensor>.json``, one per frame
    (the exact ``timestamp_ns`` extra is used where present); the folder is built beside the
    target and renamed into place (an existing target folder is replaced only if it holds nothing
    but ``.json`` files). ``per_frame=False``: one multi-frame file. ``sensor`` defaults to the
    single value of the ``sensor_id`` extra, else ``roadwatch``. ``coordinate_systems`` (raw
    dicts or :class:`CoordinateSystem`) and ``streams`` are written at the top level of every
    file; ``frame_properties[frame]`` is merged into each frame's properties (``timestamp`` is
    always the recording's). ``events`` become ``actions`` (over their frames), instantaneous
    ``events`` (onset frame) and ``involves`` relations to the objects; see ``docs/openlabel.md``.
    """
    path = Path(path)
    rec = recording
    event_list = list(events or [])
    if sensor is None:
        sid = rec.extras.get("sensor_id")
        values = (
            {v for v in np.asarray(sid, dtype=object).tolist() if isinstance(v, str) and v}
            if sid is not None
            else set()
        )
        sensor = values.pop() if len(values) == 1 else DEFAULT_SENSOR
    if not re.match(r"^[A-Za-z0-9_.\-]+$", sensor):
        raise InputError(f"not usable in a file name: {sensor!r}", field="sensor")

    # per-row python lists (the writer is not a hot path; one pass over the rows)
    track_ids = rec.track_names.astype(str).tolist()
    key_of = {t: _object_key(t) for t in track_ids}
    row_track = rec.track.tolist()
    cls_names = [CLASS_NAMES[c] for c in rec.cls.tolist()]
    x, y = rec.x.tolist(), rec.y.tolist()
    height = rec.height.tolist()
    z = np.where(np.isnan(rec.z), rec.height / 2.0, rec.z)
    if z_is_bottom:
        z = z - rec.height / 2.0
    zl = z.tolist()
    _, _, qz, qw = yaw_to_quaternion(np.nan_to_num(rec.yaw, nan=0.0))
    qzl, qwl = qz.tolist(), qw.tolist()
    length, width = rec.length.tolist(), rec.width.tolist()
    score = rec.score.tolist()
    vx, vy = rec.vx.tolist(), rec.vy.tolist()
    vz = rec.extras.get("vz")
    vzl = np.asarray(vz, dtype=np.float64).tolist() if vz is not None else None
    names = rec.extras.get(NAME_EXTRA)
    name_l = np.asarray(names, dtype=object).tolist() if names is not None else None
    attr_cols = _attribute_columns(rec)

    first_row = rec.track_offsets[:-1]
    name_of = {}
    cls_of = {}
    for i, t in enumerate(track_ids):
        r = int(first_row[i])
        given = name_l[r] if name_l is not None else None
        key = key_of[t]
        name_of[t] = given if isinstance(given, str) and given else f"{cls_names[r]}_{key[:8]}"
        cls_of[t] = cls_names[r]

    def object_entry(r: int) -> tuple[str, dict[str, Any]]:
        t = track_ids[row_track[r]]
        text: list[dict[str, Any]] = []
        num: list[dict[str, Any]] = []
        boolean: list[dict[str, Any]] = []
        vec: list[dict[str, Any]] = []
        for attr, kind, vals in attr_cols:
            v = vals[r]
            if v is None or (isinstance(v, float) and math.isnan(v)):
                continue
            if kind == "text":
                text.append({"name": attr, "val": v})
            elif kind == "num":
                num.append({"name": attr, "val": _num_json(v)})
            else:
                boolean.append({"name": attr, "val": bool(v)})
        if key_of[t] != t:
            text.append({"name": TRACK_ID_ATTR, "val": t})
        if not math.isnan(score[r]):
            num.append({"name": "score", "val": score[r]})
        if not (math.isnan(vx[r]) or math.isnan(vy[r])):
            vzr = vzl[r] if vzl is not None and not math.isnan(vzl[r]) else 0.0
            vec.append({"name": VELOCITY_ATTR, "val": [vx[r], vy[r], vzr]})
        attributes = {
            k: v for k, v in (("text", text), ("num", num), ("boolean", boolean), ("vec", vec)) if v
        }
        cuboid: dict[str, Any] = {
            "name": "shape3D",
            "val": [x[r], y[r], zl[r], 0.0, 0.0, qzl[r], qwl[r], length[r], width[r], height[r]],
        }
        if attributes:
            cuboid["attributes"] = attributes
        od = {"name": name_of[t], "type": cls_names[r], "cuboid": cuboid, "bbox": []}
        return key_of[t], {"object_data": od}

    # frame times (exact ns where the recording carries them)
    ns_col = rec.extras.get(TIMESTAMP_NS)
    frames_out = []
    for f, t, rows in rec.iter_frames():
        ns = int(np.asarray(ns_col)[rows].min()) if ns_col is not None else _ns_from_float(t)
        frames_out.append((f, t, ns, rows))
    tables = _event_tables(event_list, rec, key_of, cls_of, name_of) if event_list else None

    def frame_body(f: int, t: float, ns: int, rows: np.ndarray, *, with_ns: bool) -> dict[str, Any]:
        props: dict[str, Any] = {}
        if frame_properties is not None and f in frame_properties:
            props.update(frame_properties[f])
        props.pop(TIMESTAMP_NS, None)
        props["timestamp"] = t
        if with_ns:
            props[TIMESTAMP_NS] = ns
        objects = dict(object_entry(int(r)) for r in rows.tolist())
        body: dict[str, Any] = {"objects": objects, "frame_properties": props}
        if tables is not None:
            active = [u for u, (a, b) in tables.span.items() if a <= f <= b]
            onset = [u for u in active if tables.span[u][0] == f]
            if onset:
                body["events"] = {u: {} for u in onset}
            if active:
                body["actions"] = {u: {} for u in active}
                body["relations"] = {u: {} for u in active}
        return body

    cs_json = (
        {
            k: (v.to_dict() if isinstance(v, CoordinateSystem) else v)
            for k, v in coordinate_systems.items()
        }
        if coordinate_systems
        else None
    )

    def document(frames: dict[str, Any], active: Sequence[str] | None) -> bytes:
        ol: dict[str, Any] = {"metadata": {"schema_version": SCHEMA_VERSION}}
        if cs_json:
            ol["coordinate_systems"] = cs_json
        if streams:
            ol["streams"] = dict(streams)
        if tables is not None:
            uids = list(tables.span) if active is None else list(active)
            if uids:
                ol["events"] = {u: tables.events[u] for u in uids}
                ol["actions"] = {u: tables.actions[u] for u in uids}
                ol["relations"] = {u: tables.relations[u] for u in uids}
                involved = {o["uid"] for u in uids for o in tables.relations[u]["rdf_objects"]}
                ol["objects"] = {k: v for k, v in tables.objects.items() if k in involved}
        if active is None:
            nums = [int(k) for k in frames]
            ol["frame_intervals"] = [{"frame_start": min(nums), "frame_end": max(nums)}]
        ol["frames"] = frames
        return orjson.dumps({"openlabel": ol}, option=orjson.OPT_SERIALIZE_NUMPY)

    if rec.frame.min() < 0:
        raise InputError("OpenLABEL frame numbers must not be negative", field="frame")
    if not per_frame:
        frames = {str(f): frame_body(f, t, ns, rows, with_ns=True) for f, t, ns, rows in frames_out}
        payload = document(frames, None)
        with atomic_path(path) as tmp:
            tmp.write_bytes(payload)
        return path

    names_seen: dict[str, int] = {}
    files: list[tuple[str, bytes]] = []
    for f, t, ns, rows in frames_out:
        if ns < 0:
            raise InputError(
                f"frame {f}: negative time {t} s cannot be a <sec>_<nsec> file name",
                field="timestamp",
            )
        sec, nsec = divmod(ns, NS_PER_S)
        fname = f"{sec}_{nsec:09d}_{sensor}.json"
        if fname in names_seen:
            raise InputError(
                f"frames {names_seen[fname]} and {f} have the same time {t} s "
                "(one file per frame needs distinct times; write one multi-frame file)",
                field="timestamp",
            )
        names_seen[fname] = f
        active = [u for u, (a, b) in tables.span.items() if a <= f <= b] if tables else []
        body = frame_body(f, t, ns, rows, with_ns=False)
        files.append((fname, document({str(f): body}, active)))
    _write_folder(path, files)
    return path


def _write_folder(path: Path, files: Sequence[tuple[str, bytes]]) -> None:
    """Write all files into a temporary sibling folder, then swap it in for ``path``."""
    if path.exists() and not path.is_dir():
        raise InputError("exists and is not a folder", source=path, field="output")
    if path.is_dir():
        others = [p.name for p in path.iterdir() if p.suffix.lower() != ".json"]
        if others:
            raise InputError(
                f"output folder exists and holds other files (e.g. {others[0]!r}); not replaced",
                source=path,
                field="output",
            )
    with atomic_dir(path) as tmp:
        for name, payload in files:
            (tmp / name).write_bytes(payload)
