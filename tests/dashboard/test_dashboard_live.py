"""The dashboard against a real ``roadwatch serve`` process on a free loopback port, in Debian's
chromium: log in, see the replayed scenario's vehicles move, see its accident in the list within
1 s of the frame that raised it, open its page, acknowledge, reload: still acknowledged; no
console errors; screenshots in ``.ci/out/``. Also prints the page's median frame time at 40
vehicles and 10 updates per second (a measurement, not an assertion)."""

from __future__ import annotations

import datetime as dt
import importlib.util
import json
import math
import os
import socket
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest

from roadwatch.io.lanes import write_lanes
from roadwatch.pipeline.synthetic import free_flow
from roadwatch.recording import Recording
from roadwatch.road.lanes import straight_road

if importlib.util.find_spec("roadwatch.service") is None:
    pytest.skip("roadwatch serve is not installed", allow_module_level=True)

EXAMPLE = Path(__file__).resolve().parents[2] / "src" / "roadwatch" / "examples" / "demo"
INGEST, OPERATOR = "ingest-secret", "operator-secret"
START_TIMEOUT_S = 90.0
#: s of the example posted in one go before the live part, and the live part (at its own pace).
BULK = (0.0, 72.0)
LIVE = (72.0, 82.0)
#: the benchmark: free flow with this many vehicles at this rate, for this long.
BENCH_VEHICLES, BENCH_HZ, BENCH_S = 40, 10.0, 6.0
APPEAR_WITHIN_S = 1.0


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def frames_of(rec: Recording) -> list[dict]:
    """The recording as ingest frames (contract section 5), in time order."""
    cols = {c: rec.column(c) for c in ("x", "y", "yaw", "length", "width")}
    ids, classes = rec.track_id, rec.class_name
    out = []
    for _, t, rows in rec.iter_frames():
        objs = []
        for r in rows.tolist():
            o = {"track_id": str(ids[r]), "class": str(classes[r])}
            for c, v in cols.items():
                if math.isfinite(v[r]):
                    o[c] = float(v[r])
            objs.append(o)
        out.append({"timestamp": round(float(t), 6), "objects": objs})
    return out


