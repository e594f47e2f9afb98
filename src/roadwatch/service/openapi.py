"""The OpenAPI 3.1 document of the service (``GET /api/v1/openapi.json``, contract section 5).

Built from the service's own constants and settings (event types, statuses, operator actions,
limits), so the document says what the handlers in :mod:`roadwatch.service.app` check. Every
operation lists each status it can answer; every error body is ``{"error": "one line"}``.
Streams (Server-Sent Events, the WebSocket ingest) are described with their media types.
"""

from __future__ import annotations

from typing import Any

from roadwatch.events import EVENT_TYPES, STATUSES
from roadwatch.service.book import OPERATOR_ACTIONS
from roadwatch.service.settings import ServiceSettings

OPENAPI_VERSION = "3.1.0"
_ERROR = {"$ref": "#/components/schemas/Error"}
_NUMBER = {"type": "number"}

#: What each error status means, as the handlers answer it.
_STATUS_TEXT = {
    "400": "bad input: the line names the field (and the row of a JSON Lines body)",
    "401": "missing or unknown token",
    "403": "the token's role may not do this",
    "404": "unknown site, camera, event or action",
    "409": "out of order: not after the last accepted time, or a transition not allowed",
    "413": "body over the size limit",
    "503": "overloaded or a site's worker failed: retry later",
    "507": "the store is full: nothing of the body was accepted; retry later",
}


def _errors(*codes: int) -> dict[str, Any]:
    return {
        str(c): {
            "description": _STATUS_TEXT[str(c)],
            "content": {"application/json": {"schema": _ERROR}},
        }
        for c in codes
    }


def _json(schema: dict[str, Any], description: str) -> dict[str, Any]:
    return {"description": description, "content": {"application/json": {"schema": schema}}}


def _content(media: str, description: str, *, binary: bool = False) -> dict[str, Any]:
    """A response (or request body) of one non-JSON media type: text, or bytes."""
    schema = {"type": "string", "format": "binary"} if binary else {"type": "string"}
    return {"description": description, "content": {media: {"schema": schema}}}


def _path_param(name: str, description: str) -> dict[str, Any]:
    return {
        "name": name,
        "in": "path",
        "required": True,
        "schema": {"type": "string"},
        "description": description,
    }


def _query(name: str, schema: dict[str, Any], description: str, required: bool = False):
    return {
        "name": name,
        "in": "query",
        "required": required,
        "schema": schema,
        "description": description,
    }


def _op(
    summary: str,
    responses: dict[str, Any],
    *,
    role: str | None,
    parameters: list[dict[str, Any]] | None = None,
    body: dict[str, Any] | None = None,
) -> dict[str, Any]:
    op: dict[str, Any] = {"summary": summary, "responses": responses}
    if role is None:
        op["security"] = []
    else:
        op["description"] = f"Role: {role} (``Authorization: Bearer <token>``)."
        responses.update(_errors(401, 403))
    if parameters:
        op["parameters"] = parameters
    if body is not None:
        op["requestBody"] = body
    return op


def _schemas(settings: ServiceSettings) -> dict[str, Any]:
    obj_props: dict[str, Any] = {
        "track_id": {"type": "string", "minLength": 1, "maxLength": settings.max_id_chars},
        "x": _NUMBER,
        "y": _NUMBER,
        "class": {"type": "string", "description": "a contract class (CAR, TRUCK, ...)"},
        "yaw": _NUMBER,
        "vx": _NUMBER,
        "vy": _NUMBER,
        "z": _NUMBER,
        "score": {"type": "number", "minimum": 0, "maximum": 1},
        **{k: {"type": "number", "minimum": 0} for k in ("length", "width", "height")},
    }
    return {
        "Error": {
            "type": "object",
            "required": ["error"],
            "properties": {"error": {"type": "string"}},
        },
        "Object": {
            "type": "object",
            "required": ["track_id", "x", "y"],
            "properties": obj_props,
            "description": "one tracked object: the columns of the trajectory table (m, rad, m/s)",
        },
        "Frame": {
            "type": "object",
            "required": ["timestamp"],
            "properties": {
                "timestamp": {"type": "number", "description": "s, the site's data clock"},
                "objects": {"type": "array", "items": {"$ref": "#/components/schemas/Object"}},
            },
        },
        "Event": {
            "type": "object",
            "required": ["id", "site", "version", "type", "start_time", "end_time"],
            "properties": {
                "id": {"type": "string"},
                "site": {"type": "string"},
                "version": {"type": "integer", "minimum": 1},
                "type": {"type": "string", "description": ", ".join(EVENT_TYPES)},
                "status": {"type": "string", "enum": list(STATUSES)},
                "track_ids": {"type": "array", "items": {"type": "string"}},
                "start_time": _NUMBER,
                "end_time": _NUMBER,
                "detected_time": {"type": ["number", "null"]},
                "x": _NUMBER,
                "y": _NUMBER,
                "active": {"type": "boolean"},
                "created_at": {"type": "string"},
                "updated_at": {"type": "string"},
                "operator": {"type": "object"},
                "details": {"type": "object"},
            },
            "description": "an event of contract section 3 plus its identity and versions",
        },
        "Accepted": {
            "type": "object",
            "required": ["accepted"],
            "properties": {"accepted": {"type": "integer", "minimum": 0}},
        },
    }


