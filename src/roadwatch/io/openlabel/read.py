"""Read OpenLABEL: one file with one or many frames, or a folder of per-frame files."""

from __future__ import annotations

import itertools
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from roadwatch.errors import InputError
from roadwatch.io.jsonfile import load_json
from roadwatch.io.openlabel.calibration import build_cameras, parse_coordinate_systems
from roadwatch.io.openlabel.events import parse_events
from roadwatch.io.openlabel.objects import parse_objects
from roadwatch.io.openlabel.records import CoordinateSystem, FrameIn, OpenLabelData
from roadwatch.io.openlabel.schema import (
    FILE_TIME_RE,
    NS_PER_S,
    TIMESTAMP_NS,
    UID_RE,
    frame_label,
    is_number,
    key_order,
    ns_from_decimal_text,
    ns_from_float,
    seconds_from_ns,
)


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
                f"{frame_label(key)}: expected a JSON object", source=path, field="frames"
            )
    return ol


def _frame_time(
    path: Path, key: str, body: dict[str, Any], name_ns: int | None
) -> tuple[int | None, float | None]:
    """(exact ns or None, float s or None) of a frame: file name, then ``frame_properties``."""
    if name_ns is not None:
        return name_ns, seconds_from_ns(name_ns)
    fp = body.get("frame_properties")
    if fp is None:
        return None, None
    if not isinstance(fp, dict):
        raise InputError(
            f"{frame_label(key)}: expected a JSON object", source=path, field="frame_properties"
        )
    ns_val = fp.get(TIMESTAMP_NS)
    if isinstance(ns_val, int) and not isinstance(ns_val, bool):
        return ns_val, seconds_from_ns(ns_val)
    ts = fp.get("timestamp")
    if ts is None:
        return None, None
    if isinstance(ts, str):
        ns = ns_from_decimal_text(ts)
        if ns is None:
            raise InputError(
                f"{frame_label(key)}: not a number: {ts!r}",
                source=path,
                field="frame_properties.timestamp",
            )
        return ns, seconds_from_ns(ns)
    if not is_number(ts):
        raise InputError(
            f"{frame_label(key)}: expected a finite number, got {ts!r}",
            source=path,
            field="frame_properties.timestamp",
        )
    return ns_from_float(float(ts)), float(ts)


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

    frames_in: list[FrameIn] = []
    coordinate_systems: dict[str, CoordinateSystem] = {}
    streams: dict[str, Any] = {}
    metadata: dict[str, Any] = {}
    events_raw: dict[str, tuple[Path, dict[str, Any]]] = {}
    sensors: Counter[str] = Counter()
    for file in files:
        ol = _load(file)
        if not metadata and isinstance(ol.get("metadata"), dict):
            metadata = dict(ol["metadata"])
        coordinate_systems.update(parse_coordinate_systems(file, ol.get("coordinate_systems")))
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
            frames_in.append(FrameIn(file, str(key), body, ns, ts, top_objects))

    source = str(path)
    missing = [f for f in frames_in if f.ns is None]
    if missing and frame_rate_hz is None:
        f = missing[0]
        raise InputError(
            f"{frame_label(f.key)}: no frame time (the file name has no <sec>_<nsec> and "
            "frame_properties.timestamp is missing); pass frame_rate_hz (CLI: --frame-rate) "
            "to time frames by index",
            source=f.file,
            field="frame_properties.timestamp",
        )
    if missing:
        if not (isinstance(frame_rate_hz, int | float) and frame_rate_hz > 0):
            raise InputError(f"must be positive, got {frame_rate_hz!r}", field="frame_rate_hz")
        frames_in.sort(key=lambda f: (str(f.file), key_order(f.key)))
        for i, f in enumerate(frames_in):
            f.ts = i / float(frame_rate_hz)
            f.ns = ns_from_float(f.ts)
    else:
        frames_in.sort(key=lambda f: (f.ns, str(f.file), key_order(f.key)))

    keys = [f.key for f in frames_in]
    numbers: list[int]
    if all(UID_RE.match(k) and int(k) >= 0 for k in keys):
        ints = [int(k) for k in keys]
        numbers = ints if all(b > a for a, b in itertools.pairwise(ints)) else []
    else:
        numbers = []
    if not numbers:
        numbers = list(range(len(frames_in)))

    sensor = sensors.most_common(1)[0][0] if sensors else None
    parsed = parse_objects(frames_in, numbers, z_is_bottom=z_is_bottom)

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
    cameras = build_cameras(path, streams, coordinate_systems, lf, warnings)
    events = parse_events(events_raw, numbers, frames_in, warnings)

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
