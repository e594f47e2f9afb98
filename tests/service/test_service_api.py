"""Contract section 5 against a real server process: tokens and roles, every bad field of a
frame, whole-body refusal, unknown sites, out-of-order and duplicate frames, oversized bodies,
events with filters, one event, and the dashboard's endpoints."""

from __future__ import annotations

import math

import httpx
import orjson
import pytest
from service_helpers import Server, frames_of, ndjson, post_all, wait_for

INGEST, OPERATOR = "ingest-secret-1", "operator-secret-2"
NDJSON = {"Content-Type": "application/x-ndjson"}

# The tests share one server and build on each other's frames (site b's clock), so they run in
# one worker, in file order (`--dist loadgroup`, pyproject.toml).
pytestmark = pytest.mark.xdist_group("service_api")


@pytest.fixture(scope="module")
def srv(tmp_path_factory, scenarios):
    lanes = scenarios["synth"] / "lanes.geojson"
    data = tmp_path_factory.mktemp("api")
    toml = data / "service.toml"
    toml.write_text("[service]\nmax_body_bytes = 200000\nqueue_frames = 400\n")
    s = Server(
        data / "data",
        ["--site", f"a={lanes}", "--site", f"b={lanes}", "--config", str(toml)],
        env={"ROADWATCH_INGEST_TOKEN": INGEST, "ROADWATCH_OPERATOR_TOKEN": OPERATOR},
    )
    s.start()
    yield s
    s.stop()


def frame(t: float, **obj) -> dict:
    o = {"track_id": "1", "x": 100.0, "y": 5.375, **obj}
    return {"timestamp": t, "objects": [o]}


def test_health_needs_no_token_and_lists_sites(srv):
    r = httpx.get(srv.url + "/api/v1/health")
    assert r.status_code == 200
    body = r.json()
    assert body["status"] == "ok"
    assert set(body["sites"]) == {"a", "b"}


@pytest.mark.parametrize(
    ("method", "path", "token", "status"),
    [
        ("POST", "/api/v1/sites/a/frames", None, 401),
        ("POST", "/api/v1/sites/a/frames", "wrong", 401),
        ("POST", "/api/v1/sites/a/frames", OPERATOR, 403),
        ("GET", "/api/v1/events", None, 401),
        ("GET", "/api/v1/events", "wrong", 401),
        ("GET", "/api/v1/events", INGEST, 403),
        ("GET", "/api/v1/events/stream", INGEST, 403),
        ("GET", "/api/v1/events/x", INGEST, 403),
        ("GET", "/metrics", None, 401),
    ],
)
def test_tokens_and_roles(srv, method, path, token, status):
    headers = {} if token is None else {"Authorization": f"Bearer {token}"}
    r = httpx.request(method, srv.url + path, headers=headers, content=orjson.dumps(frame(1.0)))
    assert r.status_code == status
    assert "error" in r.json()
    assert INGEST not in r.text and OPERATOR not in r.text


@pytest.mark.parametrize(
    ("body", "field"),
    [
        ({"objects": []}, "timestamp"),
        ({"timestamp": "1.0", "objects": []}, "timestamp"),
        ({"timestamp": 5.0, "objects": {}}, "objects"),
        ({"timestamp": 5.0, "objects": ["x"]}, "objects[0]"),
        (frame(5.0, x="a"), "objects[0].x"),
        ({"timestamp": 5.0, "objects": [{"track_id": "1", "y": 1.0}]}, "objects[0].x"),
        ({"timestamp": 5.0, "objects": [{"track_id": "1", "x": 1.0}]}, "objects[0].y"),
        ({"timestamp": 5.0, "objects": [{"x": 1.0, "y": 1.0}]}, "objects[0].track_id"),
        (frame(5.0, track_id=True), "objects[0].track_id"),
        (frame(5.0, **{"class": "SPACESHIP"}), "objects[0].class"),
        (frame(5.0, length=-1.0), "objects[0].length"),
        (frame(5.0, width="wide"), "objects[0].width"),
        (frame(5.0, score=1.5), "objects[0].score"),
        (frame(5.0, yaw=True), "objects[0].yaw"),
        (frame(5.0, vx="fast"), "objects[0].vx"),
    ],
)
def test_bad_frame_field_is_named(srv, body, field):
    c = srv.client(INGEST)
    r = c.post("/api/v1/sites/a/frames", content=orjson.dumps(body))
    assert r.status_code == 400
    assert f"'{field}'" in r.json()["error"]


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity"])
@pytest.mark.parametrize("key", ["timestamp", "x", "y", "yaw", "vx", "score"])
def test_non_finite_numbers_are_named(srv, literal, key):
    obj = '{"track_id": "1", "x": 1.0, "y": 2.0'
    if key == "timestamp":
        text = f'{{"timestamp": {literal}, "objects": [{obj}}}]}}'
        field = "timestamp"
    else:
        obj = obj.replace(f'"{key}": 1.0', f'"{key}": {literal}').replace(
            f'"{key}": 2.0', f'"{key}": {literal}'
        )
        if f'"{key}"' not in obj:
            obj += f', "{key}": {literal}'
        text = f'{{"timestamp": 7.0, "objects": [{obj}}}]}}'
        field = f"objects[0].{key}"
    r = srv.client(INGEST).post("/api/v1/sites/a/frames", content=text)
    assert r.status_code == 400
    assert f"'{field}'" in r.json()["error"]


