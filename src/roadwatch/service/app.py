"""The HTTP layer: the routes of contract section 5, the dashboard's endpoints
(``DASHBOARD_API.md``, docs/service.md) and the dashboard's static files at ``/``.

Handlers are thin: they check the token's role, parse and validate, and call the
:class:`~roadwatch.service.runtime.Service`; blocking work (the store, accepting frames) runs in
worker threads. Errors are ``{"error": "one line naming the field"}``.
"""

from __future__ import annotations

import asyncio
import datetime as dt
import logging
import math
import time
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import Any

import orjson
from starlette.applications import Starlette
from starlette.concurrency import run_in_threadpool
from starlette.exceptions import HTTPException
from starlette.requests import Request
from starlette.responses import Response, StreamingResponse
from starlette.routing import Mount, Route, WebSocketRoute
from starlette.staticfiles import StaticFiles
from starlette.websockets import WebSocket, WebSocketDisconnect

from roadwatch.dashboard import static_dir
from roadwatch.errors import InputError
from roadwatch.events import EVENT_TYPES, STATUSES
from roadwatch.road.georef import lane_outlines
from roadwatch.service.alert_rules import parse_rules
from roadwatch.service.book import OPERATOR_ACTIONS, iso_utc
from roadwatch.service.cameras import check_jpeg
from roadwatch.service.frames import parse_body
from roadwatch.service.openapi import openapi_document
from roadwatch.service.runtime import Service
from roadwatch.service.site import Refused, SiteRunner
from roadwatch.service.traffic import site_traffic

log = logging.getLogger("roadwatch.service")

#: Versions an SSE stream reads from the store per query.
SSE_CHUNK = 500
#: Seconds between SSE keep-alive comments.
SSE_KEEPALIVE_S = 15.0
#: s: how often an event stream of an instance sharing its store looks for changes made by the
#: other instances.
SHARED_POLL_S = 0.5
#: min: the window of ``GET …/traffic`` by default, and at most.
DEFAULT_TRAFFIC_MINUTES = 15.0
TRAFFIC_MINUTES_MAX = 60.0
#: s: how long a request forwarded to the instance processing a site may take.
FORWARD_TIMEOUT_S = 30.0
#: Most conflicts one ``GET …/conflicts`` or ``…/traffic`` answers with.
CONFLICTS_LIMIT_MAX = 10_000
#: Largest span (s) of ``GET /sites/{site}/frames``.
FRAMES_SPAN_MAX_S = 120.0
#: Highest rate (Hz) of a live frame stream.
LIVE_RATE_MAX_HZ = 25.0


def json_response(obj: Any, status: int = 200) -> Response:
    return Response(orjson.dumps(obj), status_code=status, media_type="application/json")


def error(status: int, message: str) -> Response:
    return json_response({"error": message}, status)


def _iso(unix_s: float | None) -> str | None:
    """A wall-clock time (Unix s) as ISO 8601 UTC, None for none."""
    if unix_s is None:
        return None
    return dt.datetime.fromtimestamp(unix_s, dt.UTC).isoformat().replace("+00:00", "Z")


