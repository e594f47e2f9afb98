"""Server-Sent Events (every version, ``id: <event id>:<version>``, resume with Last-Event-ID)
and a graceful SIGTERM (frames accepted before the signal are processed, their events kept)."""

from __future__ import annotations

import threading
import time

import httpx
from service_helpers import frames_of, post_all


def read_sse(client: httpx.Client, n: int, last_id: str | None = None) -> list[tuple[str, dict]]:
    """The first ``n`` events of the stream (id, data)."""
    import orjson

    headers = {} if last_id is None else {"Last-Event-ID": last_id}
    out: list[tuple[str, dict]] = []
    with client.stream("GET", "/api/v1/events/stream", headers=headers) as r:
        assert r.status_code == 200
        assert r.headers["content-type"].startswith("text/event-stream")
        cur: dict[str, str] = {}
        for line in r.iter_lines():
            if line.startswith("id: "):
                cur["id"] = line[4:]
            elif line.startswith("data: "):
                cur["data"] = line[6:]
            elif line == "" and "data" in cur:
                out.append((cur["id"], orjson.loads(cur["data"])))
                cur = {}
                if len(out) == n:
                    break
    return out


def test_sse_resume_and_sigterm(server_factory, scenarios):
    """A stream opened first sees the versions as they are written; a client that reconnects
    with Last-Event-ID gets exactly what came after; SIGTERM processes every accepted frame
    (nothing left to replay at the restart) and exits 0."""
    folder = scenarios["synth"]
    srv = server_factory(["--site", f"s={folder / 'lanes.geojson'}"])
    c = srv.client()
    early: list = []
    reader = threading.Thread(target=lambda: early.extend(read_sse(srv.client(), 3)))
    reader.start()
    time.sleep(0.5)
    post_all(c, "s", frames_of(folder), chunk=250)
    reader.join(60)
    assert [d["type"] for _, d in early][:2] == ["accident", "wrong_way"]
    assert early[0][0] == f"{early[0][1]['id']}:1"
    assert srv.terminate() == 0
    srv.start()
    c = srv.client()
    assert "replayed" not in srv.log.read_text().split("Application startup complete")[-1]
    # the breakdown (held 30 s after its stop at 5.1 s) was processed before the exit
    (bd,) = c.get("/api/v1/events", params={"type": "breakdown"}).json()["events"]
    assert bd["detected_time"] == 35.1
    assert c.post("/api/v1/sites/s/end").status_code == 200
    events = c.get("/api/v1/events").json()["events"]
    hist_all = []
    for e in events:
        hist_all += c.get(f"/api/v1/events/{e['id']}/history").json()["history"]
    n_versions = len(hist_all)
    assert n_versions == sum(e["version"] for e in events)
    # an id:version the store does not hold: everything (at least once)
    full = read_sse(c, n_versions, last_id="unknown:1")
    ids = [i for i, _ in full]
    assert sorted(ids) == sorted(f"{h['id']}:{h['version']}" for h in hist_all)
    for i, data in full:
        eid, ver = i.rsplit(":", 1)
        assert data["id"] == eid and data["version"] == int(ver)
    # resume from the middle: exactly the versions after it, in the same order
    mid = n_versions // 2
    rest = read_sse(c, n_versions - mid - 1, last_id=ids[mid])
    assert [i for i, _ in rest] == ids[mid + 1 :]
