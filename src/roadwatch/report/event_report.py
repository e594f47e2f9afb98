"""The report of one detect run: the recording's overview with the time-space diagram, then one
card per event (figures, evidence, the rules that fired, the verifier's verdicts per camera,
and the camera views where images and calibration are given).

Withdrawn events get no card (they are listed in the overview's table, kept for audit). At most
:data:`MAX_EVENT_CARDS` cards get figures; the rest are listed only, so a long field recording
still reports in seconds.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from roadwatch.config import Config
from roadwatch.events import Event
from roadwatch.recording import Recording
from roadwatch.report.birdseye import birdseye_snapshot, snapshot_frame
from roadwatch.report.camera import camera_view
from roadwatch.report.data import event_time, lane_positions
from roadwatch.report.html import Card, FigureItem, Section, Table, write_report
from roadwatch.report.safety import safety_section
from roadwatch.report.timespace import time_space_diagram
from roadwatch.report.traces import event_traces
from roadwatch.road.lanes import LaneMap

#: Events that get a card with figures, at most (in order of detection time).
MAX_EVENT_CARDS = 40
#: Camera views per event, at most.
MAX_CAMERAS = 4
#: Detail keys shown as evidence when present (others are kept in the details table).
EVIDENCE_KEYS: tuple[str, ...] = (
    "speed_kmh",
    "lane_limit_kmh",
    "other_speed_kmh",
    "gap_m",
    "ttc_s",
    "duration_s",
    "count",
    "mean_speed_kmh",
)


def _num(v: float | None, unit: str = "", digits: int = 2) -> str:
    return "-" if v is None else f"{v:.{digits}f}{unit}"


def _flat(details: dict[str, Any], prefix: str = "") -> list[tuple[str, str]]:
    """Details as (dotted key, short text) rows; lists of scalars joined, nested dicts flattened."""
    out: list[tuple[str, str]] = []
    for k, v in details.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.extend(_flat(v, key + "."))
        elif isinstance(v, list) and all(not isinstance(x, dict | list) for x in v):
            out.append((key, ", ".join(map(str, v))))
        elif isinstance(v, list):
            for i, x in enumerate(v):
                out.extend(_flat(x, f"{key}[{i}].") if isinstance(x, dict) else [(key, str(x))])
        else:
            out.append((key, f"{v:.3g}" if isinstance(v, float) else str(v)))
    return out


def rules_fired(event: Event) -> list[str]:
    """The rules behind an event: the hit kinds of an accident or near miss (``details.kinds``,
    e.g. ``rear_contact``, ``six_rules``), else the per-track rule of its type."""
    kinds = event.details.get("kinds")
    if isinstance(kinds, list) and kinds:
        return [str(k) for k in kinds]
    return [event.type]


def verifier_rows(event: Event) -> list[tuple[str, ...]]:
    """The verifier's verdict per camera (``details.vision``, as
    :meth:`roadwatch.vision.verify.Verification.to_details` writes it): camera, verdict,
    frames checked, longest run of supported frames, confirming frame."""
    vision = event.details.get("vision")
    if not isinstance(vision, dict):
        return []
    rows: list[tuple[str, ...]] = []
    for cam, v in (vision.get("cameras") or {}).items():
        if isinstance(v, dict):
            confirmed = v.get("confirmed_frame") is not None
            rows.append(
                (
                    str(cam),
                    "confirmed" if confirmed else "not confirmed",
                    str(v.get("frames", "-")),
                    str(v.get("best_run", "-")),
                    "-" if v.get("confirmed_frame") is None else str(v["confirmed_frame"]),
                )
            )
    for cam in vision.get("not_seeing") or {}:
        rows.append((str(cam), "cannot see the place", "-", "-", "-"))
    verdict = (
        "confirmed"
        if vision.get("confirmed")
        else ("seen, not confirmed" if vision.get("seen") else "not seen")
    )
    rows.append(("all cameras", verdict, "-", "-", f"confidence {_num(vision.get('confidence'))}"))
    return rows


def camera_figures(
    rec: Recording, event: Event, stem: str, images: Any, detector: Any
) -> tuple[FigureItem, ...]:
    """Camera views of the event's detection frame, for each camera with an image of it (at most
    :data:`MAX_CAMERAS`); ``detector(images) -> [Detections]`` draws the verifier's boxes."""
    if images is None:
        return ()
    k = snapshot_frame(rec, event_time(event))
    out = []
    for cam, camera in images.cameras.items():
        if len(out) >= MAX_CAMERAS or k not in set(images.frames(cam).tolist()):
            continue
        img = images.load(cam, k)
        dets = detector([img])[0] if detector is not None else None
        out.append(
            FigureItem(
                f"{stem}-camera-{cam}",
                camera_view(img, camera, rec, event, k, detections=dets),
                f"camera {cam}" + ("" if detector is not None else " (no detector: boxes only)"),
            )
        )
    return tuple(out)