def test_invalid_json_and_empty_body(srv):
    c = srv.client(INGEST)
    r = c.post("/api/v1/sites/a/frames", content=b'{"timestamp": 1,')
    assert r.status_code == 400 and "JSON" in r.json()["error"]
    r = c.post("/api/v1/sites/a/frames", content=b"")
    assert r.status_code == 400 and "empty" in r.json()["error"]


@pytest.mark.parametrize(
    ("body", "as_json", "as_lines"),
    [
        (b"[]", "empty array", "row 1: a frame is a JSON object, got list"),
        (b"[" * 5000 + b"]" * 5000, "nested too deeply", "nested too deeply"),
        (b'{"a":' * 3000 + b"1" + b"}" * 3000, "nested too deeply", "nested too deeply"),
        (b"[" * 800 + b"]" * 800, "a frame is a JSON object", "a frame is a JSON object"),
    ],
)
def test_empty_and_deep_bodies_are_400(srv, body, as_json, as_lines):
    for ctype, message in (("application/json", as_json), ("application/x-ndjson", as_lines)):
        r = srv.client(INGEST).post(
            "/api/v1/sites/a/frames", content=body, headers={"Content-Type": ctype}
        )
        assert r.status_code == 400, (ctype, r.text[:200])
        assert message in r.json()["error"]


def test_long_strings_are_refused_with_a_short_line(srv):
    c = srv.client(INGEST)
    long_id = "7" * 100_000
    r = c.post("/api/v1/sites/a/frames", content=orjson.dumps(frame(9.0, track_id=long_id)))
    assert r.status_code == 400
    err = r.json()["error"]
    assert "'objects[0].track_id'" in err and "100000 characters (at most 128)" in err
    assert len(err) < 300
    r = c.post("/api/v1/sites/a/frames", content=orjson.dumps(frame(9.0, track_id="7" * 128)))
    assert r.status_code == 202
    r = c.post(
        "/api/v1/sites/a/frames", content=orjson.dumps(frame(9.1, **{"class": "Z" * 50_000}))
    )
    assert r.status_code == 400 and len(r.json()["error"]) < 300
    assert "'objects[0].class'" in r.json()["error"]


def test_bodies_as_array_and_untyped_json_lines(srv):
    c = srv.client(INGEST)
    r = c.post("/api/v1/sites/a/frames", content=orjson.dumps([frame(50.0), frame(50.1)]))
    assert r.status_code == 202 and r.json() == {"accepted": 2}
    r = c.post("/api/v1/sites/a/frames", content=ndjson([frame(50.2), frame(50.3)]))
    assert r.status_code == 202 and r.json() == {"accepted": 2}
    r = c.post("/api/v1/sites/a/frames", content=ndjson([frame(50.4), frame(50.5, x=[])]))
    assert r.status_code == 400 and "field 'objects[0].x', row 2" in r.json()["error"]


def test_duplicate_track_in_frame(srv):
    body = {"timestamp": 3.0, "objects": [frame(3)["objects"][0], frame(3)["objects"][0]]}
    r = srv.client(INGEST).post("/api/v1/sites/a/frames", content=orjson.dumps(body))
    assert r.status_code == 400 and "objects[1].track_id" in r.json()["error"]


