"""Coordinate systems and cameras of an OpenLABEL file: poses, intrinsics, camera building."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from roadwatch.errors import InputError
from roadwatch.io.openlabel.records import CoordinateSystem
from roadwatch.io.openlabel.schema import is_number
from roadwatch.vision.camera import Camera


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
    if len(flat) != shape[0] * shape[1] or not all(is_number(v) for v in flat):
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
        if not all(is_number(v) for v in (*q, *t)):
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


def parse_coordinate_systems(path: Path, raw: Any) -> dict[str, CoordinateSystem]:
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


def build_cameras(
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
        if not (is_number(w) and is_number(h) and w > 0 and h > 0):
            raise InputError(
                f"expected positive width_px and height_px, got {w!r}, {h!r}",
                source=path,
                field=where,
            )
        dist_raw = intr.get("distortion_coeffs_1xN") or []
        dist = (
            np.asarray(dist_raw, dtype=np.float64)
            if isinstance(dist_raw, list) and all(is_number(v) for v in dist_raw)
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