def openapi_document(settings: ServiceSettings) -> dict[str, Any]:
    """The OpenAPI 3.1 document of the service under ``settings`` (its limits and sites)."""
    site = _path_param("site", "site id (--site ID=... or [sites.ID])")
    eid = _path_param("id", "event id")
    event = {"$ref": "#/components/schemas/Event"}
    events = {
        "type": "object",
        "required": ["events"],
        "properties": {"events": {"type": "array", "items": event}},
    }
    frames_body = {
        "required": True,
        "description": (
            "one frame, a JSON array of frames, or JSON Lines; accepted or refused whole; "
            f"at most {settings.max_body_bytes} bytes"
        ),
        "content": {
            "application/json": {
                "schema": {
                    "oneOf": [
                        {"$ref": "#/components/schemas/Frame"},
                        {
                            "type": "array",
                            "items": {"$ref": "#/components/schemas/Frame"},
                            "minItems": 1,
                        },
                    ]
                }
            },
            "application/x-ndjson": {"schema": {"type": "string"}},
        },
    }
    note_body = {
        "required": False,
        "content": {
            "application/json": {
                "schema": {
                    "type": "object",
                    "properties": {
                        "note": {"type": "string", "maxLength": settings.max_note_chars}
                    },
                }
            }
        },
    }
    types = {"type": "array", "items": {"type": "string", "enum": list(EVENT_TYPES)}}
    rules_doc = {
        "type": "object",
        "additionalProperties": False,
        "properties": {
            "types": types,
            "sinks": {"type": "object", "additionalProperties": types},
            "cooldown_s": {"type": "number", "minimum": 0},
            "cooldown_m": {"type": "number", "minimum": 0},
            "suppress": {
                "type": "array",
                "items": {
                    "type": "object",
                    "required": ["until"],
                    "properties": {
                        "until": {"type": "string", "description": "ISO 8601 with a zone"},
                        "type": {"type": "string", "enum": list(EVENT_TYPES)},
                        "lane": {"type": "string"},
                        "reason": {"type": "string"},
                    },
                },
            },
            "ignore": {
                "type": "array",
                "items": {
                    "type": "object",
                    "required": ["polygon"],
                    "properties": {
                        "polygon": {
                            "type": "array",
                            "minItems": 3,
                            "items": {"type": "array", "items": _NUMBER, "minItems": 2},
                        },
                        "types": types,
                    },
                },
            },
        },
    }
    rules_reply = {
        "type": "object",
        "required": ["site", "source", "version", "rules"],
        "properties": {"rules": {"type": "object"}, "version": {"type": "integer"}},
    }
    rules_body = {
        "required": True,
        "content": {
            "application/json": {
                "schema": {
                    "type": "object",
                    "required": ["rules"],
                    "properties": {
                        "rules": rules_doc,
                        "note": {"type": "string", "maxLength": settings.max_note_chars},
                    },
                }
            }
        },
    }
    sse = _content("text/event-stream", "Server-Sent Events")
    health = {
        "type": "object",
        "required": ["status", "sites"],
        "properties": {"status": {"type": "string"}, "sites": {"type": "object"}},
    }
    paths: dict[str, Any] = {
        "/api/v1/health": {
            "get": _op(
                "liveness and per-site frame counts",
                {
                    "200": _json(health, "accepting frames"),
                    "503": _json(health, "a site's worker failed"),
                },
                role=None,
            )
        },
        "/api/v1/openapi.json": {
            "get": _op(
                "this document", {"200": _json({"type": "object"}, "OpenAPI 3.1")}, role=None
            )
        },
        "/api/v1/sites": {
            "get": _op(
                "every site: lane map, georeference, outline (WGS84), frames, rate, lag",
                {"200": _json({"type": "object", "required": ["sites"]}, "sites by id")},
                role="operator",
            )
        },
        "/api/v1/sites/{site}/frames": {
            "post": _op(
                "post frames",
                {
                    "202": _json(
                        {"$ref": "#/components/schemas/Accepted"}, "written to the frame log"
                    ),
                    **_errors(400, 404, 409, 413, 503, 507),
                },
                role="ingest",
                parameters=[site],
                body=frames_body,
            ),
            "get": _op(
                "logged frames in [start, end]",
                {
                    "200": _json({"type": "object", "required": ["frames"]}, "the frames"),
                    **_errors(400, 404),
                },
                role="operator",
                parameters=[
                    site,
                    _query("start", _NUMBER, "s, data clock", True),
                    _query("end", _NUMBER, "s, data clock; span at most 120 s", True),
                ],
            ),
        },
        "/api/v1/sites/{site}/end": {
            "post": _op(
                "end the site's stream: open events take their final form",
                {"200": _json({"type": "object"}, "ended"), **_errors(404)},
                role="ingest",
                parameters=[site],
            )
        },
        "/api/v1/sites/{site}/traffic": {
            "get": _op(
                "traffic statistics (per lane and interval at the mid-view cross-section, from the "
                "frame log) and "
                "the conflicts its live detector found in the site's last minutes",
                {
                    "200": _json(
                        {"type": "object", "required": ["site", "traffic", "conflicts"]},
                        "the figures",
                    ),
                    **_errors(400, 404),
                },
                role="operator",
                parameters=[
                    site,
                    _query(
                        "minutes", _NUMBER, "window before the last frame (min, 15, at most 60)"
                    ),
                    _query("interval", _NUMBER, "interval of the statistics (s, 60)"),
                ],
            )
        },
        "/api/v1/sites/{site}/conflicts": {
            "get": _op(
                "the conflicts (surrogate safety measures: TTC, PET, DRAC per encounter) the "
                "site's live detector found, in time order of their minimum TTC",
                {
                    "200": _json(
                        {"type": "object", "required": ["site", "conflicts"]}, "the conflicts"
                    ),
                    **_errors(400, 404),
                },
                role="operator",
                parameters=[
                    site,
                    _query("start", _NUMBER, "from this time (s, data clock; default all)"),
                    _query("end", _NUMBER, "to this time (s, data clock; default all)"),
                    _query("limit", {"type": "integer"}, "at most this many (1000, at most 10000)"),
                ],
            )
        },
        "/api/v1/sites/{site}/alert-rules": {
            "get": _op(
                "the site's alert rules now: from its TOML (source config) or the latest set here",
                {"200": _json(rules_reply, "the rules"), **_errors(404)},
                role="operator",
                parameters=[site],
            ),
            "put": _op(
                "new alert rules (roadwatch.service.alert_rules), applied from the next change",
                {"200": _json(rules_reply, "stored and applied"), **_errors(400, 404, 413)},
                role="operator",
                parameters=[site],
                body=rules_body,
            ),
        },
        "/api/v1/sites/{site}/alert-rules/history": {
            "get": _op(
                "every version of the site's alert rules set through the API, oldest first",
                {
                    "200": _json({"type": "object", "required": ["history"]}, "history"),
                    **_errors(404),
                },
                role="operator",
                parameters=[site],
            )
        },
        "/api/v1/sites/{site}/cameras/{camera}/images": {
            "post": _op(
                "one JPEG of a site's camera",
                {
                    "202": _json({"type": "object", "required": ["accepted"]}, "buffered"),
                    **_errors(400, 404, 409, 413),
                },
                role="ingest",
                parameters=[
                    site,
                    _path_param("camera", "camera name of the site's cameras.json"),
                    _query("timestamp", _NUMBER, "s, data clock (or header X-Roadwatch-Timestamp)"),
                ],
                body={
                    "required": True,
                    **_content(
                        "image/jpeg",
                        f"a JPEG of at most {settings.max_image_bytes} bytes and "
                        f"{settings.max_image_pixels} pixels",
                        binary=True,
                    ),
                },
            )
        },
        "/api/v1/sites/{site}/live": {
            "get": _op(
                "SSE of the latest frame with lanes and speeds",
                {"200": sse, **_errors(400, 404)},
                role="operator",
                parameters=[site, _query("rate", _NUMBER, "Hz, at most 25")],
            )
        },
        "/api/v1/events": {
            "get": _op(
                "events, filtered",
                {"200": _json(events, "the events"), **_errors(400, 404)},
                role="operator",
                parameters=[
                    _query("site", {"type": "string"}, "site id"),
                    _query("type", {"type": "string", "enum": list(EVENT_TYPES)}, "event type"),
                    _query("status", {"type": "string", "enum": list(STATUSES)}, "status"),
                    _query("since", {"type": "string"}, "updated at or after (ISO 8601)"),
                    _query("active", {"type": "string", "enum": ["true", "false"]}, "open or not"),
                ],
            )
        },
        "/api/v1/events/stream": {
            "get": _op(
                "SSE of every version (id: <event id>:<version>); Last-Event-ID resumes",
                {"200": sse},
                role="operator",
            )
        },
        "/api/v1/events/{id}": {
            "get": _op(
                "one event",
                {"200": _json(event, "the event"), **_errors(404)},
                role="operator",
                parameters=[eid],
            )
        },
        "/api/v1/events/{id}/history": {
            "get": _op(
                "every version of an event, oldest first",
                {
                    "200": _json({"type": "object", "required": ["history"]}, "versions"),
                    **_errors(404),
                },
                role="operator",
                parameters=[eid],
            )
        },
        "/api/v1/events/{id}/deliveries": {
            "get": _op(
                "per sink and version: status, attempts, last error",
                {
                    "200": _json({"type": "object", "required": ["deliveries"]}, "deliveries"),
                    **_errors(404),
                },
                role="operator",
                parameters=[eid],
            )
        },
        "/api/v1/events/{id}/bundle": {
            "get": _op(
                "evidence bundle: event, versions, deliveries, lane map, frames around it (ZIP)",
                {
                    "200": _content("application/zip", "ZIP", binary=True),
                    **_errors(404),
                },
                role="operator",
                parameters=[eid],
            )
        },
        "/api/v1/events/{id}/{action}": {
            "post": _op(
                "operator action: a new version with its state and note",
                {"200": _json(event, "the new version"), **_errors(400, 404, 409, 413)},
                role="operator",
                parameters=[
                    eid,
                    {
                        "name": "action",
                        "in": "path",
                        "required": True,
                        "schema": {"type": "string", "enum": list(OPERATOR_ACTIONS)},
                    },
                ],
                body=note_body,
            )
        },
        "/api/v1/datex2": {
            "get": _op(
                "DATEX II v3 SituationPublication of the open situations",
                {"200": _content("application/xml", "XML")},
                role="operator",
            )
        },
        "/metrics": {
            "get": _op(
                "Prometheus metrics",
                {"200": _content("text/plain", "text")},
                role="operator",
            )
        },
    }
    return {
        "openapi": OPENAPI_VERSION,
        "info": {
            "title": "roadwatch service",
            "version": "1",
            "description": (
                "Live incident detection for road sites (contract section 5). The WebSocket "
                "ingest GET /api/v1/sites/{site}/ws takes the frames bodies as text messages."
            ),
            "license": {"name": "Apache-2.0", "identifier": "Apache-2.0"},
        },
        "servers": [{"url": "/"}],
        "paths": paths,
        "components": {
            "schemas": _schemas(settings),
            "securitySchemes": {"bearer": {"type": "http", "scheme": "bearer"}},
        },
        "security": [{"bearer": []}],
    }