class Api:
    """The handlers over one :class:`Service`."""

    def __init__(self, service: Service) -> None:
        self.svc = service
        self._openapi = openapi_document(service.settings)
        self._outlines: dict[str, list[list[list[float]]] | None] = {}

    # ------------------------------------------------------------------ helpers
    def _auth(self, request: Request, role: str) -> Response | None:
        status = self.svc.tokens.check(request.headers.get("authorization"), role)
        if status == 401:
            return error(401, "missing or unknown token (Authorization: Bearer <token>)")
        if status == 403:
            return error(403, f"this token may not act as {role}")
        return None

    def _site(self, request: Request, role: str) -> SiteRunner | Response:
        """The request's site if its token may act in ``role``, else the error response."""
        if (bad := self._auth(request, role)) is not None:
            return bad
        name = request.path_params["site"]
        site = self.svc.sites.get(name)
        return site if site is not None else error(404, f"unknown site {name!r}")

    async def _to_owner(self, request: Request, site: str, body: bytes) -> Response:
        """Forward a request about ``site`` to the instance processing it (several instances
        sharing the store; the owner's address is in its token): its answer, or 503."""
        import httpx

        owners = await run_in_threadpool(self.svc.store.site_summaries)
        token = owners.get(site, (None, 0, None))[2]
        address = token.partition("/")[0] if token else ""
        if not address or address == self.svc.leases.token.partition("/")[0]:
            return error(503, f"site {site!r} is being taken over by another instance; retry")
        headers = {
            k: v
            for k, v in request.headers.items()
            if k.lower() in ("authorization", "content-type")
        }
        try:
            async with httpx.AsyncClient(timeout=FORWARD_TIMEOUT_S) as client:
                r = await client.post(
                    f"http://{address}{request.url.path}", content=body, headers=headers
                )
        except httpx.HTTPError as err:
            return error(503, f"site {site!r}: its instance {address} did not answer ({err})")
        return Response(r.content, r.status_code, media_type="application/json")

    async def _body(self, request: Request, limit: int | None = None) -> bytes | Response:
        """The request body, or 413 over ``limit`` bytes (default ``max_body_bytes``)."""
        limit = self.svc.settings.max_body_bytes if limit is None else limit
        length = request.headers.get("content-length")
        if length is not None and length.isdigit() and int(length) > limit:
            return error(413, f"body of {length} bytes is over the limit of {limit}")
        chunks, size = [], 0
        async for chunk in request.stream():
            size += len(chunk)
            if size > limit:
                return error(413, f"body is over the limit of {limit} bytes")
            chunks.append(chunk)
        return b"".join(chunks)

    # ------------------------------------------------------------------ contract section 5
    async def health(self, request: Request) -> Response:
        svc = self.svc
        sites: dict[str, dict[str, Any]] = {
            sid: {"last_timestamp": s.last_accepted, "frames": s.frames}
            for sid, s in svc.sites.items()
        }
        if svc.shared:  # other instances accept frames too: the shared store counts them
            stored = await run_in_threadpool(svc.store.site_summaries)
            for sid, entry in sites.items():
                last, frames, owner = stored.get(sid, (None, 0, None))
                entry.update(last_timestamp=last, frames=frames, processed_by=owner)
                entry["processed_here"] = sid in svc.owned
        down = [sid for sid, s in self.svc.sites.items() if s.error is not None]
        if down:
            return json_response({"status": "error", "sites": sites, "failed": down}, 503)
        return json_response({"status": "ok", "sites": sites})

    async def post_frames(self, request: Request) -> Response:
        site = self._site(request, "ingest")
        if isinstance(site, Response):
            return site
        body = await self._body(request)
        if isinstance(body, Response):
            self.svc.metrics.frames_refused.labels(site.id, "413").inc()
            return body
        reply = await self._accept(site, body, request.headers.get("content-type"))
        if "status" in reply:
            return error(reply["status"], reply["error"])
        return json_response(reply, 202)

    async def ingest_ws(self, ws: WebSocket) -> None:
        """Streaming ingest: each text message is a body as ``POST …/frames`` takes it (one
        frame, or JSON Lines); each gets one reply, ``{"accepted": n}`` or ``{"status": 4xx |
        503, "error": …}``, in order. The token goes in the handshake's Authorization header."""
        status = self.svc.tokens.check(ws.headers.get("authorization"), "ingest")
        site = self.svc.sites.get(ws.path_params["site"])
        if status is not None or site is None:
            await ws.close(code=1008 if site is not None else 1003)
            return
        await ws.accept()
        limit = self.svc.settings.max_body_bytes
        try:
            while not self.svc.stopping.is_set():
                text = await ws.receive_text()
                data = text.encode()
                if len(data) > limit:
                    reply: dict[str, Any] = {"status": 413, "error": f"over {limit} bytes"}
                else:
                    reply = await self._accept(site, data, "application/x-ndjson")
                await ws.send_bytes(orjson.dumps(reply))
        except WebSocketDisconnect:
            return

    async def _accept(self, site: SiteRunner, body: bytes, ctype: str | None) -> dict[str, Any]:
        """Parse and accept one body: ``{"accepted": n}`` or ``{"status", "error"}``."""
        try:
            c0 = time.thread_time()
            try:
                frames = parse_body(body, ctype, max_id_chars=self.svc.settings.max_id_chars)
            finally:
                self.svc.metrics.observe("cpu_seconds", "parse", time.thread_time() - c0)
            n = await run_in_threadpool(site.accept, frames)
        except InputError as err:
            self.svc.metrics.frames_refused.labels(site.id, "400").inc()
            return {"status": 400, "error": str(err)}
        except Refused as err:
            self.svc.metrics.frames_refused.labels(site.id, str(err.status)).inc()
            return {"status": err.status, "error": err.message}
        self.svc.metrics.frames_in.labels(site.id).inc(n)
        return {"accepted": n}

    async def post_image(self, request: Request) -> Response:
        """One JPEG of a site's camera; its timestamp (s, the site's data clock) in the query
        (``?timestamp=S``) or the ``X-Roadwatch-Timestamp`` header. 202 once buffered."""
        site = self._site(request, "ingest")
        if isinstance(site, Response):
            return site
        camera = request.path_params["camera"]
        if site.vision is None or camera not in site.vision.rings:
            return error(404, f"site {site.id} has no camera {camera!r}")
        raw = request.query_params.get("timestamp") or request.headers.get("x-roadwatch-timestamp")
        try:
            t = float(raw) if raw is not None else math.nan
        except ValueError:
            t = math.nan
        if not math.isfinite(t):
            return error(400, f"field 'timestamp': a finite number (s) needed, got {raw!r}")
        data = await self._body(request, self.svc.settings.max_image_bytes)
        if isinstance(data, Response):
            return data
        try:
            check_jpeg(data, self.svc.settings.max_image_pixels)
            n = site.add_image(camera, t, data)
        except InputError as err:
            return error(409 if err.field == "timestamp" else 400, str(err))
        self.svc.metrics.images_in.labels(site.id, camera).inc()
        return json_response({"accepted": 1, "buffered": n}, 202)

    async def end_stream(self, request: Request) -> Response:
        site = self._site(request, "ingest")
        if isinstance(site, Response):
            return site
        if site.id not in self.svc.owned:
            return await self._to_owner(request, site.id, b"")
        n = await run_in_threadpool(site.end_stream)
        return json_response({"ended": True, "changes": n})

    async def events(self, request: Request) -> Response:
        if (bad := self._auth(request, "operator")) is not None:
            return bad
        q = request.query_params
        site, typ, status = q.get("site"), q.get("type"), q.get("status")
        if site is not None and site not in self.svc.sites:
            return error(404, f"unknown site {site!r}")
        if typ is not None and typ not in EVENT_TYPES:
            return error(400, f"field 'type': unknown event type {typ!r}")
        if status is not None and status not in STATUSES:
            return error(400, f"field 'status': expected one of {', '.join(STATUSES)}")
        since = q.get("since")
        if since is not None:
            try:
                when = dt.datetime.fromisoformat(since.replace("Z", "+00:00"))
            except ValueError:
                return error(400, f"field 'since': not an ISO 8601 time: {since!r}")
            if when.tzinfo is None:
                when = when.replace(tzinfo=dt.UTC)
            since = when.astimezone(dt.UTC).isoformat(timespec="milliseconds")
            since = since.replace("+00:00", "Z")
        active = q.get("active")
        if active is not None and active not in ("true", "false"):
            return error(400, "field 'active': expected true or false")
        rows = await run_in_threadpool(
            lambda: self.svc.store.events(
                site=site,
                type=typ,
                status=status,
                since=since,
                active=None if active is None else active == "true",
            )
        )
        return json_response({"events": rows})

    async def _incident(self, request: Request) -> dict[str, Any] | Response:
        """The path's incident (its store row) for an operator token, else the error response."""
        if (bad := self._auth(request, "operator")) is not None:
            return bad
        eid = request.path_params["id"]
        row = await run_in_threadpool(self.svc.store.incident, eid)
        return row if row is not None else error(404, f"unknown event {eid!r}")

    async def event(self, request: Request) -> Response:
        row = await self._incident(request)
        return row if isinstance(row, Response) else json_response(row["event"])

    async def stream(self, request: Request) -> Response:
        if (bad := self._auth(request, "operator")) is not None:
            return bad
        store, notifier = self.svc.store, self.svc.notifier
        last = request.headers.get("last-event-id")
        cursor: int
        if last:
            eid, _, ver = last.strip().rpartition(":")
            seq = await run_in_threadpool(store.seq_of, eid, int(ver)) if ver.isdigit() else None
            cursor = seq if seq is not None else 0  # unknown id: everything (at least once)
        else:
            cursor = await run_in_threadpool(store.last_seq)

        async def gen() -> AsyncIterator[bytes]:
            nonlocal cursor
            idle = 0.0
            yield b": roadwatch events\n\n"
            while not self.svc.stopping.is_set():
                gen_before = notifier.generation
                rows = await run_in_threadpool(store.versions_after, cursor, SSE_CHUNK)
                for seq, eid, ver, text in rows:
                    cursor = seq
                    yield f"id: {eid}:{ver}\ndata: {text}\n\n".encode()
                if rows:
                    continue
                if self.svc.shared:  # changes of other instances wake nobody here: look again
                    if not await notifier.wait(SHARED_POLL_S):
                        idle += SHARED_POLL_S
                    if idle >= SSE_KEEPALIVE_S:
                        idle = 0.0
                        yield b": keep-alive\n\n"
                elif notifier.generation == gen_before and not await notifier.wait(SSE_KEEPALIVE_S):
                    yield b": keep-alive\n\n"

        return StreamingResponse(
            gen(),
            media_type="text/event-stream",
            headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"},
        )

    # ------------------------------------------------------------------ dashboard endpoints
    async def history(self, request: Request) -> Response:
        if (bad := self._auth(request, "operator")) is not None:
            return bad
        eid = request.path_params["id"]
        rows = await run_in_threadpool(self.svc.store.history, eid)
        if not rows:
            return error(404, f"unknown event {eid!r}")
        return json_response({"history": rows})

    async def deliveries(self, request: Request) -> Response:
        row = await self._incident(request)
        if isinstance(row, Response):
            return row
        rows = await run_in_threadpool(self.svc.store.deliveries, request.path_params["id"])
        return json_response({"deliveries": rows})

    async def bundle(self, request: Request) -> Response:
        """The incident's evidence bundle (ZIP: :func:`~roadwatch.service.bundle.evidence_bundle`)."""
        from roadwatch.service.bundle import bundle_figures, evidence_bundle, frames_span

        row = await self._incident(request)
        if isinstance(row, Response):
            return row
        eid = request.path_params["id"]
        store, ev = self.svc.store, row["event"]
        site = self.svc.sites.get(row["site"])
        start, end = frames_span(ev)
        history = await run_in_threadpool(store.history, eid)
        deliveries = await run_in_threadpool(store.deliveries, eid)
        frames = await run_in_threadpool(store.frames_between, row["site"], start, end)
        lanes = site.spec.lanes_path.read_bytes() if site is not None else b"{}"
        figures = (
            await run_in_threadpool(bundle_figures, ev, frames, site.spec.lanes, site.spec.config)
            if site is not None
            else {}
        )
        body = await run_in_threadpool(
            evidence_bundle, ev, history, deliveries, frames, lanes, figures
        )
        name = f"roadwatch-{ev['type']}-{eid}.zip"
        return Response(
            body,
            media_type="application/zip",
            headers={"Content-Disposition": f'attachment; filename="{name}"'},
        )

    async def operator(self, request: Request) -> Response:
        if (bad := self._auth(request, "operator")) is not None:
            return bad
        eid, action = request.path_params["id"], request.path_params["action"]
        if action not in OPERATOR_ACTIONS:
            return error(404, f"unknown action {action!r}")
        body = await self._body(request)
        if isinstance(body, Response):
            return body
        note = None
        if body.strip():
            try:
                doc = orjson.loads(body)
            except orjson.JSONDecodeError:
                return error(400, "field 'body': not valid JSON")
            if not isinstance(doc, dict):
                return error(400, "field 'body': expected a JSON object")
            note = doc.get("note")
            if note is not None and not isinstance(note, str):
                return error(400, "field 'note': expected a string")
            limit = self.svc.settings.max_note_chars
            if note is not None and len(note) > limit:
                return error(400, f"field 'note': {len(note)} characters (at most {limit})")
        row = await run_in_threadpool(self.svc.store.incident, eid)
        if row is None or row["site"] not in self.svc.sites:
            return error(404, f"unknown event {eid!r}")
        site = self.svc.sites[row["site"]]
        if row["site"] not in self.svc.owned:
            return await self._to_owner(request, row["site"], body)
        try:
            ev = await run_in_threadpool(site.operator_action, eid, OPERATOR_ACTIONS[action], note)
        except InputError as err:
            return error(409, str(err))
        return json_response(ev)

    async def alert_rules(self, request: Request) -> Response:
        """``GET``: the site's alert rules now (from its TOML or the latest set here);
        ``PUT {"rules": {...}, "note": "..."}``: new rules, applied from the next change on,
        kept in the history."""
        site = self._site(request, "operator")
        if isinstance(site, Response):
            return site
        store = self.svc.store
        if request.method == "GET":
            stored = await run_in_threadpool(store.latest_alert_rules, site.id)
            if stored is None:
                return json_response(
                    {
                        "site": site.id,
                        "source": "config",
                        "version": 0,
                        "rules": site.spec.alerts_doc,
                    }
                )
            return json_response({"site": site.id, "source": "api", **stored})
        body = await self._body(request)
        if isinstance(body, Response):
            return body
        try:
            doc = orjson.loads(body)
        except orjson.JSONDecodeError:
            return error(400, "field 'body': not valid JSON")
        if not isinstance(doc, dict) or not isinstance(doc.get("rules"), dict):
            return error(400, "field 'rules': expected an object of alert rules")
        note = doc.get("note")
        limit = self.svc.settings.max_note_chars
        if note is not None and (not isinstance(note, str) or len(note) > limit):
            return error(400, f"field 'note': expected a string of at most {limit} characters")
        try:
            rules = parse_rules(doc["rules"])
        except InputError as err:
            return error(400, str(err))
        version = await run_in_threadpool(
            store.save_alert_rules, site.id, doc["rules"], iso_utc(time.time()), note
        )
        site.set_alert_rules(rules, version)  # the owner elsewhere reads them at its next change
        return json_response(
            {"site": site.id, "source": "api", "version": version, "rules": doc["rules"]}
        )

    async def alert_rules_history(self, request: Request) -> Response:
        site = self._site(request, "operator")
        if isinstance(site, Response):
            return site
        hist = await run_in_threadpool(self.svc.store.alert_rules_history, site.id)
        return json_response({"site": site.id, "history": hist})

    def _outline(self, site: SiteRunner) -> list[list[list[float]]] | None:
        """The site's lanes in WGS84 for the network overview (cached; None without a
        georeference or without pyproj, the ``geo`` extra)."""
        if site.id not in self._outlines:
            out = None
            if site.spec.georef is not None:
                try:
                    out = lane_outlines(site.spec.lanes, site.spec.georef)
                except ImportError:
                    out = None
            self._outlines[site.id] = out
        return self._outlines[site.id]

    async def sites(self, request: Request) -> Response:
        if (bad := self._auth(request, "operator")) is not None:
            return bad
        out = {}
        for sid, s in self.svc.sites.items():
            lanes = orjson.loads(s.spec.lanes_path.read_bytes())
            at = s.last_frame_at
            out[sid] = {
                "lanes": lanes,
                "georef": None if s.spec.georef is None else s.spec.georef.to_mapping(),
                "outline": self._outline(s),
                "last_timestamp": s.last_accepted,
                "frames": s.frames,
                "fps": s.fps(),
                "lag_s": s.lag_s,
                "last_frame_at": _iso(at),
                "cameras": {
                    name: {"images": len(ring), "last_image_at": _iso(ring.last_at)}
                    for name, ring in (s.vision.rings.items() if s.vision is not None else ())
                },
            }
        return json_response({"sites": out})

    async def frames(self, request: Request) -> Response:
        site = self._site(request, "operator")
        if isinstance(site, Response):
            return site
        try:
            start, end = (float(request.query_params[k]) for k in ("start", "end"))
        except (KeyError, ValueError):
            return error(400, "fields 'start', 'end': numbers (s, the site's data clock) needed")
        if not (math.isfinite(start) and math.isfinite(end)) or end < start:
            return error(400, "field 'end': must be a finite time at or after 'start'")
        if end - start > FRAMES_SPAN_MAX_S:
            return error(400, f"field 'end': span over {FRAMES_SPAN_MAX_S:g} s")
        rows = await run_in_threadpool(self.svc.store.frames_between, site.id, start, end)
        return json_response({"frames": rows})

    async def traffic(self, request: Request) -> Response:
        """Traffic statistics and conflicts of the site's last ``minutes`` (data clock) from its
        frame log: per lane and ``interval`` at the mid-view cross-section (as ``roadwatch
        stats``), and the conflicts."""
        site = self._site(request, "operator")
        if isinstance(site, Response):
            return site
        q = request.query_params
        try:
            minutes = float(q.get("minutes", DEFAULT_TRAFFIC_MINUTES))
            interval = float(q.get("interval", 60.0))
        except ValueError:
            return error(400, "fields 'minutes', 'interval': numbers needed")
        if not (0 < minutes <= TRAFFIC_MINUTES_MAX and math.isfinite(minutes)):
            return error(400, f"field 'minutes': within 0..{TRAFFIC_MINUTES_MAX:g}")
        if not (0 < interval <= minutes * 60.0 and math.isfinite(interval)):
            return error(400, "field 'interval': s, positive and at most the window")
        summary = await run_in_threadpool(self.svc.store.site_summaries)
        last = summary.get(site.id, (None, 0, None))[0]
        doc = await run_in_threadpool(
            site_traffic, site, last, minutes * 60.0, interval, CONFLICTS_LIMIT_MAX
        )
        return json_response(doc)

    async def conflicts(self, request: Request) -> Response:
        """The conflicts the site's live detector found and stored, with their minimum TTC
        from ``start`` to ``end`` (s, data clock; default: all), at most ``limit``, in time
        order."""
        site = self._site(request, "operator")
        if isinstance(site, Response):
            return site
        q = request.query_params
        try:
            start = float(q.get("start", -math.inf))
            end = float(q.get("end", math.inf))
            limit = int(q.get("limit", 1000))
        except ValueError:
            return error(400, "fields 'start', 'end' (s), 'limit': numbers needed")
        if math.isnan(start) or math.isnan(end) or end < start:
            return error(400, "field 'end': must be at or after 'start'")
        if not 0 < limit <= CONFLICTS_LIMIT_MAX:
            return error(400, f"field 'limit': within 1..{CONFLICTS_LIMIT_MAX}")
        rows = await run_in_threadpool(
            self.svc.store.conflicts_between, site.id, max(start, -1e300), min(end, 1e300), limit
        )
        return json_response({"site": site.id, "conflicts": rows})

    async def live(self, request: Request) -> Response:
        site = self._site(request, "operator")
        if isinstance(site, Response):
            return site
        try:
            rate = float(request.query_params.get("rate", self.svc.settings.sse_rate_hz))
        except ValueError:
            return error(400, "field 'rate': a number (Hz) needed")
        if not 0 < rate <= LIVE_RATE_MAX_HZ:
            return error(400, f"field 'rate': must be within 0..{LIVE_RATE_MAX_HZ:g} Hz")
        from roadwatch.service.live import live_frame

        async def gen() -> AsyncIterator[bytes]:
            sent, prev = None, None
            while not self.svc.stopping.is_set():
                cur = site.latest
                if cur is not None and cur is not sent:
                    obj = live_frame(site.id, site.spec.lanes, cur, prev)
                    prev, sent = cur, cur
                    yield b"event: frame\ndata: " + orjson.dumps(obj) + b"\n\n"
                await asyncio.sleep(1.0 / rate)

        return StreamingResponse(gen(), media_type="text/event-stream")

    async def datex2(self, request: Request) -> Response:
        if (bad := self._auth(request, "operator")) is not None:
            return bad
        from roadwatch.alerts.datex2 import situation_publication

        rows = await run_in_threadpool(lambda: self.svc.store.events(active=True))
        xml = situation_publication(rows)
        return Response(xml, media_type="application/xml")

    async def openapi(self, request: Request) -> Response:
        return json_response(self._openapi)

    async def metrics(self, request: Request) -> Response:
        if (bad := self._auth(request, "operator")) is not None:
            return bad
        lags = {sid: s.lag_s for sid, s in self.svc.sites.items()}
        body = await run_in_threadpool(self.svc.metrics.render, self.svc.backlog, lags)
        return Response(body, media_type="text/plain; version=0.0.4")