class Service:
    def __init__(self, tmp: Path, sites: dict[str, Path]) -> None:
        self.url = f"http://127.0.0.1:{_free_port()}"
        env = {**os.environ, "ROADWATCH_INGEST_TOKEN": INGEST, "ROADWATCH_OPERATOR_TOKEN": OPERATOR}
        cmd = [sys.executable, "-m", "roadwatch", "serve", "--data", str(tmp / "data")]
        cmd += ["--port", self.url.rsplit(":", 1)[1]]
        for sid, lanes in sites.items():
            cmd += ["--site", f"{sid}={lanes}"]
        self.log = tmp / "serve.log"
        with self.log.open("wb") as log:
            self.proc = subprocess.Popen(cmd, env=env, stdout=log, stderr=log)
        deadline = time.monotonic() + START_TIMEOUT_S
        while time.monotonic() < deadline:
            assert self.proc.poll() is None, self.log.read_text()
            try:
                with urllib.request.urlopen(self.url + "/api/v1/health", timeout=1) as r:
                    if r.status == 200:
                        return
            except OSError:
                time.sleep(0.1)
        raise AssertionError(f"no health: {self.log.read_text()}")

    def request(
        self,
        method: str,
        path: str,
        body: bytes | None = None,
        token: str = OPERATOR,
        ctype: str = "application/json",
    ):
        req = urllib.request.Request(self.url + path, data=body, method=method)
        req.add_header("Authorization", f"Bearer {token}")
        if body is not None:
            req.add_header("Content-Type", ctype)
        with urllib.request.urlopen(req, timeout=30) as r:
            return json.loads(r.read() or b"null")

    def post(self, site: str, frames: list[dict]) -> None:
        body = b"\n".join(json.dumps(f).encode() for f in frames)
        while True:
            try:
                self.request(
                    "POST", f"/api/v1/sites/{site}/frames", body, INGEST, "application/x-ndjson"
                )
                return
            except urllib.error.HTTPError as err:
                if err.code != 503:
                    raise AssertionError(err.read().decode()) from None
                time.sleep(0.05)

    def stop(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(10)


def play(svc: Service, site: str, frames: list[dict], hz: float, posted: dict[float, float]):
    """Post frames one by one at ``hz`` in a thread; ``posted[timestamp]`` = wall ms before."""

    def run() -> None:
        t0 = time.monotonic()
        for k, f in enumerate(frames):
            wait = t0 + k / hz - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            posted[f["timestamp"]] = time.time() * 1000.0
            svc.post(site, [f])

    th = threading.Thread(target=run, daemon=True)
    th.start()
    return th


@pytest.fixture
def service(tmp_path):
    bench_lanes = tmp_path / "bench.geojson"
    write_lanes(straight_road(), bench_lanes)
    svc = Service(tmp_path, {"demo": EXAMPLE / "lanes.geojson", "bench": bench_lanes})
    yield svc
    svc.stop()


def test_live_dashboard_end_to_end(service, page, screenshots):
    from roadwatch.io.inputs import read_recording

    rec = read_recording(EXAMPLE / "tracks.parquet")
    frames = frames_of(rec)
    bulk = [f for f in frames if BULK[0] <= f["timestamp"] < BULK[1]]
    live = [f for f in frames if LIVE[0] <= f["timestamp"] < LIVE[1]]
    for k in range(0, len(bulk), 100):
        service.post("demo", bulk[k : k + 100])

    page.goto(service.url + "/")
    fcp = page.evaluate(
        "new Promise(r => new PerformanceObserver((l, o) => { o.disconnect(); "
        "r(l.getEntries()[0].startTime); }).observe({type: 'paint', buffered: true}))"
    )
    print(f"\nfirst paint of the dashboard {fcp:.0f} ms after navigation (target <= 1000 ms)")
    assert "operator-secret" not in page.url
    page.fill("#token", INGEST)  # a token of the wrong role is refused, the page says so
    page.click("#login-button")
    page.wait_for_selector("#login-error:text('token refused')")
    refused = list(page.console_log.errors)  # the browser logs the 403 response itself
    assert all("403" in e for e in refused)
    page.fill("#token", OPERATOR)
    page.click("#login-button")
    page.wait_for_selector("#app:not([hidden])")
    assert "operator-secret" not in page.url
    # the service has processed the bulk: its live view shows the last bulk frame
    page.wait_for_function(
        f"window.roadwatchDashboard.stats().timestamp >= {bulk[-1]['timestamp']}", timeout=60_000
    )

    posted: dict[float, float] = {}
    player = play(service, "demo", live, 10.0, posted)
    # vehicles move: a track's drawn position changes between two looks half a second apart
    page.wait_for_function(f"window.roadwatchDashboard.stats().timestamp >= {LIVE[0]}")
    before = dict((t, (x, y)) for t, x, y in page.evaluate("window.roadwatchDashboard.positions()"))
    page.wait_for_timeout(500)
    after = dict((t, (x, y)) for t, x, y in page.evaluate("window.roadwatchDashboard.positions()"))
    moved = [t for t in before.keys() & after.keys() if abs(after[t][0] - before[t][0]) > 1.0]
    assert len(moved) >= 3, (before, after)

    assert not page.query_selector("#incidents tr[data-type=accident]")  # not before the crash
    row = page.wait_for_selector("#incidents tr[data-type=accident]", timeout=20_000)
    assert row.get_attribute("data-status") in ("candidate", "confirmed")
    eid = row.get_attribute("data-id")
    seen_ms = page.evaluate(f"window.roadwatchDashboard.firstSeen({json.dumps(eid)})")
    first = service.request("GET", f"/api/v1/events/{eid}/history")["history"][0]
    # the data time of the frame that raised the first version (a candidate, or confirmed)
    raised = first["candidate_time"] if first["status"] == "candidate" else first["detected_time"]
    stamp = min(t for t in posted if t >= raised - 1e-6)
    delay_s = (seen_ms - posted[stamp]) / 1000.0
    print(
        f"\naccident raised at data time {raised:.2f} s; shown {delay_s:.3f} s after its frame was posted"
    )
    assert delay_s <= APPEAR_WITHIN_S
    player.join()
    assert page.is_visible("#banner")
    assert row.get_attribute("data-life") == "open"
    # the health table counts each site's open incidents by type
    open_demo = page.text_content("#health tr[data-site=demo] td:last-child")
    assert "accident" in open_demo, open_demo
    assert page.text_content("#health tr[data-site=bench] td:last-child") == "-"
    # the traffic panel: per lane over the last hour, as GET …/traffic gives it
    page.select_option("#site", "demo")  # (re)selecting a site fetches its figures now
    page.wait_for_selector("#traffic tbody tr", timeout=20_000)
    shown = page.eval_on_selector_all(
        "#traffic tbody tr", "rows => rows.map(r => [...r.cells].map(c => c.textContent))"
    )
    doc = service.request("GET", "/api/v1/sites/demo/traffic?minutes=60")  # later: as many or more
    later = {}
    for r in doc["traffic"]:
        later[r["lane_id"]] = later.get(r["lane_id"], 0) + r["vehicles"]
    for c in doc["conflicts"]:
        later.setdefault(c["lane_id"], 0)
    assert shown and {row[0] for row in shown} <= set(later)
    for lane, n, *_ in shown:
        assert int(n) <= later[lane]
    page.screenshot(path=str(screenshots / "dashboard.png"))
    # at 1280 x 800 the whole incident list is in the window: no column off screen
    page.set_viewport_size({"width": 1280, "height": 800})
    page.wait_for_timeout(200)
    box = page.eval_on_selector(
        "#incidents", "t => [t.getBoundingClientRect().right, t.scrollWidth, t.clientWidth]"
    )
    assert box[0] <= 1280 and box[1] <= box[2] + 1, box
    last = page.eval_on_selector("#incidents th:last-child", "h => h.getBoundingClientRect().right")
    assert last <= 1280
    page.screenshot(path=str(screenshots / "dashboard-1280.png"))
    for width, height in ((1280, 720), (1920, 1080)):  # no horizontal scroll, nothing outside
        page.set_viewport_size({"width": width, "height": height})
        page.wait_for_timeout(200)
        over = page.evaluate(
            """() => [document.documentElement.scrollWidth, innerWidth,
                [...document.querySelectorAll('#app *')].filter(e => e.offsetParent !== null
                  && e.getBoundingClientRect().right > innerWidth + 1).map(e => e.id || e.tagName)]"""
        )
        assert over[0] <= over[1] and over[2] == [], (width, over)
        page.screenshot(path=str(screenshots / f"dashboard-{width}x{height}.png"))
    page.set_viewport_size({"width": 1400, "height": 900})

    page.click(f"#incidents tr[data-id={json.dumps(eid)}]")
    page.wait_for_selector("#inc-title[data-status]")
    assert page.text_content("#inc-title").startswith("accident")
    page.wait_for_function("document.querySelector('#replay-time').textContent.includes('/')")
    n_replay = int(page.text_content("#replay-time").split("/")[-1].rstrip(")"))
    assert n_replay > 50  # 8 s before the start at 10 Hz, and more
    page.fill("#note", "crew informed")
    page.keyboard.press("a")  # typed into the note: no action
    assert page.input_value("#note") == "crew informeda"
    page.fill("#note", "crew informed")
    page.click("#inc-title")  # out of the note: the key acknowledges
    page.keyboard.press("a")
    page.wait_for_selector("#inc-title[data-status=acknowledged]")
    page.click("#theme")  # the control-room theme
    assert page.evaluate("document.body.classList.contains('dark')")
    bg = page.evaluate("getComputedStyle(document.body).backgroundColor")
    assert bg == "rgb(15, 20, 25)", bg
    page.screenshot(path=str(screenshots / "incident.png"), full_page=True)
    with page.expect_download() as dl:  # the evidence bundle, saved by the browser
        page.click("#export")
    saved = dl.value.path()
    import zipfile

    with zipfile.ZipFile(saved) as z:
        assert json.loads(z.read("event.json"))["id"] == eid and z.read("frames.jsonl")
    assert dl.value.suggested_filename == f"roadwatch-accident-{eid}.zip"
    page.reload()
    page.wait_for_selector("#inc-title[data-status=acknowledged]", timeout=15_000)
    assert "crew informed" in page.text_content("#inc-facts")
    changes = page.eval_on_selector_all(
        "#inc-history tbody tr td:nth-child(2)", "els => els.map(e => e.textContent)"
    )
    assert changes[-1] == "acknowledged"
    # the timeline: every version in time order, the acknowledgement with its note last of them
    items = page.eval_on_selector_all(
        "#inc-timeline li", "els => els.map(e => [e.dataset.kind, e.textContent])"
    )
    versions = [text for kind, text in items if kind != "delivery"]
    assert len(versions) == len(changes) and "acknowledged" in versions[-1]
    assert '"crew informed"' in versions[-1]
    stamps = [text.split(" · ")[0] for _, text in items]
    assert stamps == sorted(stamps)
    # the time from the first version to the acknowledgement, from the history's wall times
    hist = service.request("GET", f"/api/v1/events/{eid}/history")["history"]
    iso = [dt.datetime.fromisoformat(h["updated_at"].replace("Z", "+00:00")) for h in hist]
    ack = next(i for i, h in zip(iso, hist, strict=True) if h["change"] == "acknowledged")
    want = (ack - iso[0]).total_seconds()
    got = float(page.get_attribute("#inc-times", "data-ack-s"))
    assert got == pytest.approx(want, abs=1e-3)
    assert "acknowledged after" in page.text_content("#inc-times")
    # an open incident's duration runs on the site's clock (here: its last frame)
    now = service.request("GET", "/api/v1/health")["sites"]["demo"]["last_timestamp"]
    ev_now = service.request("GET", f"/api/v1/events/{eid}")
    facts = page.text_content("#inc-facts")
    assert ev_now["active"]  # the stream goes on: the wreck still stands
    lasted = float(facts.split("lasted ")[1].split(" s")[0])
    assert lasted == pytest.approx(now - ev_now["start_time"], abs=1.0)
    assert service.request("GET", f"/api/v1/events/{eid}")["operator"]["state"] == "acknowledged"
    # the stream ends: every incident without an operator's state reads "ended", faded
    service.request("POST", "/api/v1/sites/demo/end", b"", INGEST)
    page.goto(service.url + "/#/")
    page.wait_for_selector("#app:not([hidden])")
    ended = page.wait_for_selector("#incidents tr[data-life=ended]", timeout=20_000)
    assert ended.text_content().startswith("ended") and "lasted" in ended.text_content()
    assert "ended" in (ended.get_attribute("class") or "")
    assert not page.query_selector("#incidents tr[data-life=open]")
    acked = page.query_selector(f"#incidents tr[data-id={json.dumps(eid)}]")
    assert acked.get_attribute("data-life") == "acknowledged"
    # filters: by state, then by type as well
    every = page.eval_on_selector_all(
        "#incidents tbody tr", "rs => rs.map(r => [r.dataset.life, r.dataset.type])"
    )
    page.select_option("#f-life", "ended")
    lives = page.eval_on_selector_all("#incidents tbody tr", "rs => rs.map(r => r.dataset.life)")
    assert lives == ["ended"] * sum(1 for life, _ in every if life == "ended")
    page.select_option("#f-life", "")
    page.select_option("#f-type", "accident")
    types = page.eval_on_selector_all("#incidents tbody tr", "rs => rs.map(r => r.dataset.type)")
    assert types == ["accident"] * sum(1 for _, t in every if t == "accident") and types
    page.select_option("#f-type", "")

    # the frame-time measurement: 40 vehicles at 10 updates per second on the second site
    page.goto(service.url + "/#/")
    page.wait_for_selector("#app:not([hidden])")
    page.select_option("#site", "bench")
    bench = frames_of(free_flow(BENCH_S, BENCH_HZ, BENCH_VEHICLES, noise_m=0.15, seed=3))
    play(service, "bench", bench, BENCH_HZ, {}).join()
    perf = page.evaluate("window.roadwatchDashboard.stats().perf")
    print(
        f"dashboard at {BENCH_VEHICLES} vehicles, {BENCH_HZ:g} updates/s: median draw "
        f"{perf['drawMs']:.2f} ms per frame, median interval between frames {perf['gapMs']:.1f} ms "
        f"({perf['samples']} frames; target median frame time <= 16 ms)"
    )
    assert page.console_log.errors[len(refused) :] == []


def test_network_map_places_the_georeferenced_sites(tmp_path, page, screenshots):
    from roadwatch.road.georef import Georeference
    from roadwatch.road.lanes import LaneMap

    road = straight_road()
    sites = {}
    for sid, (lat, lon) in {"south": (48.240, 11.640), "north": (48.300, 11.620)}.items():
        sites[sid] = write_lanes(
            LaneMap(road.lanes, georef=Georeference.local(lat, lon)), tmp_path / f"{sid}.geojson"
        )
    sites["plain"] = write_lanes(road, tmp_path / "plain.geojson")  # no georeference
    svc = Service(tmp_path, sites)
    try:
        doc = svc.request("GET", "/api/v1/sites")["sites"]
        assert doc["plain"]["outline"] is None
        # the outline is the lanes' centre lines in WGS84: lane 1 of "north" starts at its
        # origin's longitude, 5.375 m north of it (1 deg of latitude is about 111.2 km)
        start = doc["north"]["outline"][0][0]
        x0, y0 = road.lanes[0].xy[0]
        assert start[1] == pytest.approx(11.62, abs=1e-6 + abs(x0) / 74_000)
        assert start[0] == pytest.approx(48.30 + y0 / 111_200, abs=2e-6)
        page.set_viewport_size({"width": 1280, "height": 720})
        page.goto(svc.url + "/")
        page.fill("#token", OPERATOR)
        page.click("#login-button")
        net = page.wait_for_selector("#network:not([hidden])")
        page.wait_for_function("document.querySelector('#network').dataset.marks")
        assert net.get_attribute("data-sites") == "north,south"  # "plain" has no place
        marks = json.loads(net.get_attribute("data-marks"))
        box = net.bounding_box()
        # north lies north of south: drawn above it (canvas y grows downward)
        assert marks["north"][1] < marks["south"][1]
        page.mouse.click(box["x"] + marks["north"][0], box["y"] + marks["north"][1])
        page.wait_for_function("document.querySelector('#site').value === 'north'")
        overflow = page.evaluate("document.documentElement.scrollWidth > window.innerWidth")
        assert not overflow
        page.screenshot(path=str(screenshots / "dashboard-network.png"))
        assert not page.console_log.errors
    finally:
        svc.stop()


def test_a_suppressed_accident_is_listed_held_and_raises_no_alarm(tmp_path, page, screenshots):
    from roadwatch.io.inputs import read_recording

    svc = Service(tmp_path, {"demo": EXAMPLE / "lanes.geojson"})
    try:
        rules = {"suppress": [{"type": "accident", "until": "2999-01-01T00:00:00Z",
                               "reason": "drill"}]}  # fmt: skip
        body = json.dumps({"rules": rules, "note": "exercise"}).encode()
        svc.request("PUT", "/api/v1/sites/demo/alert-rules", body)
        page.set_viewport_size({"width": 1280, "height": 720})
        page.goto(svc.url + "/")
        page.fill("#token", OPERATOR)
        page.click("#login-button")
        page.wait_for_selector("#app:not([hidden])")
        frames = frames_of(read_recording(EXAMPLE / "tracks.parquet"))
        for k in range(0, len(frames), 100):  # live, while the page listens
            svc.post("demo", frames[k : k + 100])
        held = "#incidents tr[data-type=accident][data-alert=held]"
        page.wait_for_selector("#incidents tr[data-type=accident]", timeout=60_000)
        # stored and listed, marked held, no banner and no flash for it (the list re-renders:
        # look the row up again each time)
        page.wait_for_selector(held)
        assert "alert held: drill" in page.get_attribute(f"{held} td", "title")
        assert page.is_hidden("#banner")
        assert "new" not in (page.get_attribute(held, "class") or "")
        page.click(held)
        page.wait_for_selector("#incident-view:not([hidden])")
        page.wait_for_selector("text=held: drill")
        assert "alertheld: drill" in page.text_content("#inc-facts").replace("\n", "")
        page.screenshot(path=str(screenshots / "dashboard-suppressed.png"))
        assert not page.console_log.errors
    finally:
        svc.stop()
