"""The service's events are those of ``roadwatch detect --stream`` on the same frames: two
sites fed at once over HTTP, then their streams ended; and one incident stays one event across
a SIGKILL and restart (same id, continued versions, no change recorded twice)."""

from __future__ import annotations

import threading

import httpx
from service_helpers import detect_stream, frames_of, post_all, wait_for

from roadwatch.service.book import contract_event


def _final(client: httpx.Client, site: str) -> list[dict]:
    events = client.get("/api/v1/events", params={"site": site}).json()["events"]
    return sorted((contract_event(e) for e in events), key=_key)


def _key(e: dict) -> tuple:
    return (e["detected_time"], e["type"], e["start_time"], e["track_ids"])


def test_two_sites_equal_detect_stream(server_factory, scenarios, cli, tmp_path):
    args = []
    for site, folder in scenarios.items():
        args += ["--site", f"{site}={folder / 'lanes.geojson'}"]
    srv = server_factory(args)
    c = srv.client()
    feeds = [
        threading.Thread(target=post_all, args=(srv.client(), site, frames_of(folder)))
        for site, folder in scenarios.items()
    ]
    for th in feeds:
        th.start()
    for th in feeds:
        th.join()
    for site in scenarios:
        assert c.post(f"/api/v1/sites/{site}/end").status_code == 200
    for site, folder in scenarios.items():
        want = sorted(detect_stream(cli, folder, tmp_path / site), key=_key)
        got = _final(c, site)
        assert len(got) == len(want) > 3
        assert got == want
        events = c.get("/api/v1/events", params={"site": site}).json()["events"]
        assert not any(e["active"] for e in events)


def test_incident_survives_sigkill(server_factory, scenarios, cli, tmp_path):
    """Kill -9 with a breakdown in progress and frames not yet processed; the restarted
    service replays the log, keeps the ids and ends with detect --stream's events."""
    folder = scenarios["synth"]
    toml = tmp_path / "service.toml"
    toml.write_text("[service]\ncheckpoint_every_s = 10.0\n")
    args = ["--site", f"s={folder / 'lanes.geojson'}", "--config", str(toml)]
    srv = server_factory(args)
    c = srv.client()
    frames = frames_of(folder)
    cut = next(k for k, f in enumerate(frames) if f["timestamp"] > 36.0)
    post_all(c, "s", frames[:cut])

    def breakdown():
        evs = c.get("/api/v1/events", params={"type": "breakdown"}).json()["events"]
        return evs[0] if evs else None

    bd = wait_for(breakdown)
    assert bd["active"] and bd["version"] == 1
    more = next(k for k, f in enumerate(frames) if f["timestamp"] > 42.0)
    post_all(c, "s", frames[cut:more], chunk=400)  # accepted, most not processed yet
    srv.kill()
    srv.start()
    health = httpx.get(srv.url + "/api/v1/health").json()["sites"]["s"]
    assert health == {"last_timestamp": frames[more - 1]["timestamp"], "frames": more}
    r = c.post("/api/v1/sites/s/frames", json=frames[more - 1])
    assert r.status_code == 409  # the last accepted frame is known after the restart
    post_all(c, "s", frames[more:])
    assert c.post("/api/v1/sites/s/end").status_code == 200
    want = sorted(detect_stream(cli, folder, tmp_path / "out"), key=_key)
    assert _final(c, "s") == want
    breakdowns = c.get("/api/v1/events", params={"type": "breakdown"}).json()["events"]
    assert [b["id"] for b in breakdowns] == [bd["id"]]
    hist = c.get(f"/api/v1/events/{bd['id']}/history").json()["history"]
    assert [h["version"] for h in hist] == [1, 2]
    assert [h["change"] for h in hist] == ["confirmed", "ended"]
    assert hist[1]["end_time"] == 49.9 and hist[1]["created_at"] == bd["created_at"]
