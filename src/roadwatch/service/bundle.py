"""An incident's evidence bundle: one ZIP file an operator can hand on (``GET
/api/v1/events/{id}/bundle``): the event as it stands, every version, every delivery, the
site's lane map, the logged frames around it and, where the ``report`` extra (matplotlib) is
installed, its figures: the bird's-eye snapshot at its detection and the traces of its vehicles
(speed, gap, TTC, deceleration), as ``roadwatch report`` draws them."""

from __future__ import annotations

import io
import zipfile
from typing import Any

import orjson

from roadwatch.config import Config
from roadwatch.events import Event
from roadwatch.road.lanes import LaneMap

#: Seconds of frames before the start and after the end of the incident in a bundle.
BUNDLE_MARGIN_S = 10.0
#: Longest span of frames a bundle holds (s, from the start minus the margin).
BUNDLE_MAX_SPAN_S = 600.0


def evidence_bundle(
    event: dict[str, Any],
    history: list[dict[str, Any]],
    deliveries: list[dict[str, Any]],
    frames: list[dict[str, Any]],
    lanes_geojson: bytes,
    figures: dict[str, bytes] | None = None,
) -> bytes:
    """The ZIP bytes: ``event.json``, ``history.json``, ``deliveries.json``, ``lanes.geojson``,
    ``frames.jsonl`` (one frame per line, as the service logged them), ``README.txt`` and
    ``figures/NAME.png`` for each of ``figures`` (see :func:`bundle_figures`)."""
    figures = figures or {}
    opt = orjson.OPT_INDENT_2
    span = frames_span(event)
    readme = (
        f"roadwatch evidence bundle of {event['type']} {event['id']} at site {event['site']}\n"
        f"version {event['version']}, updated {event.get('updated_at')}\n"
        f"frames: {len(frames)} from {span[0]:.2f} s to {span[1]:.2f} s (the site's data clock)\n"
        "files: event.json (current version), history.json (every version), deliveries.json "
        "(per sink and version), lanes.geojson (the site's lane map), frames.jsonl"
        + "".join(f", figures/{name}.png" for name in figures)
        + "\n"
    )
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as z:
        z.writestr("README.txt", readme)
        z.writestr("event.json", orjson.dumps(event, option=opt))
        z.writestr("history.json", orjson.dumps(history, option=opt))
        z.writestr("deliveries.json", orjson.dumps(deliveries, option=opt))
        z.writestr("lanes.geojson", lanes_geojson)
        z.writestr("frames.jsonl", b"".join(orjson.dumps(f) + b"\n" for f in frames))
        for name, png in figures.items():
            z.writestr(f"figures/{name}.png", png)
    return buf.getvalue()


def bundle_figures(
    event: dict[str, Any], frames: list[dict[str, Any]], lanes: LaneMap, cfg: Config
) -> dict[str, bytes]:
    """PNG figures of an incident from its logged frames: ``birdseye`` (the snapshot at its
    detection) and ``traces`` (its vehicles' speed, gap, TTC and deceleration); none without
    the ``report`` extra or without frames."""
    try:
        from roadwatch.report.birdseye import birdseye_snapshot
        from roadwatch.report.html import render_figure
        from roadwatch.report.traces import event_traces
    except ImportError:  # matplotlib is the report extra's
        return {}
    from roadwatch.service.book import contract_event
    from roadwatch.service.cameras import window_recording

    rec = window_recording(frames)
    if rec is None:
        return {}
    ev = Event.from_dict(contract_event(event))
    out = {}
    for name, draw in (("birdseye", birdseye_snapshot), ("traces", event_traces)):
        fig = draw(rec, lanes, ev, cfg)
        out[name] = render_figure(fig, "png")
    return out


def frames_span(event: dict[str, Any]) -> tuple[float, float]:
    """The data-time span (s) of the frames a bundle holds: the incident with a margin on
    either side, at most :data:`BUNDLE_MAX_SPAN_S` long."""
    start = float(event["start_time"]) - BUNDLE_MARGIN_S
    end = float(event["end_time"]) + BUNDLE_MARGIN_S
    return start, min(end, start + BUNDLE_MAX_SPAN_S)
