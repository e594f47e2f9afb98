"""Detector updates -> stable incidents: one event per incident for its whole life, a version
per change.

:meth:`StreamDetector.push` returns, per frame, its :class:`~roadwatch.pipeline.events.Update`
values: events raised, confirmed, updated, withdrawn or ended, each a new
:class:`~roadwatch.events.Event` value without an identity. The :class:`EventBook` of a
site recognises each update as a *part* of an incident it knows (same type, same time raised —
``candidate_time``, else ``detected_time`` — and a shared track: a run event keeps its tracks,
an incident's tracks only grow), as the continuation of a stop the detector joins at the end
(:func:`~roadwatch.pipeline.stitch.merge_continued`: a stop carried on under a new track id is
the same incident), or as a new incident. An incident's content is the merge of its parts, so at
the end of a stream it equals the event ``roadwatch detect --stream`` writes. A part has ended
when the detector says so (an update of kind ``ended`` or ``withdrawn``; one of kind
``updated`` — a jam's current queue, a standing vehicle's cause — is a new version of the open
part); an incident is *active* while one of its parts is not ended.

Operator actions (acknowledge, close, false alarm) are versions of the incident too; the book is
pure state (no I/O): the site worker persists its :class:`Change` values in the store.
"""

from __future__ import annotations

import datetime as dt
import math
import uuid
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

from roadwatch.errors import InputError
from roadwatch.events import Event
from roadwatch.pipeline.events import Update
from roadwatch.pipeline.stitch import merge_continued

#: Operator states and the states each may follow (None: no operator action yet).
OPERATOR_NEXT: dict[str | None, tuple[str, ...]] = {
    None: ("acknowledged", "closed", "false_alarm"),
    "acknowledged": ("closed", "false_alarm"),
    "closed": (),
    "false_alarm": (),
}
#: The operator actions of the API (``POST /events/{id}/ACTION``) and the state each sets.
OPERATOR_ACTIONS: dict[str, str] = {
    "acknowledge": "acknowledged",
    "close": "closed",
    "false-alarm": "false_alarm",
}
#: The keys the service adds to a contract event (section 5).
SERVICE_KEYS = (
    "id", "site", "version", "created_at", "updated_at", "active", "operator", "position",
    "tail_position", "alert",
)  # fmt: skip


def now_iso() -> str:
    """The wall clock as ISO 8601 UTC with milliseconds."""
    return iso_utc(dt.datetime.now(dt.UTC).timestamp())


def iso_utc(unix_s: float) -> str:
    """A wall-clock time (Unix s) as ISO 8601 UTC with milliseconds, as versions store it."""
    when = dt.datetime.fromtimestamp(unix_s, dt.UTC)
    return when.isoformat(timespec="milliseconds").replace("+00:00", "Z")


def raised_time(ev: Event) -> float:
    """When the detector first raised ``ev`` (s, data clock)."""
    if ev.candidate_time is not None:
        return ev.candidate_time
    return ev.detected_time if ev.detected_time is not None else ev.start_time


@dataclass
class Part:
    """One detector event of an incident in its latest reported form."""

    event: Event
    ended: bool = False


@dataclass
class Incident:
    """One incident of a site: its parts, current version and operator state."""

    id: str
    site: str
    type: str
    parts: list[Part]
    version: int = 0
    active: bool = True
    operator: dict[str, Any] | None = None
    last_t: float = 0.0  # data time of the latest detector change (s)
    event: dict[str, Any] = field(default_factory=dict)  # the API event of ``version``
    #: The image verifier's verdict (live hybrid): ``status`` (or None: the rules' stands),
    #: ``sources``, ``confidence``, ``detected_time``, ``details`` laid over the detector's event.
    verdict: dict[str, Any] | None = None
    #: how parts join (:func:`~roadwatch.pipeline.stitch.merge_continued` with the site's
    #: rejoin times: the book sets it)
    join: Callable[[Sequence[Event]], list[Event]] = field(
        default=merge_continued, repr=False, compare=False
    )

    def raw(self) -> Event:
        """The merge of the parts (the event ``detect --stream`` gives at the end)."""
        parts = sorted((p.event for p in self.parts), key=raised_time)
        merged = self.join(parts)
        return merged[0]

    def content(self) -> Event:
        """:meth:`raw` with the verifier's verdict, if any."""
        ev = self.raw()
        v = self.verdict
        if v is None:
            return ev
        detected = ev.detected_time
        if v.get("detected_time") is not None:  # confirmed by the images: not before they did
            detected = max(v["detected_time"], detected if detected is not None else -math.inf)
        return ev.with_(
            status=v["status"] or ev.status,
            detected_time=detected,
            end_time=ev.end_time if detected is None else max(ev.end_time, detected),
            sources=tuple(v["sources"]),
            confidence=ev.confidence if v["confidence"] is None else v["confidence"],
            details={**ev.details, **v["details"]},
        )

    def parts_json(self) -> list[list[Any]] | dict[str, Any]:
        parts = [[p.event.to_dict(), p.ended] for p in self.parts]
        return parts if self.verdict is None else {"parts": parts, "verdict": self.verdict}

    @classmethod
    def restore(cls, row: dict[str, Any]) -> Incident:
        """From a store row (``id, site, type, version, active, parts, event``)."""
        stored = row["parts"]
        verdict = None
        if isinstance(stored, dict):  # parts and the verifier's verdict
            stored, verdict = stored["parts"], stored["verdict"]
        parts = [Part(Event.from_dict(d), bool(e)) for d, e in stored]
        ev = row["event"]
        return cls(
            id=row["id"],
            site=row["site"],
            type=row["type"],
            parts=parts,
            version=int(row["version"]),
            active=bool(row["active"]),
            operator=ev.get("operator"),
            last_t=float(row["last_t"]),
            event=ev,
            verdict=verdict,
        )