def event_card(
    rec: Recording,
    lanes: LaneMap,
    event: Event,
    cfg: Config,
    index: int,
    pos: Any,
    images: Any = None,
    detector: Any = None,
) -> Card:
    """One event's card with its bird's-eye snapshot, traces and camera views."""
    facts = (
        ("status", event.status),
        ("tracks", ", ".join(event.track_ids)),
        ("start", _num(event.start_time, " s")),
        ("detected", _num(event.detected_time, " s")),
        ("end", _num(event.end_time, " s")),
        ("lane", event.lane_id or "-"),
        ("place", f"x {event.x:.1f} m, y {event.y:.1f} m"),
        ("confidence", _num(event.confidence)),
        ("sources", ", ".join(event.sources) or "rules"),
        ("rules that fired", ", ".join(rules_fired(event))),
    )
    evidence = [(k, v) for k, v in _flat(event.details) if k.split(".")[-1] in EVIDENCE_KEYS]
    tables = []
    if evidence:
        tables.append(Table(("evidence", "value"), tuple(evidence)))
    vr = verifier_rows(event)
    if vr:
        tables.append(
            Table(
                ("camera", "verdict", "frames", "best run", "confirmed at"), tuple(vr), "verifier"
            )
        )
    stem = f"event{index:03d}-{event.type}"
    figs = (
        FigureItem(
            f"{stem}-birdseye",
            birdseye_snapshot(rec, lanes, event, cfg, pos=pos),
            "bird's-eye snapshot at the detection time",
        ),
        FigureItem(
            f"{stem}-traces",
            event_traces(rec, lanes, event, cfg),
            "speed, gap, TTC and deceleration of the vehicles involved, with rule thresholds",
        ),
        *camera_figures(rec, event, stem, images, detector),
    )
    title = f"#{index} {event.type.replace('_', ' ')} at {event_time(event):.1f} s"
    return Card(title, facts, tuple(tables), figs)


def events_table(events: Sequence[Event]) -> Table:
    rows = tuple(
        (
            e.type,
            e.status,
            _num(e.start_time),
            _num(e.detected_time),
            _num(e.end_time),
            ", ".join(e.track_ids[:4]) + (" …" if len(e.track_ids) > 4 else ""),
            e.lane_id or "-",
            f"{e.x:.1f}, {e.y:.1f}",
        )
        for e in events
    )
    return Table(
        ("type", "status", "start s", "detected s", "end s", "tracks", "lane", "x, y m"), rows
    )


def write_event_report(
    out: str | Path,
    rec: Recording,
    lanes: LaneMap,
    events: Sequence[Event],
    cfg: Config,
    *,
    events_source: str = "",
    images: Any = None,
    detector: Any = None,
) -> list[Path]:
    """Write the detect-run report to ``out`` (HTML) with its figures beside it; returns the
    paths written. ``images``: an :class:`~roadwatch.vision.verify.ImageSource` (camera views
    of each event), ``detector``: the verifier's image detector (``images -> [Detections]``)."""
    ordered = sorted(events, key=lambda e: (event_time(e), e.type))
    pos = lane_positions(rec, lanes, cfg)
    rate = rec.frame_rate()
    counts = Counter((e.type, e.status) for e in ordered)
    overview = Card(
        "recording",
        (
            ("recording", rec.source),
            ("events file", events_source or "-"),
            ("duration", f"{rec.duration_s:.1f} s"),
            ("frames", f"{rec.n_frames:,} at {rate.rate_hz:.1f} Hz"),
            ("detections", f"{rec.n_rows:,}"),
            ("tracks", f"{rec.n_tracks:,}"),
            ("lanes", ", ".join(lanes.lane_ids)),
            ("detector config", cfg.name),
        ),
        (
            Table(
                ("type", "status", "events"),
                tuple((t, s, str(n)) for (t, s), n in sorted(counts.items())),
                "events by type",
            ),
            events_table(ordered),
        ),
        (
            FigureItem(
                "time-space",
                time_space_diagram(rec, lanes, ordered, cfg, pos=pos),
                "time-space diagram per lane, coloured by speed; circle: start, triangle: detected",
            ),
        ),
    )
    shown = [e for e in ordered if e.counts]
    cards = tuple(
        event_card(rec, lanes, e, cfg, i + 1, pos, images, detector)
        for i, e in enumerate(shown[:MAX_EVENT_CARDS])
    )
    intro = f"{len(shown)} events (withdrawn ones listed above only)" + (
        f"; cards for the first {MAX_EVENT_CARDS}" if len(shown) > MAX_EVENT_CARDS else ""
    )
    return write_report(
        out,
        f"roadwatch report: {Path(rec.source).name}",
        [
            Section("overview", (overview,)),
            Section("events", cards, intro),
            safety_section(rec, lanes, cfg, pos),
        ],
        subtitle=f"{len(ordered)} events in {events_source or 'the events file'}",
    )
