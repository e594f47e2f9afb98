"""An incident's evidence bundle: one ZIP file an operator can hand on (``GET
/api/v1/events/{id}/bundle``): the event as it stands, every version, every delivery, the
site's lane map and the logged frames around it."""

from __future__ import annotations

import io
import zipfile
from typing import Any

import orjson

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
) -> bytes:
    """The ZIP bytes: ``event.json``, ``history.json``, ``deliveries.json``, ``lanes.geojson``,
    ``frames.jsonl`` (one frame per line, as the service logged them) and ``README.txt``."""
    opt = orjson.OPT_INDENT_2
    span = frames_span(event)
    readme = (
        f"roadwatch evidence bundle of {event['type']} {event['id']} at site {event['site']}\n"
        f"version {event['version']}, updated {event.get('updated_at')}\n"
        f"frames: {len(frames)} from {span[0]:.2f} s to {span[1]:.2f} s (the site's data clock)\n"
        "files: event.json (current version), history.json (every version), deliveries.json "
        "(per sink and version), lanes.geojson (the site's lane map), frames.jsonl\n"
    )
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as z:
        z.writestr("README.txt", readme)
        z.writestr("event.json", orjson.dumps(event, option=opt))
        z.writestr("history.json", orjson.dumps(history, option=opt))
        z.writestr("deliveries.json", orjson.dumps(deliveries, option=opt))
        z.writestr("lanes.geojson", lanes_geojson)
        z.writestr("frames.jsonl", b"".join(orjson.dumps(f) + b"\n" for f in frames))
    return buf.getvalue()


def frames_span(event: dict[str, Any]) -> tuple[float, float]:
    """The data-time span (s) of the frames a bundle holds: the incident with a margin on
    either side, at most :data:`BUNDLE_MAX_SPAN_S` long."""
    start = float(event["start_time"]) - BUNDLE_MARGIN_S
    end = float(event["end_time"]) + BUNDLE_MARGIN_S
    return start, min(end, start + BUNDLE_MAX_SPAN_S)
