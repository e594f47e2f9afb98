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
    """Kill -9 with an accident and a breakdown in progress and frames not yet processed; the
    restarted service replays the log, keeps the ids and ends with detect --stream's events."""
    folder = scenarios["demo"]
    toml = tmp_path / "service.toml"
    toml.write_text("[service]\ncheckpoint_every_s = 20.0\n")
    args = ["--site", f"demo={folder / 'lanes.geojson'}", "--config", str(toml)]
    srv = server_factory(args)
    c = srv.client()
    frames = frames_of(folder)
    cut = next(k for k, f in enumerate(frames) if f["timestamp"] > 100.0)
    post_all(c, "demo", frames[:cut])

    def accident():
        evs = c.get("/api/v1/events", params={"type": "accident"}).json()["events"]
        return evs[0] if evs else None

    acc = wait_for(accident)
    more = next(k for k, f in enumerate(frames) if f["timestamp"] > 110.0)
    post_all(c, "demo", frames[cut:more], chunk=400)  # accepted, most not processed yet
    srv.kill()
    srv.start()
    health = httpx.get(srv.url + "/api/v1/health").json()["sites"]["demo"]
    assert health == {"last_timestamp": frames[more - 1]["timestamp"], "frames": more}
    r = c.post("/api/v1/sites/demo/frames", json=frames[more - 1])
    assert r.status_code == 409  # the last accepted frame is known after the restart
    post_all(c, "demo", frames[more:])
    assert c.post("/api/v1/sites/demo/end").status_code == 200
    want = sorted(detect_stream(cli, folder, tmp_path / "out"), key=_key)
    assert _final(c, "demo") == want
    after = c.get(f"/api/v1/events/{acc['id']}").json()
    assert after["type"] == "accident" and after["version"] > acc["version"]
    accidents = c.get("/api/v1/events", params={"type": "accident"}).json()["events"]
    assert [a["id"] for a in accidents] == [acc["id"]]
    hist = c.get(f"/api/v1/events/{acc['id']}/history").json()["history"]
    assert [h["version"] for h in hist] == list(range(1, len(hist) + 1))
    assert [h["change"] for h in hist] == ["confirmed", "ended"]
