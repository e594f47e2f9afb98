"""Why a vehicle stands, and what a queue waits for: the cause of each ``standing_vehicle`` and
``traffic_jam`` event, from the other events of the same detection run.

A standing vehicle that is one of an accident's vehicles (a shared track id, the accident not
withdrawn) stands because of that ``accident``; one whose stop became a breakdown (a
``breakdown`` event of a shared track whose time overlaps it) is a ``breakdown``; any other is
``unknown`` (it has stood ``standing.min_s``, nothing ahead explains it, and it has not yet stood
long enough to be a breakdown, or it moved on before). :func:`link_causes` writes
``details["cause"]`` and, for a known cause, ``details["cause_event"]`` = the linked event's
``type``, ``start_time`` and ``track_ids`` (the key that identifies an event in the output).

A jam with a queue (``details["head_x"]``, ``head_y``: its head at detection) is linked the same
way to the accident or breakdown nearest to that head, within ``radius_m``, whose time overlaps
the jam's (``cause`` ``unknown`` where none is).

Both drivers apply it to their final events, so batch and stream agree; the stream's live
updates raise a standing vehicle before its cause may be known and carry no cause.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Any

from roadwatch.events import Event

#: The causes of a standing vehicle, in order of precedence.
CAUSES = ("accident", "breakdown", "unknown")


def event_key(ev: Event) -> dict[str, Any]:
    """The reference to an event written into another's details."""
    return {"type": ev.type, "start_time": ev.start_time, "track_ids": list(ev.track_ids)}


def _overlaps(a: Event, b: Event) -> bool:
    return a.start_time <= b.end_time and b.start_time <= a.end_time


def _jam_cause(jam: Event, incidents: Sequence[Event], radius_m: float) -> Event | None:
    hx, hy = jam.details.get("head_x"), jam.details.get("head_y")
    if hx is None or hy is None:
        return None
    near = [
        ((c.x - hx) ** 2 + (c.y - hy) ** 2, c.start_time, c.track_ids, k)
        for k, c in enumerate(incidents)
        if _overlaps(c, jam) and (c.x - hx) ** 2 + (c.y - hy) ** 2 <= radius_m * radius_m
    ]
    return incidents[min(near)[3]] if near else None


def link_causes(events: Sequence[Event], radius_m: float) -> list[Event]:
    """``events`` with the cause written into each ``standing_vehicle`` and ``traffic_jam``
    (order kept; ``radius_m``: how far from a queue's head its cause may be)."""
    by_track: dict[tuple[str, str], list[Event]] = {}
    for ev in events:
        if ev.type in ("accident", "breakdown") and ev.status != "withdrawn":
            for tr in ev.track_ids:
                by_track.setdefault((ev.type, tr), []).append(ev)
    incidents = [
        ev for ev in events if ev.type in ("accident", "breakdown") and ev.status != "withdrawn"
    ]
    out = []
    for ev in events:
        if ev.type == "traffic_jam" and "head_x" in ev.details:
            c = _jam_cause(ev, incidents, radius_m)
            details = {**ev.details, "cause": c.type if c is not None else "unknown"}
            if c is not None:
                details["cause_event"] = event_key(c)
            out.append(replace(ev, details=details))
            continue
        if ev.type != "standing_vehicle":
            out.append(ev)
            continue
        cause, linked = "unknown", None
        for kind in CAUSES[:2]:
            cands = [
                c
                for tr in ev.track_ids
                for c in by_track.get((kind, tr), [])
                if kind == "accident" or _overlaps(c, ev)
            ]
            if cands:
                cause = kind
                linked = min(cands, key=lambda c: (c.start_time, c.track_ids))
                break
        details = {**ev.details, "cause": cause}
        if linked is not None:
            details["cause_event"] = event_key(linked)
        out.append(replace(ev, details=details))
    return out