def test_unknown_site_and_path(srv):
    c = srv.client(INGEST)
    assert c.post("/api/v1/sites/zz/frames", content=orjson.dumps(frame(1))).status_code == 404
    r = srv.client(OPERATOR).get("/api/v1/nothing")
    assert r.status_code == 404 and "error" in r.json()
    assert srv.client(OPERATOR).get("/api/v1/events/doesnotexist").status_code == 404


def test_order_duplicates_and_whole_body(srv):
    c = srv.client(INGEST)
    health = lambda: httpx.get(srv.url + "/api/v1/health").json()["sites"]["b"]  # noqa: E731
    r = c.post("/api/v1/sites/b/frames", content=ndjson([frame(10.0), frame(10.1)]), headers=NDJSON)
    assert r.status_code == 202 and r.json() == {"accepted": 2}
    assert health() == {"last_timestamp": 10.1, "frames": 2}
    # duplicate and older frames: 409, nothing accepted
    for t in (10.1, 9.0):
        r = c.post("/api/v1/sites/b/frames", content=orjson.dumps(frame(t)))
        assert r.status_code == 409 and "timestamp" in r.json()["error"]
    # a body out of order inside: 409, its good first frame not accepted either
    r = c.post("/api/v1/sites/b/frames", content=ndjson([frame(11.0), frame(10.5)]), headers=NDJSON)
    assert r.status_code == 409 and "frame 2" in r.json()["error"]
    # a body with one bad frame: 400 naming its line, nothing of it accepted
    body = ndjson([frame(12.0), frame(12.1, x=None)])
    r = c.post("/api/v1/sites/b/frames", content=body, headers=NDJSON)
    assert r.status_code == 400 and "row 2" in r.json()["error"]
    assert health() == {"last_timestamp": 10.1, "frames": 2}
    # an empty frame is a frame
    r = c.post("/api/v1/sites/b/frames", content=orjson.dumps({"timestamp": 12.5, "objects": []}))
    assert r.status_code == 202
    assert health() == {"last_timestamp": 12.5, "frames": 3}
    check_sites_frames_and_metrics(srv)  # on these frames (a test of its own may run elsewhere)


def test_oversized_body_is_413(srv):
    c = srv.client(INGEST)
    big = ndjson([frame(1000.0 + k * 0.1) for k in range(4000)])
    assert len(big) > 200_000
    r = c.post("/api/v1/sites/a/frames", content=big, headers=NDJSON)
    assert r.status_code == 413
    # streamed without a length: refused too
    r = c.post(
        "/api/v1/sites/a/frames", content=iter([big[:150_000], big[150_000:]]), headers=NDJSON
    )
    assert r.status_code == 413


def test_full_queue_is_503(srv):
    """A body larger than the site's whole queue (400 frames) can never fit: 503."""
    c = srv.client(INGEST)
    body = ndjson([frame(5000.0 + k * 0.1) for k in range(401)])
    assert len(body) < 200_000
    r = c.post("/api/v1/sites/a/frames", content=body, headers=NDJSON)
    assert r.status_code == 503 and "retry" in r.json()["error"]


