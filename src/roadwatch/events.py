"""Event records of the contract (detector output and ground truth share the schema)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

from roadwatch.errors import InputError

#: Event types of the contract; new types may be added.
EVENT_TYPES: tuple[str, ...] = (
    "accident",
    "standing_vehicle",
    "standing_shoulder",
    "breakdown",
    "traffic_jam",
    "speeding",
    "wrong_way",
    "near_miss",
    "pedestrian_on_road",
)
STATUSES: tuple[str, ...] = ("confirmed", "candidate", "withdrawn")


@dataclass(frozen=True, kw_only=True)
class Event:
    """One event. Times in s on the recording's clock, ``x, y`` in m in the map frame.

    ``detected_time`` is when a frame-by-frame detector first stood by the event;
    ``candidate_time`` when it was first raised, if earlier. ``status`` is ``confirmed``,
    ``candidate`` (unconfirmed when the input ended) or ``withdrawn`` (dismissed; kept for audit).
    """

    type: str
    track_ids: tuple[str, ...]
    start_time: float
    end_time: float
    x: float
    y: float
    detected_time: float | None = None
    status: str = "confirmed"
    candidate_time: float | None = None
    lane_id: str | None = None
    confidence: float | None = None
    sources: tuple[str, ...] = ()
    details: dict[str, Any] = field(default_factory=dict, hash=False, compare=False)

    @property
    def counts(self) -> bool:
        """False for withdrawn events, which scorers ignore."""
        return self.status != "withdrawn"

    def with_(self, **changes: Any) -> Event:
        return replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """The contract's JSON object: required keys always, optional keys only when set."""
        out: dict[str, Any] = {
            "type": self.type,
            "track_ids": list(self.track_ids),
            "start_time": self.start_time,
            "end_time": self.end_time,
            "x": self.x,
            "y": self.y,
        }
        if self.detected_time is not None:
            out["detected_time"] = self.detected_time
        out["status"] = self.status
        for key in ("candidate_time", "lane_id", "confidence"):
            value = getattr(self, key)
            if value is not None:
                out[key] = value
        if self.sources:
            out["sources"] = list(self.sources)
        if self.details:
            out["details"] = self.details
        return out

    @classmethod
    def from_dict(cls, obj: Any, *, source: str = "<memory>", row: int | None = None) -> Event:
        """Parse and validate one JSON object; errors name the key and the line (``row``)."""

        def fail(key: str | None, msg: str) -> InputError:
            return InputError(msg, source=source, field=key, row=row)

        if not isinstance(obj, dict):
            raise fail(None, f"expected a JSON object, got {type(obj).__name__}")
        for key in ("type", "track_ids", "start_time", "end_time", "x", "y"):
            if key not in obj:
                raise fail(key, "missing required key")
        if not isinstance(obj["type"], str) or not obj["type"]:
            raise fail("type", f"expected a non-empty string, got {obj['type']!r}")
        tids = obj["track_ids"]
        if not isinstance(tids, list):
            raise fail("track_ids", f"expected a list, got {tids!r}")

        def num(key: str) -> float:
            v = obj.get(key)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise fail(key, f"expected a finite number, got {v!r}")
            return float(v)

        def opt_num(key: str) -> float | None:
            return None if obj.get(key) is None else num(key)

        status = obj.get("status", "confirmed")
        if status not in STATUSES:
            raise fail("status", f"unknown status {status!r} (expected {', '.join(STATUSES)})")
        start, end = num("start_time"), num("end_time")
        if end < start:
            raise fail("end_time", f"end_time {end} is before start_time {start}")
        conf = opt_num("confidence")
        if conf is not None and not 0.0 <= conf <= 1.0:
            raise fail("confidence", f"must be within 0..1, got {conf}")
        sources = obj.get("sources") or []
        details = obj.get("details") or {}
        if not isinstance(details, dict):
            raise fail("details", "expected a JSON object")
        lane = obj.get("lane_id")
        return cls(
            type=obj["type"],
            track_ids=tuple(str(t) for t in tids),
            start_time=start,
            end_time=end,
            x=num("x"),
            y=num("y"),
            detected_time=opt_num("detected_time"),
            status=status,
            candidate_time=opt_num("candidate_time"),
            lane_id=None if lane is None else str(lane),
            confidence=conf,
            sources=tuple(str(s) for s in sources),
            details=details,
        )
