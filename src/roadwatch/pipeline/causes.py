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

Both drivers apply it to their final events, so batch and stream agree. Live,
:class:`LiveCauses` gives each standing vehicle raised or ended its cause as known at that frame
(one of the accidents so far, a breakdown that overlaps it so far), and sends an update of an open
standing vehicle whose stop has just become a breakdown.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from roadwatch.events import Event
from roadwatch.pipeline.events import PairAssembler, RunEventTracker, Update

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


class LiveCauses:
    """The causes of the live standing vehicles (see the module docstring): per track, its
    latest breakdown event and whether it is still open. ``tracker``: the per-track rules'
    open events, ``sv_rule`` the index of ``standing_vehicle`` among its rules (None: off),
    ``accidents`` the accident assembler, ``slot_of`` the slot of each live track."""

    def __init__(
        self,
        tracker: RunEventTracker,
        sv_rule: int | None,
        accidents: PairAssembler,
        slot_of: Mapping[str, int],
    ) -> None:
        self.tracker = tracker
        self.sv_rule = sv_rule
        self.accidents = accidents
        self.slot_of = slot_of
        self._breakdowns: dict[str, tuple[Event, bool]] = {}

    def forget(self, track: str) -> None:
        self._breakdowns.pop(track, None)

    def updates(self, t: float, closed: list[Update], opened: list[Update]) -> list[Update]:
        """This frame's per-track updates (``closed``, then ``opened``) with the cause of each
        standing vehicle as now known, and an update of an open standing vehicle whose stop has
        just become a breakdown."""
        if self.sv_rule is None:
            return closed + opened
        for updates, is_open in ((closed, False), (opened, True)):
            for u in updates:
                if u.event.type == "breakdown":
                    for tr in u.event.track_ids:
                        self._breakdowns[tr] = (u.event, is_open)
        out = [Update(u.kind, self._with_cause(u.event, t), u.reason)
               if u.event.type == "standing_vehicle" else u
               for u in (*closed, *opened)]  # fmt: skip
        fresh = {tr for u in opened if u.event.type == "standing_vehicle"
                 for tr in u.event.track_ids}  # fmt: skip
        for u in opened:
            if u.event.type != "breakdown" or fresh & set(u.event.track_ids):
                continue
            for tr in u.event.track_ids:
                s = self.slot_of.get(tr)
                if s is not None and self.tracker.open[s, self.sv_rule]:
                    sv = self.tracker.finishers[(self.sv_rule, s)](t)
                    out.append(Update("updated", self._with_cause(sv, t), "cause: breakdown"))
                    break
        return out

    def _with_cause(self, ev: Event, t: float) -> Event:
        """A standing vehicle with its cause as known at ``t``: one of the accidents (open or
        ended, not withdrawn) sharing a track, else a breakdown of a shared track that overlaps
        it in time, else ``unknown``."""
        tracks = set(ev.track_ids)
        acc = self.accidents
        accs = [
            acc.to_event(inc)
            for inc in (*acc.open, *acc.done)
            if inc.status != "withdrawn" and inc.tracks & tracks
        ]
        linked = min(accs, key=lambda c: (c.start_time, c.track_ids)) if accs else None
        cause = "accident" if linked is not None else "unknown"
        if linked is None:
            bds = []
            for tr in ev.track_ids:
                bd, is_open = self._breakdowns.get(tr, (None, False))
                end = t if is_open else (bd.end_time if bd is not None else -np.inf)
                if bd is not None and bd.start_time <= ev.end_time and ev.start_time <= end:
                    bds.append(bd)
            if bds:
                linked = min(bds, key=lambda c: (c.start_time, c.track_ids))
                cause = "breakdown"
        details = {**ev.details, "cause": cause}
        if linked is not None:
            details["cause_event"] = event_key(linked)
        return ev.with_(details=details)