def test_events_filters_and_one_event(srv, scenarios):
    frames = [f for f in frames_of(scenarios["synth"]) if f["timestamp"] < 40]
    frames = [{**f, "timestamp": 20_000 + f["timestamp"]} for f in frames]
    post_all(srv.client(INGEST), "a", frames)
    op = srv.client(OPERATOR)
    wait_for(
        lambda: any(e["type"] == "breakdown" for e in op.get("/api/v1/events").json()["events"])
    )
    events = op.get("/api/v1/events", params={"site": "a"}).json()["events"]
    assert events and all(e["site"] == "a" for e in events)
    types = {e["type"] for e in events}
    assert {"wrong_way", "standing_shoulder", "breakdown"} <= types
    ww = op.get("/api/v1/events", params={"type": "wrong_way"}).json()["events"]
    assert [e["type"] for e in ww] == ["wrong_way"] * len(ww) and ww
    withdrawn = op.get("/api/v1/events", params={"status": "withdrawn"}).json()["events"]
    assert all(e["status"] == "withdrawn" for e in withdrawn)
    one = op.get(f"/api/v1/events/{ww[0]['id']}").json()
    assert one == ww[0]
    assert one["version"] >= 1 and one["updated_at"].endswith("Z")
    later = op.get("/api/v1/events", params={"since": "2999-01-01T00:00:00Z"}).json()["events"]
    assert later == []
    assert op.get("/api/v1/events", params={"since": "yesterday"}).status_code == 400
    assert op.get("/api/v1/events", params={"type": "ufo"}).status_code == 400
    assert op.get("/api/v1/events", params={"site": "nope"}).status_code == 404
    # history: one version per change, oldest first; deliveries: no sinks configured
    hist = op.get(f"/api/v1/events/{ww[0]['id']}/history").json()["history"]
    assert [h["version"] for h in hist] == list(range(1, len(hist) + 1))
    assert hist[0]["change"] == "confirmed"
    assert op.get(f"/api/v1/events/{ww[0]['id']}/deliveries").json() == {"deliveries": []}
    # operator actions: a new version each; a transition not allowed is 409
    eid = ww[0]["id"]
    r = op.post(f"/api/v1/events/{eid}/acknowledge", json={"note": "n" * 1_000_000})
    assert r.status_code == 413  # over the body limit of 200,000 bytes
    r = op.post(f"/api/v1/events/{eid}/acknowledge", json={"note": "n" * 2001})
    assert r.status_code == 400 and "2001 characters (at most 2000)" in r.json()["error"]
    assert op.get(f"/api/v1/events/{eid}").json()["version"] == one["version"]  # nothing changed
    r = op.post(f"/api/v1/events/{eid}/acknowledge", json={"note": "seen on camera 2"})
    assert r.status_code == 200
    ack = r.json()
    assert ack["version"] == one["version"] + 1
    assert (
        ack["operator"]["state"] == "acknowledged" and ack["operator"]["note"] == "seen on camera 2"
    )
    assert op.post(f"/api/v1/events/{eid}/close").json()["operator"]["state"] == "closed"
    assert op.post(f"/api/v1/events/{eid}/acknowledge").status_code == 409
    assert op.post("/api/v1/events/nope/close").status_code == 404
    changes = [h["change"] for h in op.get(f"/api/v1/events/{eid}/history").json()["history"]]
    assert changes[-2:] == ["acknowledged", "closed"]
    # the evidence bundle: the event as it stands, its versions, the frames around it
    import io
    import zipfile

    r = op.get(f"/api/v1/events/{eid}/bundle")
    assert r.status_code == 200 and r.headers["content-type"] == "application/zip"
    assert f"roadwatch-wrong_way-{eid}.zip" in r.headers["content-disposition"]
    z = zipfile.ZipFile(io.BytesIO(r.content))
    assert set(z.namelist()) == {
        "README.txt", "event.json", "history.json", "deliveries.json", "lanes.geojson",
        "frames.jsonl", "figures/birdseye.png", "figures/traces.png",
    }  # fmt: skip
    for name in ("birdseye", "traces"):  # real pictures (the report extra is installed here)
        png = z.read(f"figures/{name}.png")
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5_000
    assert "figures/traces.png" in z.read("README.txt").decode()
    ev = orjson.loads(z.read("event.json"))
    assert ev == op.get(f"/api/v1/events/{eid}").json()
    assert [h["change"] for h in orjson.loads(z.read("history.json"))][-2:] == [
        "acknowledged",
        "closed",
    ]
    start, end = ev["start_time"] - 10.0, min(ev["end_time"] + 10.0, ev["start_time"] + 590.0)
    want = []
    t = start
    while t <= end:  # the frames endpoint serves at most 120 s at a time
        hi = min(end, t + 100.0)
        want += op.get(f"/api/v1/sites/{ev['site']}/frames", params={"start": t, "end": hi}).json()[
            "frames"
        ]
        t = hi + 1e-6
    got = [orjson.loads(ln) for ln in z.read("frames.jsonl").splitlines()]
    assert got == want and got
    assert orjson.loads(z.read("lanes.geojson"))["type"] == "FeatureCollection"
    assert op.get("/api/v1/events/nope/bundle").status_code == 404
    assert srv.client(INGEST).get(f"/api/v1/events/{eid}/bundle").status_code == 403


