"""The live view of a site's latest frame (``GET /api/v1/sites/{site}/live``): each object with
its lane (contract section 2 rule) and speed (m/s: from ``vx, vy`` when given, else from the
previous frame's position of the same track, else null)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from roadwatch.road.lanes import LaneMap


def live_frame(
    site: str, lanes: LaneMap, frame: dict[str, Any], prev: dict[str, Any] | None
) -> dict[str, Any]:
    """``{"site", "timestamp", "objects": [{track_id, x, y, yaw, length, width, speed, class,
    lane_id}]}`` of ``frame`` (a logged frame body); ``prev``: the frame sent before it."""
    objs = frame["objects"]
    x = np.array([o["x"] for o in objs], dtype=np.float64)
    y = np.array([o["y"] for o in objs], dtype=np.float64)
    loc = lanes.locate(x, y)
    before: dict[str, tuple[float, float]] = {}
    dt_s = math.nan
    if prev is not None:
        before = {o["track_id"]: (o["x"], o["y"]) for o in prev["objects"]}
        dt_s = frame["timestamp"] - prev["timestamp"]
    out = []
    for k, o in enumerate(objs):
        speed = None
        if "vx" in o and "vy" in o:
            speed = math.hypot(o["vx"], o["vy"])
        elif o["track_id"] in before and dt_s > 0:
            px, py = before[o["track_id"]]
            speed = math.hypot(o["x"] - px, o["y"] - py) / dt_s
        lane = int(loc.lane[k])
        out.append(
            {
                "track_id": o["track_id"],
                "x": o["x"],
                "y": o["y"],
                "yaw": o.get("yaw"),
                "length": o.get("length"),
                "width": o.get("width"),
                "speed": speed,
                "class": o.get("class", "CAR"),
                "lane_id": lanes.lane_ids[lane] if lane >= 0 else None,
            }
        )
    return {"site": site, "timestamp": frame["timestamp"], "objects": out}
