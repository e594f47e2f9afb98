"""The hybrid, live: camera images into a real server, candidates verified as ``roadwatch
detect --images`` verifies them (real JPEGs rendered from the bundled example, the shipped
model)."""

from __future__ import annotations

import datetime as dt
import io
import json
from pathlib import Path

import numpy as np
import pytest
from service_helpers import detect_stream_images, frames_of, post_all, wait_for

from roadwatch.errors import InputError
from roadwatch.service.cameras import ImageRing, WindowImages, check_jpeg
from roadwatch.service.replay import DEMO_DIR

pytest.importorskip("onnxruntime")
INGEST, OPERATOR = "ingest-cam-1", "operator-cam-2"
TOKENS = {"ROADWATCH_INGEST_TOKEN": INGEST, "ROADWATCH_OPERATOR_TOKEN": OPERATOR}
#: The bundled example's accident: raised by the rules at 75.6 s at x = 1090.5 m, y = 12.87 m.
ACCIDENT_T, ACCIDENT_X, ACCIDENT_Y = 75.6, 1090.5, 12.87


def jpeg(value: int = 128, size: tuple[int, int] = (32, 24)) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.new("RGB", size, (value, value, value)).save(buf, "JPEG")
    return buf.getvalue()


def test_ring_keeps_the_last_bytes_and_refuses_disorder():
    one = jpeg()
    ring = ImageRing(max_bytes=3 * len(one))
    for t in (1.0, 2.0, 3.0, 4.0):
        ring.add(t, one)
    assert len(ring) == 3 and ring.bytes == 3 * len(one)  # the image of 1.0 s was dropped
    assert [t for t, _ in ring.between(0.0, 10.0)] == [2.0, 3.0, 4.0]
    with pytest.raises(InputError, match="timestamp"):
        ring.add(4.0, one)
    with pytest.raises(InputError, match="does not fit"):
        ImageRing(max_bytes=10).add(1.0, one)


def test_window_images_map_to_the_nearest_frame_within_half_an_interval():
    times = np.array([10.0, 10.1, 10.2, 10.3])
    imgs = {"c": [(9.96, b"a"), (10.04, b"b"), (10.16, b"c"), (10.5, b"far")]}
    src = WindowImages({"c": object()}, imgs, times)
    # 9.96 and 10.04 are both 0.04 s from frame 0 (the first kept); 10.16 -> frame 2 (0.04 s
    # off); 10.5 is 0.2 s from 10.3, more than half the 0.1 s interval: left out
    assert src.frames("c").tolist() == [0, 2]
    assert src.n_images == 2


def claiming(data: bytes, width: int, height: int) -> bytes:
    """A JPEG whose frame header (SOF0) claims ``width`` x ``height`` px: the rest unchanged."""
    at = data.index(b"\xff\xc0") + 5  # marker, length (2), precision (1), then height, width
    return data[:at] + height.to_bytes(2, "big") + width.to_bytes(2, "big") + data[at + 4 :]


@pytest.mark.parametrize(
    ("width", "height", "message"),
    [(60000, 60000, "over the limit of 1000000 pixels"), (1001, 1000, "1001 x 1000 px")],
)
def test_check_jpeg(width, height, message):
    check_jpeg(jpeg(), 1_000_000)
    with pytest.raises(InputError, match="not a JPEG"):
        check_jpeg(b"\x89PNG....", 1_000_000)
    with pytest.raises(InputError, match="readable"):
        check_jpeg(jpeg()[:40], 1_000_000)
    with pytest.raises(InputError, match=message):
        check_jpeg(claiming(jpeg(), width, height), 1_000_000)


@pytest.fixture(scope="module")
def camera_images(tmp_path_factory) -> Path:
    """JPEGs of one gantry camera 50 m before the example's accident, 0.5 s before to 4 s
    after it (the verification window), in the ``--images`` layout with cameras.json."""
    from roadwatch.io.events import read_events
    from roadwatch.io.images import write_cameras_json
    from roadwatch.io.inputs import read_recording
    from roadwatch.io.lanes import read_lanes
    from roadwatch.vision.synth import SimulatedImages, gantry_cameras, wrecks_from_events

    out = tmp_path_factory.mktemp("images")
    rec = read_recording(DEMO_DIR / "tracks.parquet")
    cams = gantry_cameras([ACCIDENT_X - 50.0], ACCIDENT_Y, scale=0.5)
    src = SimulatedImages(
        rec,
        read_lanes(DEMO_DIR / "lanes.geojson"),
        cams,
        wrecks_from_events(read_events(DEMO_DIR / "truth.jsonl")),
    )
    write_cameras_json(cams, out / "cameras.json")
    (out / "gantry0").mkdir()
    times = rec.frame_times
    for k in np.flatnonzero((times >= ACCIDENT_T - 0.5) & (times <= ACCIDENT_T + 4.0)):
        buf = io.BytesIO()
        src.render("gantry0", int(k)).image.save(buf, "JPEG", quality=90)
        (out / "gantry0" / f"{int(k):06d}.jpg").write_bytes(buf.getvalue())
    (out / "times.json").write_text(
        json.dumps({str(int(k)): float(times[k]) for k in range(len(times))})
    )
    return out


