"""Write a recording (and events) as OpenLABEL: one file per frame or one multi-frame file."""

from __future__ import annotations

import math
import re
import uuid as uuidlib
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import orjson

from roadwatch.classes import CLASS_NAMES
from roadwatch.errors import InputError
from roadwatch.events import Event
from roadwatch.io.atomic import atomic_dir, atomic_path
from roadwatch.io.openlabel.events import event_tables
from roadwatch.io.openlabel.records import CoordinateSystem
from roadwatch.io.openlabel.schema import (
    ATTR_PREFIX,
    DEFAULT_SENSOR,
    NAME_EXTRA,
    NS_PER_S,
    SCHEMA_VERSION,
    TIMESTAMP_NS,
    TRACK_ID_ATTR,
    TRACK_NAMESPACE,
    UID_RE,
    UUID_RE,
    VELOCITY_ATTR,
    ns_from_float,
    yaw_to_quaternion,
)
from roadwatch.recording import Recording


def _object_key(track_id: str) -> str:
    """The OpenLABEL uid of a track: itself if a UUID or an integer, else a deterministic UUID."""
    if UUID_RE.match(track_id) or UID_RE.match(track_id):
        return track_id
    return str(uuidlib.uuid5(TRACK_NAMESPACE, track_id))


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
        ns = int(np.asarray(ns_col)[rows].min()) if ns_col is not None else ns_from_float(t)
        frames_out.append((f, t, ns, rows))
    tables = event_tables(event_list, rec, key_of, cls_of, name_of) if event_list else None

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