async def _http_error(request: Request, exc: Exception) -> Response:
    assert isinstance(exc, HTTPException)
    return error(exc.status_code, exc.detail or "error")


def create_app(service: Service) -> Starlette:
    """The ASGI application; starting it (lifespan) starts the service, stopping stops it."""
    api = Api(service)

    @asynccontextmanager
    async def lifespan(app: Starlette) -> AsyncIterator[None]:
        service.start(asyncio.get_running_loop())
        try:
            yield
        finally:
            await run_in_threadpool(service.stop)

    v1 = "/api/v1"
    routes = [
        Route(f"{v1}/health", api.health),
        Route(f"{v1}/openapi.json", api.openapi),
        Route(f"{v1}/sites", api.sites),
        Route(f"{v1}/sites/{{site}}/frames", api.post_frames, methods=["POST"]),
        Route(f"{v1}/sites/{{site}}/frames", api.frames, methods=["GET"]),
        Route(f"{v1}/sites/{{site}}/end", api.end_stream, methods=["POST"]),
        Route(f"{v1}/sites/{{site}}/cameras/{{camera}}/images", api.post_image, methods=["POST"]),
        Route(f"{v1}/sites/{{site}}/live", api.live),
        Route(f"{v1}/sites/{{site}}/traffic", api.traffic),
        Route(f"{v1}/sites/{{site}}/conflicts", api.conflicts),
        Route(f"{v1}/sites/{{site}}/alert-rules", api.alert_rules, methods=["GET", "PUT"]),
        Route(f"{v1}/sites/{{site}}/alert-rules/history", api.alert_rules_history),
        WebSocketRoute(f"{v1}/sites/{{site}}/ws", api.ingest_ws),
        Route(f"{v1}/events", api.events),
        Route(f"{v1}/events/stream", api.stream),
        Route(f"{v1}/events/{{id}}", api.event),
        Route(f"{v1}/events/{{id}}/history", api.history),
        Route(f"{v1}/events/{{id}}/deliveries", api.deliveries),
        Route(f"{v1}/events/{{id}}/bundle", api.bundle),
        Route(f"{v1}/events/{{id}}/{{action}}", api.operator, methods=["POST"]),
        Route(f"{v1}/datex2", api.datex2),
        Route("/metrics", api.metrics),
        Mount("/", StaticFiles(directory=static_dir(), html=True), name="dashboard"),
    ]
    return Starlette(
        routes=routes, lifespan=lifespan, exception_handlers={HTTPException: _http_error}
    )
