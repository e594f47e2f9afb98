"""Events in OpenLABEL: read from ``actions``/``events`` and built into them for writing."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import orjson

from roadwatch.errors import InputError
from roadwatch.events import Event
from roadwatch.io.openlabel.objects import data_items
from roadwatch.io.openlabel.records import FrameIn
from roadwatch.io.openlabel.schema import FRAME_TIME_TOL_S, is_number, key_order
from roadwatch.recording import Recording


def parse_events(
    raw: Mapping[str, tuple[Path, dict[str, Any]]],
    numbers: Sequence[int],
    frames_in: Sequence[FrameIn],
    warnings: list[str],
) -> list[Event]:
    """Contract events back from ``actions`` written by :func:`write_openlabel`.

    An action without ``start_time`` / ``end_time`` in its ``action_data`` is taken over the
    times of the frames its ``frame_intervals`` cover. Actions that do not fit are skipped with a
    warning.
    """
    times = {n: f.ts for n, f in zip(numbers, frames_in, strict=True)}
    events = []
    for uid, (file, action) in sorted(raw.items(), key=lambda kv: key_order(kv[0])):
        data = action.get("action_data")
        num, text, vec = (data_items(data, k) for k in ("num", "text", "vec"))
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
            if not (is_number(obj["x"]) and is_number(obj["y"])):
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


def event_tables(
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