def check_sites_frames_and_metrics(srv):
    op = srv.client(OPERATOR)
    sites = op.get("/api/v1/sites").json()["sites"]
    assert sites["a"]["lanes"]["type"] == "FeatureCollection"
    assert sites["b"]["frames"] >= 3 and sites["b"]["georef"] is None
    got = op.get("/api/v1/sites/b/frames", params={"start": 10.0, "end": 10.1}).json()["frames"]
    assert [f["timestamp"] for f in got] == [10.0, 10.1]
    assert got[0]["objects"][0] == {"track_id": "1", "x": 100.0, "y": 5.375}
    assert op.get("/api/v1/sites/b/frames", params={"start": 0, "end": 500}).status_code == 400
    text = op.get("/metrics").text
    assert 'roadwatch_frames_accepted_total{site="b"} 3.0' in text
    assert 'roadwatch_frames_refused_total{site="b",status="409"}' in text
    assert not math.isnan(
        float(text.split('roadwatch_frames_accepted_total{site="b"}')[1].split()[0])
    )


def test_dashboard_static_files(srv):
    r = httpx.get(srv.url + "/")
    assert r.status_code == 200 and "<html" in r.text.lower()


def test_websocket_ingest(srv):
    from websockets.exceptions import InvalidStatus
    from websockets.sync.client import connect

    url = srv.url.replace("http://", "ws://") + "/api/v1/sites/b/ws"
    with connect(url, additional_headers={"Authorization": f"Bearer {INGEST}"}) as ws:
        ws.send(ndjson([frame(30.0), frame(30.1)]).decode())
        assert orjson.loads(ws.recv(10)) == {"accepted": 2}
        ws.send(orjson.dumps(frame(30.1)).decode())
        reply = orjson.loads(ws.recv(10))
        assert reply["status"] == 409 and "timestamp" in reply["error"]
        ws.send(orjson.dumps(frame(31.0, y="north")).decode())
        reply = orjson.loads(ws.recv(10))
        assert reply["status"] == 400 and "objects[0].y" in reply["error"]
        ws.send(orjson.dumps(frame(31.0)).decode())
        assert orjson.loads(ws.recv(10)) == {"accepted": 1}
    assert httpx.get(srv.url + "/api/v1/health").json()["sites"]["b"]["last_timestamp"] == 31.0
    for token in (None, OPERATOR):
        headers = {} if token is None else {"Authorization": f"Bearer {token}"}
        with pytest.raises(InvalidStatus), connect(url, additional_headers=headers):
            pass


def test_live_frames(srv):
    c = srv.client(INGEST)
    body = {
        "timestamp": 40.0,
        "objects": [{"track_id": "7", "x": 100.0, "y": 5.375, "vx": 3.0, "vy": 4.0}],
    }
    assert c.post("/api/v1/sites/b/frames", content=orjson.dumps(body)).status_code == 202
    op = srv.client(OPERATOR)
    assert op.get("/api/v1/sites/b/live", params={"rate": 99}).status_code == 400
    with op.stream("GET", "/api/v1/sites/b/live", params={"rate": 5}) as r:
        lines = r.iter_lines()
        assert next(lines) == "event: frame"
        data = orjson.loads(next(lines)[6:])
    assert data["site"] == "b" and data["timestamp"] == 40.0
    (obj,) = data["objects"]
    assert obj["speed"] == 5.0 and obj["lane_id"] == "1" and obj["class"] == "CAR"


def test_full_store_is_507_and_loses_nothing(server_factory, scenarios, tmp_path):
    lanes = scenarios["synth"] / "lanes.geojson"
    toml = tmp_path / "full.toml"
    toml.write_text("[service]\nstore_max_bytes = 262144\n")
    srv = server_factory(["--site", f"f={lanes}", "--config", str(toml)], data=tmp_path / "d")
    c = srv.client()
    objs = [{"track_id": f"v{i}", "x": 10.0 + 20 * i, "y": 5.375} for i in range(40)]
    accepted, t, r = 0, 0.0, None
    for _ in range(200):
        body = ndjson([{"timestamp": t + 0.1 * k, "objects": objs} for k in range(64)])
        r = c.post("/api/v1/sites/f/frames", content=body, headers=NDJSON)
        if r.status_code != 202:
            break
        accepted += 64
        t += 6.4
    assert r is not None and r.status_code == 507, r.text
    assert "store is full" in r.json()["error"] and "\n" not in r.json()["error"]
    assert accepted > 0
    health = c.get("/api/v1/health").json()
    assert health["sites"]["f"]["frames"] == accepted  # the refused body is not counted