def _config(tmp: Path, images: Path, service: str = "") -> Path:
    toml = tmp / "service.toml"
    toml.write_text(
        f"[service]\n{service}\n"
        f'[sites.demo]\nlanes = "{DEMO_DIR / "lanes.geojson"}"\n'
        f'cameras = "{images / "cameras.json"}"\n'
    )
    return toml


@pytest.mark.parametrize(
    "service",
    [
        "",  # the verdict 1 s of data time after the window, while frames still come
        "verdict_after_s = 1e6",  # still being worked out when the stream ends: applied then
    ],
    ids=["in-stream", "at-end"],
)
def test_live_hybrid_verdict_equals_detect_images(
    server_factory, tmp_path, camera_images, cli, service
):
    srv = server_factory(["--config", str(_config(tmp_path, camera_images, service))], env=TOKENS)
    ing, op = srv.client(INGEST), srv.client(OPERATOR)
    times = json.loads((camera_images / "times.json").read_text())
    paths = sorted((camera_images / "gantry0").glob("*.jpg"))
    for p in paths:
        t = times[str(int(p.stem))]
        r = ing.post(
            "/api/v1/sites/demo/cameras/gantry0/images",
            params={"timestamp": t},
            content=p.read_bytes(),
            headers={"Content-Type": "image/jpeg"},
        )
        assert r.status_code == 202, r.text
    assert r.json()["buffered"] == len(paths)
    post_all(ing, "demo", frames_of(DEMO_DIR))
    assert ing.post("/api/v1/sites/demo/end").status_code == 200
    acc = wait_for(
        lambda: [e for e in op.get("/api/v1/events", params={"type": "accident"}).json()["events"]]
    )
    assert len(acc) == 1
    live = acc[0]
    want = [
        e
        for e in detect_stream_images(cli, DEMO_DIR, camera_images, tmp_path / "d")
        if e["type"] == "accident"
    ]
    assert len(want) == 1
    want = want[0]
    assert live["sources"] == want["sources"] == ["rules", "vision"]
    assert live["status"] == want["status"] == "confirmed"
    assert live["detected_time"] == pytest.approx(want["detected_time"])
    assert live["confidence"] == pytest.approx(want["confidence"])
    lv, wv = live["details"]["vision"], want["details"]["vision"]
    for key in ("confirmed", "seen", "confidence"):
        assert lv[key] == wv[key], key
    for key in ("frames", "best_run"):
        assert lv["cameras"]["gantry0"][key] == wv["cameras"]["gantry0"][key], key
    assert live["details"]["cameras"] == ["gantry0"]
    assert live["details"]["images_in_window"] == len(paths)
    hist = op.get(f"/api/v1/events/{live['id']}/history").json()["history"]
    assert "vision" in hist[-1]["sources"]
    assert "roadwatch_verify_seconds_count" in op.get("/metrics").text


def test_image_endpoint_refuses_bad_input(server_factory, tmp_path, camera_images):
    srv = server_factory(["--config", str(_config(tmp_path, camera_images))], env=TOKENS)
    ing = srv.client(INGEST)
    url = "/api/v1/sites/demo/cameras/gantry0/images"

    def post(content=jpeg(), params=None, client=ing, path=url):
        return client.post(path, params=params or {"timestamp": 5.0}, content=content)

    assert post().status_code == 202
    assert post().status_code == 409  # not after the camera's last image
    assert post(params={"timestamp": 4.0}).status_code == 409
    r = post(params={"timestamp": "nan"})
    assert r.status_code == 400 and "timestamp" in r.json()["error"]
    assert post(params={"timestamp": "soon"}).status_code == 400
    assert ing.post(url, content=jpeg()).status_code == 400  # no timestamp at all
    r = post(content=b"GIF89a....", params={"timestamp": 6.0})
    assert r.status_code == 400 and "JPEG" in r.json()["error"]
    big = b"\xff\xd8\xff" + b"\0" * (4 * 1024 * 1024)
    assert post(content=big, params={"timestamp": 7.0}).status_code == 413
    r = post(content=claiming(jpeg(), 60000, 60000), params={"timestamp": 7.0})
    assert r.status_code == 400 and "pixels" in r.json()["error"]
    assert post(path="/api/v1/sites/demo/cameras/nope/images").status_code == 404
    assert post(client=srv.client("wrong")).status_code == 401
    assert post(client=srv.client(OPERATOR)).status_code == 403
    # the header works as the query does, and the refused ones left the buffer as it was
    r = ing.post(url, content=jpeg(), headers={"X-Roadwatch-Timestamp": "8.5"})
    assert r.status_code == 202 and r.json()["buffered"] == 2
    # the site's health tells each camera's images and when the last came (wall clock)
    cams = srv.client(OPERATOR).get("/api/v1/sites").json()["sites"]["demo"]["cameras"]
    assert cams["gantry0"]["images"] == 2
    last = dt.datetime.fromisoformat(cams["gantry0"]["last_image_at"].replace("Z", "+00:00"))
    assert abs((dt.datetime.now(dt.UTC) - last).total_seconds()) < 60