@dataclass(frozen=True, kw_only=True)
class Change:
    """One new version of an incident: ``change`` is ``candidate``, ``confirmed``, ``updated``,
    ``withdrawn``, ``ended``, ``acknowledged``, ``closed`` or ``false_alarm``."""

    incident: Incident
    version: int
    change: str
    event: dict[str, Any]
    #: The sinks this version goes to (the site's alert rules); None: every sink.
    sinks: tuple[str, ...] | None = None


class EventBook:
    """The incidents of one site (see the module docstring). ``decorate(event_dict)`` may add
    keys to each API event (e.g. the WGS84 position); ``keep_s``: ended incidents are kept in
    memory this long (data clock) so that a stop continued under a new id still joins them.
    ``join``: how an incident's parts join (the detector's
    :func:`~roadwatch.pipeline.stages.join_stops`; default: continued stops only)."""

    def __init__(
        self,
        site: str,
        keep_s: float,
        decorate: Callable[[dict[str, Any]], None] | None = None,
        incidents: Iterable[Incident] = (),
        join: Callable[[Sequence[Event]], list[Event]] = merge_continued,
    ) -> None:
        self.site = site
        self.keep_s = keep_s
        self.decorate = decorate
        self.join = join
        self.incidents: dict[str, Incident] = {inc.id: inc for inc in incidents}
        for inc in self.incidents.values():
            inc.join = join

    # ------------------------------------------------------------------ detector updates
    def _match_part(self, ev: Event) -> tuple[Incident, int] | None:
        r, tracks = raised_time(ev), set(ev.track_ids)
        for inc in self.incidents.values():
            if inc.type != ev.type:
                continue
            for k, p in enumerate(inc.parts):
                if raised_time(p.event) == r and (
                    tracks & set(p.event.track_ids) or not (tracks or p.event.track_ids)
                ):
                    return inc, k
        return None

    def _joins(self, ev: Event) -> Incident | None:
        """The incident whose parts ``ev`` joins (:attr:`join` decides: a continued stop, a
        rejoined one), latest first."""
        for inc in sorted(self.incidents.values(), key=lambda i: -i.last_t):
            if inc.type != ev.type:
                continue
            parts = sorted([*(p.event for p in inc.parts), ev], key=raised_time)
            if len(self.join(parts)) == 1:
                return inc
        return None

    def apply(self, updates: Iterable[Update], t: float) -> list[Change]:
        """The changes that the detector's updates of the frame at ``t`` (s) make: each is a new
        version of the part it names (ended where the update ends it), a part joining an
        incident, or a new incident."""
        touched: dict[str, tuple[Incident, Event | None, bool]] = {}
        for u in updates:
            ev = u.event
            hit = self._match_part(ev)
            if hit is not None:
                inc, k = hit
                prev = inc.parts[k]
                if inc.id not in touched:
                    touched[inc.id] = (inc, inc.content(), inc.active)
                inc.parts[k] = Part(ev, prev.ended or u.ends)
                continue
            joined = self._joins(ev)
            if joined is not None:
                if joined.id not in touched:
                    touched[joined.id] = (joined, joined.content(), joined.active)
                joined.parts.append(Part(ev, u.ends))
                continue
            inc = Incident(
                id=uuid.uuid4().hex[:16],
                site=self.site,
                type=ev.type,
                parts=[Part(ev, u.ends)],
                join=self.join,
            )
            self.incidents[inc.id] = inc
            touched[inc.id] = (inc, None, False)
        out = []
        for inc, before, was_active in touched.values():
            inc.active = not all(p.ended for p in inc.parts)
            inc.last_t = t
            ch = self._version(inc, before, was_active)
            if ch is not None:
                out.append(ch)
        self._forget(t)
        return out

    def finish(self, final: Iterable[Event], t: float) -> list[Change]:
        """The end of a site's stream: ``final`` is :meth:`StreamDetector.finish` (every event
        in its last form); each becomes its incident's content, and no incident stays active."""
        out = []
        for ev in final:
            r, tracks = raised_time(ev), set(ev.track_ids)
            inc = next(
                (
                    i
                    for i in self.incidents.values()
                    if i.type == ev.type
                    and raised_time(i.raw()) == r
                    and (tracks & set(i.raw().track_ids) or not tracks)
                ),
                None,
            )
            if inc is None:
                inc = Incident(uuid.uuid4().hex[:16], self.site, ev.type, [], join=self.join)
                self.incidents[inc.id] = inc
                before, was_active = None, False
            else:
                before, was_active = inc.content(), inc.active
            inc.parts = [Part(ev, True)]
            inc.active = False
            inc.last_t = t
            ch = self._version(inc, before, was_active)
            if ch is not None:
                out.append(ch)
        for inc in self.incidents.values():  # (none expected) incidents the end did not name
            if inc.active:
                before = inc.content()
                inc.parts = [Part(p.event, True) for p in inc.parts]
                inc.active = False
                ch = self._version(inc, before, True)
                if ch is not None:
                    out.append(ch)
        return out

    def _version(self, inc: Incident, before: Event | None, was_active: bool) -> Change | None:
        now = inc.content()
        if before is not None and now.to_dict() == before.to_dict() and was_active == inc.active:
            return None
        if before is None:
            change = {"candidate": "candidate", "withdrawn": "withdrawn"}.get(
                now.status, "confirmed"
            )
        elif now.status == "withdrawn" and before.status != "withdrawn":
            change = "withdrawn"
        elif now.status == "confirmed" and before.status == "candidate":
            change = "confirmed"
        elif was_active and not inc.active:
            change = "ended"
        else:
            change = "updated"
        return self._new_version(inc, change)

    def _new_version(self, inc: Incident, change: str) -> Change:
        inc.version += 1
        ev = inc.content().to_dict()
        at = now_iso()
        created = inc.event.get("created_at", at)
        ev.update(
            id=inc.id,
            site=self.site,
            version=inc.version,
            created_at=created,
            updated_at=at,
            active=inc.active,
        )
        if inc.operator is not None:
            ev["operator"] = inc.operator
        if self.decorate is not None:
            self.decorate(ev)
        inc.event = ev
        return Change(incident=inc, version=inc.version, change=change, event=ev)

    def _forget(self, t: float) -> None:
        old = [
            k
            for k, inc in self.incidents.items()
            if not inc.active and t - inc.last_t > self.keep_s
        ]
        for k in old:
            del self.incidents[k]

    def apply_verdict(self, inc: Incident, verdict: dict[str, Any], t: float) -> Change | None:
        """The verifier's verdict on ``inc`` (see :attr:`Incident.verdict`): a new version
        when it changes the event."""
        before = inc.content()
        inc.verdict = verdict
        inc.last_t = max(inc.last_t, t)
        return self._version(inc, before, inc.active)

    def extend(self, inc: Incident, t: float) -> Change | None:
        """An open incident still there at ``t`` (s, data clock): a new version whose open parts
        end at ``t`` (how long it has lasted so far; the detector's next report replaces them),
        None when it has ended or is seen until ``t`` already."""
        if not inc.active:
            return None
        before = inc.content()
        for k, p in enumerate(inc.parts):
            if not p.ended and p.event.end_time < t:
                inc.parts[k] = Part(p.event.with_(end_time=t), False)
        inc.last_t = max(inc.last_t, t)
        return self._version(inc, before, inc.active)

    # ------------------------------------------------------------------ operator
    def operator_action(self, inc: Incident, state: str, note: str | None) -> Change:
        """A new version with the operator's ``state``; 409-worthy :class:`InputError`
        (``field='state'``) for a transition :data:`OPERATOR_NEXT` does not allow."""
        cur = None if inc.operator is None else inc.operator["state"]
        if state not in OPERATOR_NEXT.get(cur, ()):
            raise InputError(
                f"cannot mark an event {state} after {cur or 'no operator action'}", field="state"
            )
        inc.operator = {"state": state, "at": now_iso(), "note": note}
        return self._new_version(inc, state)


def contract_event(ev: dict[str, Any]) -> dict[str, Any]:
    """An API event without the service's keys: the event of contract section 3."""
    return {k: v for k, v in ev.items() if k not in SERVICE_KEYS}
