"""The objects of OpenLABEL frames: cuboids and attributes into columns, 2D boxes."""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from roadwatch.classes import CLASS_CODE, normalize_class
from roadwatch.errors import InputError
from roadwatch.io.openlabel.records import Boxes2D, FrameIn
from roadwatch.io.openlabel.schema import (
    ATTR_PREFIX,
    BBOX_LEN,
    CUBOID_LEN,
    FILE_TIME_RE,
    NAME_EXTRA,
    PLACEHOLDER_CUBOID,
    TIMESTAMP_NS,
    TRACK_ID_ATTR,
    VELOCITY_ATTR,
    frame_label,
    is_number,
    quaternion_to_yaw,
)
from roadwatch.recording import CONTRACT_COLUMNS, Recording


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
                f"{frame_label(key)}, object {uid}: {err.reason}", source=file, field=err.field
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
            elif kind == "num" and is_number(val):
                cols.add_attr(name, "num", row, float(val))
            elif kind == "boolean" and isinstance(val, bool):
                cols.add_attr(name, "boolean", row, val)
            elif (
                kind == "vec"
                and name == VELOCITY_ATTR
                and isinstance(val, list)
                and len(val) in (2, 3)
                and all(is_number(v) for v in val)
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
            f"{frame_label(key)}, object {uid}: expected {{'name': ..., 'val': [...]}}",
            source=file,
            field="object_data.cuboid",
        )
    val = cuboid["val"]
    if not isinstance(val, list) or len(val) != CUBOID_LEN:
        got = len(val) if isinstance(val, list) else type(val).__name__
        raise InputError(
            f"{frame_label(key)}, object {uid}: expected {CUBOID_LEN} numbers [x, y, z, qx, qy, "
            f"qz, qw, length, width, height], got {got}",
            source=file,
            field="object_data.cuboid.val",
        )
    if not all(type(v) in _NUMERIC for v in val):  # bool is not a number here
        bad = next(i for i, v in enumerate(val) if type(v) not in _NUMERIC)
        raise InputError(
            f"{frame_label(key)}, object {uid}: value {bad} is not a finite number: {val[bad]!r}",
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
                f"{frame_label(key)}, object {uid}: {what}, got {cub[r].tolist()}",
                source=file,
                field="object_data.cuboid.val",
            )


def parse_objects(
    frames_in: Sequence[FrameIn], numbers: Sequence[int], *, z_is_bottom: bool
) -> _Columns:
    cols = _Columns()
    cols.z_is_bottom = z_is_bottom
    class_of: dict[str, str] = {}
    for number, fr in zip(numbers, frames_in, strict=True):
        objects = fr.body.get("objects") or {}
        if not isinstance(objects, dict):
            raise InputError(
                f"{frame_label(fr.key)}: expected a JSON object keyed by object UUID",
                source=fr.file,
                field="objects",
            )
        m = FILE_TIME_RE.match(fr.file.stem)
        file_sensor = m.group(3) if m and m.group(3) else ""
        for uid, obj in objects.items():
            od = obj.get("object_data", {}) if isinstance(obj, dict) else None
            if not isinstance(od, dict):
                raise InputError(
                    f"{frame_label(fr.key)}, object {uid}: expected a JSON object",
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
                        f"{frame_label(fr.key)}, object {uid}: missing class",
                        source=fr.file,
                        field="object_data.type",
                    )
                try:
                    cls_name = class_of[raw_type] = normalize_class(raw_type)
                except ValueError as err:
                    raise InputError(
                        f"{frame_label(fr.key)}, object {uid}: {err}",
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
    fr: FrameIn,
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
            f"{frame_label(fr.key)}, object {track}: expected a list of boxes",
            source=fr.file,
            field="object_data.bbox",
        )
    for box in bboxes:
        val = box.get("val") if isinstance(box, dict) else None
        if not (isinstance(val, list) and len(val) == BBOX_LEN and all(map(is_number, val))):
            raise InputError(
                f"{frame_label(fr.key)}, object {track}: expected {BBOX_LEN} numbers "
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


def data_items(data: Any, kind: str) -> dict[str, Any]:
    group = data.get(kind) if isinstance(data, dict) else None
    out: dict[str, Any] = {}
    for entry in group if isinstance(group, list) else []:
        if isinstance(entry, dict) and isinstance(entry.get("name"), str) and "val" in entry:
            out.setdefault(entry["name"], entry["val"])
    return out
