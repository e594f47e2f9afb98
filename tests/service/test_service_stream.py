"""Server-Sent Events (every version, ``id: <event id>:<version>``, resume with Last-Event-ID)
and a graceful SIGTERM (frames accepted before the signal are processed, their events kept)."""

from __future__ import annotations

import httpx
from service_helpers import frames_of, post_all, wait_for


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


def test_sse_every_version_and_resume(server_factory, scenarios):
    folder = scenarios["synth"]
    srv = server_factory(["--site", f"s={folder / 'lanes.geojson'}"])
    c = srv.client()
    post_all(c, "s", frames_of(folder))
    assert c.post("/api/v1/sites/s/end").status_code == 200
    events = c.get("/api/v1/events").json()["events"]
    n_versions = sum(e["version"] for e in events)
    hist_all = []
    for e in events:
        hist_all += c.get(f"/api/v1/events/{e['id']}/history").json()["history"]
    assert len(hist_all) == n_versions
    # an id:version the store does not hold: everything (at least once)
    got = read_sse(c, n_versions, last_id=f"{events[0]['id']}:0")
    ids = [i for i, _ in got]
    assert len(set(ids)) == len(ids)
    for i, data in got:
        eid, ver = i.rsplit(":", 1)
        assert data["id"] == eid and data["version"] == int(ver)
    assert sorted(ids) == sorted(f"{h['id']}:{h['version']}" for h in hist_all)
    # resume from the middle: exactly the versions after it, in the same order
    full = got
    mid = full[n_versions // 2][0]
    rest = read_sse(c, n_versions - n_versions // 2 - 1, last_id=mid)
    assert [i for i, _ in rest] == [i for i, _ in full[n_versions // 2 + 1 :]]


def test_sse_live_delivery(server_factory, scenarios):
    """A stream opened first sees the versions as they are written."""
    import threading

    folder = scenarios["synth"]
    srv = server_factory(["--site", f"s={folder / 'lanes.geojson'}"])
    got: list = []
    reader = threading.Thread(target=lambda: got.extend(read_sse(srv.client(), 3)))
    reader.start()
    post_all(srv.client(), "s", frames_of(folder)[:200])
    reader.join(60)
    assert len(got) == 3
    assert [d["type"] for _, d in got][:1] in (["accident"], ["wrong_way"])


def test_sigterm_processes_accepted_frames(server_factory, scenarios):
    folder = scenarios["synth"]
    srv = server_factory(["--site", f"s={folder / 'lanes.geojson'}"])
    c = srv.client()
    frames = frames_of(folder)
    post_all(c, "s", frames, chunk=250)
    assert srv.terminate() == 0
    srv.start()
    c = srv.client()
    # every accepted frame was processed before the exit: the restart has nothing to replay,
    # and the breakdown (held 30 s after its stop at 5.1 s) is there
    events = c.get("/api/v1/events", params={"type": "breakdown"}).json()["events"]
    assert len(events) == 1 and events[0]["detected_time"] == 35.1
    assert "replayed" not in srv.log.read_text().split("Application startup complete")[-1]
    wait_for(lambda: httpx.get(srv.url + "/api/v1/health").status_code == 200)
