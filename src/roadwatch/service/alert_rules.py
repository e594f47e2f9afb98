"""Alert rules an operator controls, per site: which event types alert (per sink), a cooldown
per type and place, suppression windows and ignore zones.

A site's rules come from its TOML (``[sites.ID.alerts]``) and from the API
(``PUT /api/v1/sites/{id}/alert-rules``, every change kept in the store's history); they apply
from the next commit, without a restart. The rules only decide which sinks an event *version*
goes to: every version is still stored, and it carries ``alert`` — ``{"sent": true}`` or
``{"sent": false, "reason": "...", "held": true}`` (the rules held it back: the reason says
which) or ``{"sent": false, "reason": "no sink takes it"}`` (allowed, but the site has no sink
for it) — so an operator sees what was held back and why.

The document (TOML or JSON)::

    types = ["accident", "breakdown", "wrong_way"]  # types that alert (default: all)
    cooldown_s = 300          # a new incident of a type within cooldown_m of one that alerted
    cooldown_m = 200          # ... less than cooldown_s ago (wall clock) does not alert
    [sinks]                   # per sink, the types that alert there (default: types)
    mqtt = ["accident", "wrong_way"]
    [[suppress]]              # a suppression window: until (ISO 8601), optional type and lane
    type = "standing_vehicle"
    lane = "2"
    until = "2026-12-21T16:00:00Z"
    reason = "roadworks on lane 2"
    [[ignore]]                # an ignore zone: a polygon in the lane map's frame (m)
    polygon = [[100, 0], [200, 0], [200, 20], [100, 20]]
    types = ["standing_vehicle"]  # optional: all types
    [lanes.2]                 # per-lane thresholds (lane ids of the site's map)
    speed_limit_kmh = 100     # speeding on lane 2 alerts only above 100 km/h
    standing_min_s = 60       # a stop on lane 2 alerts once the vehicle has stood 60 s

Decisions per incident (a cooldown, an ignore zone, a type that does not alert) hold for all its
versions; a suppression window holds the versions written while it lasts; a lane's thresholds
hold each version that does not reach them: a speeding event whose ``details.speed_kmh`` is at
most the lane's limit, a stop (standing vehicle, on the shoulder, breakdown) that has stood less
than ``standing_min_s`` (its ``end_time - start_time``, data clock). While a stop is held by its
lane's standing time, the site writes a version of it (its end time the frame's) at the first
frame at which it has stood that long, and that version alerts.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from datetime import datetime
from typing import Any

from roadwatch.errors import InputError
from roadwatch.events import EVENT_TYPES

#: Incidents whose decision an :class:`AlertGate` remembers at most.
HELD_KEPT = 20_000
#: Keys of a rules document.
RULE_KEYS = ("types", "sinks", "cooldown_s", "cooldown_m", "suppress", "ignore", "lanes")
#: Keys of a lane's thresholds.
LANE_KEYS = ("speed_limit_kmh", "standing_min_s")
#: The event types a lane's ``standing_min_s`` holds.
STOP_TYPES = ("standing_vehicle", "standing_shoulder", "breakdown")


@dataclass(frozen=True, kw_only=True)
class Suppression:
    """No alert for ``type`` (None: any) on ``lane`` (None: any) until ``until`` (Unix s)."""

    until: float
    type: str | None = None
    lane: str | None = None
    reason: str = "suppressed"

    def holds(self, event: dict[str, Any], now: float) -> bool:
        return (
            now < self.until
            and self.type in (None, event.get("type"))
            and self.lane in (None, event.get("lane_id"))
        )


@dataclass(frozen=True)
class IgnoreZone:
    """No alert for events of ``types`` (empty: any) whose place lies inside ``polygon``
    (vertices in the lane map's frame, m)."""

    polygon: tuple[tuple[float, float], ...]
    types: frozenset[str] = frozenset()

    def holds(self, event: dict[str, Any]) -> bool:
        if self.types and event.get("type") not in self.types:
            return False
        x, y = event.get("x"), event.get("y")
        if not isinstance(x, int | float) or not isinstance(y, int | float):
            return False
        return _inside(float(x), float(y), self.polygon)


def _inside(x: float, y: float, poly: Sequence[tuple[float, float]]) -> bool:
    """Point in polygon (even-odd rule)."""
    inside = False
    n = len(poly)
    for k in range(n):
        (x1, y1), (x2, y2) = poly[k], poly[(k + 1) % n]
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            inside = not inside
    return inside


@dataclass(frozen=True, kw_only=True)
class LaneThresholds:
    """A lane's alert thresholds (None: none): ``speed_limit_kmh`` (km/h) for speeding,
    ``standing_min_s`` (s) for stops."""

    speed_limit_kmh: float | None = None
    standing_min_s: float | None = None

    def hold(self, event: dict[str, Any]) -> str | None:
        """Why this version of ``event`` does not reach the lane's thresholds, or None."""
        lane = event.get("lane_id")
        typ = event.get("type")
        if typ == "speeding" and self.speed_limit_kmh is not None:
            v = (event.get("details") or {}).get("speed_kmh")
            if not isinstance(v, int | float) or v <= self.speed_limit_kmh:
                return f"lane {lane}: {v} km/h is within its alert limit {self.speed_limit_kmh:g}"
        if typ in STOP_TYPES and self.standing_min_s is not None:
            stood = _f(event, "end_time") - _f(event, "start_time")
            if not stood >= self.standing_min_s:
                return f"lane {lane}: stood {stood:.1f} s of the {self.standing_min_s:g} s it needs"
        return None


@dataclass(frozen=True)
class AlertRules:
    """A site's alert rules (module docstring); the default alerts everything everywhere."""

    types: frozenset[str] | None = None
    sinks: dict[str, frozenset[str]] = field(default_factory=dict)
    cooldown_s: float = 0.0
    cooldown_m: float = 0.0
    suppress: tuple[Suppression, ...] = ()
    ignore: tuple[IgnoreZone, ...] = ()
    lanes: dict[str, LaneThresholds] = field(default_factory=dict)

    def incident_hold(self, event: dict[str, Any]) -> str | None:
        """Why an incident never alerts (its type or an ignore zone), or None."""
        if self.types is not None and event.get("type") not in self.types:
            return f"type {event.get('type')} does not alert at this site"
        for zone in self.ignore:
            if zone.holds(event):
                return "in an ignore zone"
        return None

    def version_hold(self, event: dict[str, Any], now: float) -> str | None:
        """Why this version does not alert now (a suppression window, its lane's
        thresholds), or None."""
        for sup in self.suppress:
            if sup.holds(event, now):
                return sup.reason
        return self.lane_hold(event)

    def lane_hold(self, event: dict[str, Any]) -> str | None:
        """Why this version does not reach its lane's thresholds, or None."""
        lane = self.lanes.get(str(event.get("lane_id")))
        return None if lane is None else lane.hold(event)

    def standing_due(self, event: dict[str, Any]) -> float | None:
        """Where a stop is held by its lane's standing time: the data time (s) at which it has
        stood that long, else None."""
        lane = self.lanes.get(str(event.get("lane_id")))
        if lane is None or lane.standing_min_s is None or event.get("type") not in STOP_TYPES:
            return None
        return _f(event, "start_time") + lane.standing_min_s

    def sinks_for(self, event: dict[str, Any], sinks: Sequence[str]) -> list[str]:
        """The sinks that take this event's type."""
        typ = event.get("type")
        return [s for s in sinks if s not in self.sinks or typ in self.sinks[s]]


def _types(value: Any, where: str) -> frozenset[str]:
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise InputError("expected a list of event types", field=where)
    unknown = sorted(set(value) - set(EVENT_TYPES))
    if unknown:
        raise InputError(
            f"unknown event type {unknown[0]!r} (known: {', '.join(EVENT_TYPES)})", field=where
        )
    return frozenset(value)


def _number(doc: dict[str, Any], key: str, where: str = "alerts") -> float:
    v = doc.get(key, 0.0)
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v < 0:
        raise InputError(f"expected a number >= 0, got {v!r}", field=f"{where}.{key}")
    return float(v)


def _lanes(doc: dict[str, Any]) -> dict[str, LaneThresholds]:
    lanes_doc = doc.get("lanes", {})
    if not isinstance(lanes_doc, dict) or not all(isinstance(v, dict) for v in lanes_doc.values()):
        raise InputError(
            "expected a table of lanes, each a table of thresholds", field="alerts.lanes"
        )
    out = {}
    for lane, t in lanes_doc.items():
        where = f"alerts.lanes.{lane}"
        _only(t, LANE_KEYS, where)
        out[str(lane)] = LaneThresholds(**{k: _number(t, k, where) for k in LANE_KEYS if k in t})
    return out


def _when(text: Any, where: str) -> float:
    if not isinstance(text, str):
        raise InputError("expected an ISO 8601 time (e.g. 2026-12-21T16:00:00Z)", field=where)
    try:
        t = datetime.fromisoformat(text.replace("Z", "+00:00"))
    except ValueError:
        raise InputError(f"not an ISO 8601 time: {text!r}", field=where) from None
    if t.tzinfo is None:
        raise InputError(f"give a time zone (Z or +01:00): {text!r}", field=where)
    return t.timestamp()


def parse_rules(doc: Any) -> AlertRules:
    """Rules from a TOML table or JSON object (module docstring); bad ones are
    :class:`InputError` naming the key."""
    if not isinstance(doc, dict):
        raise InputError("expected an object of alert rules", field="alerts")
    unknown = sorted(set(doc) - set(RULE_KEYS))
    if unknown:
        raise InputError(
            f"unknown key (known: {', '.join(RULE_KEYS)})", field=f"alerts.{unknown[0]}"
        )
    types = _types(doc["types"], "alerts.types") if "types" in doc else None
    sinks_doc = doc.get("sinks", {})
    if not isinstance(sinks_doc, dict):
        raise InputError("expected a table sink = [types]", field="alerts.sinks")
    sinks = {str(k): _types(v, f"alerts.sinks.{k}") for k, v in sinks_doc.items()}
    sups = []
    for k, s in enumerate(_list(doc, "suppress")):
        where = f"alerts.suppress[{k}]"
        _only(s, ("until", "type", "lane", "reason"), where)
        typ = s.get("type")
        if typ is not None and typ not in EVENT_TYPES:
            raise InputError(f"unknown event type {typ!r}", field=f"{where}.type")
        sups.append(
            Suppression(
                until=_when(s.get("until"), f"{where}.until"),
                type=typ,
                lane=None if s.get("lane") is None else str(s["lane"]),
                reason=str(s.get("reason") or "suppressed by the operator"),
            )
        )
    zones = []
    for k, z in enumerate(_list(doc, "ignore")):
        where = f"alerts.ignore[{k}]"
        _only(z, ("polygon", "types"), where)
        poly = z.get("polygon") or ()
        try:
            pts = tuple((float(p[0]), float(p[1])) for p in poly)
        except (TypeError, ValueError, IndexError):
            pts = ()
        if len(pts) < 3 or not all(math.isfinite(c) for p in pts for c in p):
            raise InputError("expected at least 3 [x, y] vertices (m)", field=f"{where}.polygon")
        zones.append(
            IgnoreZone(pts, _types(z["types"], f"{where}.types") if "types" in z else frozenset())
        )
    return AlertRules(
        types=types,
        sinks=sinks,
        cooldown_s=_number(doc, "cooldown_s"),
        cooldown_m=_number(doc, "cooldown_m"),
        suppress=tuple(sups),
        ignore=tuple(zones),
        lanes=_lanes(doc),
    )


def _list(doc: dict[str, Any], key: str) -> list[dict[str, Any]]:
    value = doc.get(key, [])
    if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
        raise InputError("expected a list of tables", field=f"alerts.{key}")
    return value


def _only(doc: dict[str, Any], keys: tuple[str, ...], where: str) -> None:
    extra = sorted(set(doc) - set(keys))
    if extra:
        raise InputError(f"unknown key (known: {', '.join(keys)})", field=f"{where}.{extra[0]}")


class AlertGate:
    """The rules of one site applied to its changes: remembers which incidents are held for
    good and when each type last alerted where (for the cooldown)."""

    def __init__(self, rules: AlertRules) -> None:
        self.rules = rules
        self._held: dict[str, str | None] = {}
        self._alerted: list[tuple[str, float, float, float]] = []  # type, x, y, wall time
        #: open stops held by their lane's standing time: incident id -> the data time (s) at
        #: which they have stood long enough (the site then writes a version of them)
        self.due: dict[str, float] = {}

    def route(
        self, incident_id: str, event: dict[str, Any], sinks: Sequence[str], now: float
    ) -> tuple[list[str], dict[str, Any]]:
        """The sinks this version goes to and the mark it carries (``event["alert"]``)."""
        r = self.rules
        if incident_id not in self._held:
            if len(self._held) >= HELD_KEPT:  # the oldest incidents' decisions go first
                for old in list(self._held)[: HELD_KEPT // 2]:
                    del self._held[old]
            self._held[incident_id] = r.incident_hold(event) or self._cooldown(event, now)
        why = self._held[incident_id] or r.version_hold(event, now)
        due = r.standing_due(event) if event.get("active") else None
        if due is not None and why is not None and why == r.lane_hold(event):
            self.due[incident_id] = due  # held only by the stop's standing time so far
        else:
            self.due.pop(incident_id, None)
        if why is not None:
            return [], {"sent": False, "reason": why, "held": True}
        out = r.sinks_for(event, sinks)
        if out and r.cooldown_s > 0:
            self._alerted = [a for a in self._alerted if now - a[3] < r.cooldown_s]
            self._alerted.append((str(event.get("type")), _f(event, "x"), _f(event, "y"), now))
        return out, {"sent": bool(out)} if out else {"sent": False, "reason": "no sink takes it"}

    def _cooldown(self, event: dict[str, Any], now: float) -> str | None:
        r = self.rules
        if r.cooldown_s <= 0:
            return None
        self._alerted = [a for a in self._alerted if now - a[3] < r.cooldown_s]
        x, y, typ = _f(event, "x"), _f(event, "y"), event.get("type")
        for t, ax, ay, _ in self._alerted:
            if t == typ and math.hypot(x - ax, y - ay) <= r.cooldown_m:
                return f"cooldown: a {typ} alerted within {r.cooldown_m:g} m in the last {r.cooldown_s:g} s"
        return None


def _f(event: dict[str, Any], key: str) -> float:
    v = event.get(key)
    return float(v) if isinstance(v, int | float) else math.nan
