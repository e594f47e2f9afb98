"""Traffic jams kept current: the details of a jam while it lasts, and when the stream sends an
update of them.

A jam's details (:func:`jam_details`) are those of one (frame, carriageway) sample: the vehicles
counted on its driving lanes and their mean speed, how many of them are queued
(``vehicles_waiting``) and, where any are, the queue's length along the lane, its tail (the
dangerous end of the queue, where the next crash happens) and its head. Both drivers give a jam's
final event the details **current at its end**: the counts of the run's last true sample, the
queue of its last true sample with a vehicle waiting (a sample whose queue flickered empty keeps
the last queue seen), both taken from the detection on (before it, the detection's own).

Live, the stream sends an **update** of an open jam (a new version of the same event: same type,
tracks, start and detection, its ``end_time`` the sample's time, the details current, and
``details[UPDATE_KEY]`` set) when, at least ``update_min_s`` after the last one it sent (or the
raise), the number waiting changed by ``update_vehicles`` or more, the tail moved
``update_tail_m`` or more (or appeared or vanished), or ``update_every_s`` passed and any value
changed; each threshold 0 turns its trigger off (see :class:`~roadwatch.config.TrafficJamConfig`).
The final events never carry :data:`UPDATE_KEY`, so batch and stream still agree on them.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from roadwatch.config import TrafficJamConfig
from roadwatch.pipeline.events import detail_value
from roadwatch.rules.features import Features

KMH = 3.6  # km/h per m/s
#: ``details`` key marking a live update of an open event (a new version, not its end).
UPDATE_KEY = "update"
#: The details that describe a jam's queue (kept from the last sample with a vehicle waiting).
QUEUE_KEYS = ("vehicles_waiting", "queue_length_m", "tail_x", "tail_y", "head_x", "head_y")


def jam_details(
    feat: Features, members: np.ndarray, queued: np.ndarray, mean_speed: float, road: int
) -> dict[str, Any]:
    """Details of a jam at one sample: the vehicles counted on the carriageway (``members``,
    rows of one frame) and their mean speed (m/s); of those queued (``queued`` per row), how many
    wait and, where any do, the queue's length (m, along the lane from its tail to its head) and
    the positions (m) of its tail (the dangerous end of the queue) and head."""
    out: dict[str, Any] = {
        "vehicles": len(members),
        "mean_speed_kmh": detail_value(mean_speed * KMH),
        "road_index": int(road),
    }
    q = members[queued[members]]
    out["vehicles_waiting"] = len(q)
    if len(q):
        fr = feat.frames
        s = feat.s[q]
        tail, head = int(q[np.argmin(s)]), int(q[np.argmax(s)])
        out["queue_length_m"] = detail_value(feat.s[head] - feat.s[tail])
        out["tail_x"], out["tail_y"] = detail_value(fr.x[tail]), detail_value(fr.y[tail])
        out["head_x"], out["head_y"] = detail_value(fr.x[head]), detail_value(fr.y[head])
    return out


def current(previous: dict[str, Any], now: dict[str, Any]) -> dict[str, Any]:
    """A jam's details after a sample's (``now``): its counts, and its queue where a vehicle
    waits, else the queue of ``previous``."""
    if now["vehicles_waiting"] > 0:
        return now
    out = {k: v for k, v in now.items() if k not in QUEUE_KEYS}
    out.update({k: previous[k] for k in QUEUE_KEYS if k in previous})
    return out


def _tail(d: dict[str, Any]) -> tuple[float, float] | None:
    x, y = d.get("tail_x"), d.get("tail_y")
    return None if x is None or y is None else (float(x), float(y))


def update_due(
    cfg: TrafficJamConfig, since_s: float, sent: dict[str, Any], now: dict[str, Any]
) -> bool:
    """Whether the stream sends an update of a jam whose last sent details are ``sent``,
    ``since_s`` s ago, now that they are ``now`` (see the module docstring)."""
    if since_s < cfg.update_min_s or now == sent:
        return False
    dn = abs(int(now.get("vehicles_waiting", 0)) - int(sent.get("vehicles_waiting", 0)))
    if cfg.update_vehicles > 0 and dn >= cfg.update_vehicles:
        return True
    a, b = _tail(sent), _tail(now)
    if cfg.update_tail_m > 0:
        if (a is None) != (b is None):
            return True
        if a is not None and b is not None and math.dist(a, b) >= cfg.update_tail_m:
            return True
    return cfg.update_every_s > 0 and since_s >= cfg.update_every_s
