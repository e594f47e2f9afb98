"""The operator dashboard in a real browser under load (issue 24's targets).

Usage: ``.venv/bin/python benchmarks/dashboard.py [--sites 20] [--vehicles 40] [--hz 10]
[--seconds 10]``. Starts ``roadwatch serve`` with ``--sites`` sites (straight roads, every other
one georeferenced, so the network map shows half of them), opens the dashboard in Debian's
chromium (Playwright, headless), measures the first contentful paint of the page (navigation ->
paint), logs in, selects the first site and streams ``--vehicles`` vehicles at ``--hz`` to it for
``--seconds`` while every other site gets a frame per second (the health table and the network
map keep changing). Prints the page's median and 95th-percentile draw time per display frame and
the median interval between frames, against the targets: frame time <= 16 ms, first paint <=
500 ms. Needs the ``serve`` extra, playwright and ``/usr/bin/chromium``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import threading
import time
from pathlib import Path

import httpx
import orjson

from roadwatch.io.lanes import write_lanes
from roadwatch.pipeline.synthetic import free_flow
from roadwatch.road.georef import Georeference
from roadwatch.road.lanes import LaneMap, straight_road
from roadwatch.service.replay import frame_bodies

sys.path.insert(0, str(Path(__file__).resolve().parent))
from serve import start_server

CHROMIUM = "/usr/bin/chromium"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--no-first-run"]  # fmt: skip
TOKEN = "bench-operator"
FRAME_TARGET_MS = 16.0
PAINT_TARGET_MS = 500.0


def feed(url: str, site: str, bodies: list[bytes], hz: float, stop: threading.Event) -> None:
    """Post ``bodies`` to ``site`` at ``hz`` until done or stopped."""
    with httpx.Client(base_url=url, headers={"Authorization": f"Bearer {TOKEN}"}) as c:
        t0 = time.monotonic()
        for k, body in enumerate(bodies):
            if stop.is_set():
                return
            wait = t0 + k / hz - time.monotonic()
            if wait > 0 and stop.wait(wait):
                return
            c.post(f"/api/v1/sites/{site}/frames", content=body)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sites", type=int, default=20)
    ap.add_argument("--vehicles", type=int, default=40)
    ap.add_argument("--hz", type=float, default=10.0)
    ap.add_argument("--seconds", type=float, default=10.0)
    a = ap.parse_args()
    from playwright.sync_api import sync_playwright

    tmp = Path(tempfile.mkdtemp(prefix="rw-dash-"))
    road = straight_road()
    args = []
    for i in range(a.sites):
        ref = Georeference.local(48.2 + 0.02 * i, 11.6 + 0.01 * (i % 4)) if i % 2 == 0 else None
        lanes = write_lanes(LaneMap(road.lanes, georef=ref), tmp / f"s{i}.geojson")
        args += ["--site", f"s{i}={lanes}"]
    tokens = {"ROADWATCH_OPERATOR_TOKEN": TOKEN, "ROADWATCH_INGEST_TOKEN": TOKEN}
    proc, port = start_server(args, tmp, tokens)
    url = f"http://127.0.0.1:{port}"
    stop = threading.Event()
    try:
        rec = free_flow(a.seconds + 5, a.hz, a.vehicles, noise_m=0.15, seed=3)
        busy = [orjson.dumps(b) for b in frame_bodies(rec)]
        quiet = busy[:: int(a.hz)]
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=FLAGS)
            page = browser.new_page(viewport={"width": 1920, "height": 1080})
            page.goto(url + "/")
            paint = page.evaluate(
                "new Promise(r => new PerformanceObserver((l, o) => { o.disconnect(); "
                "r(l.getEntries()[0].startTime); }).observe({type: 'paint', buffered: true}))"
            )
            page.fill("#token", TOKEN)
            page.click("#login-button")
            page.wait_for_selector("#app:not([hidden])")
            page.select_option("#site", "s0")
            feeders = [threading.Thread(target=feed, args=(url, "s0", busy, a.hz, stop))]
            feeders += [
                threading.Thread(target=feed, args=(url, f"s{i}", quiet, 1.0, stop))
                for i in range(1, a.sites)
            ]
            for f in feeders:
                f.start()
            time.sleep(2.0)  # the stream is flowing: start measuring afresh
            page.evaluate("window.roadwatchDashboard.resetPerf()")
            time.sleep(a.seconds)
            perf = page.evaluate("window.roadwatchDashboard.stats().perf")
            sites_drawn = page.get_attribute("#network", "data-sites") or ""
            browser.close()
            stop.set()
            for f in feeders:
                f.join(5)
    finally:
        stop.set()
        proc.terminate()
        proc.wait(30)
    med, p95, n = perf["drawMs"], perf["drawP95Ms"], perf["samples"]
    print(f"{a.sites} sites ({len(sites_drawn.split(',')) if sites_drawn else 0} on the network "
          f"map), {a.vehicles} vehicles at {a.hz:g} updates/s on the selected one, "
          f"{a.seconds:g} s measured, 1920x1080")  # fmt: skip
    print(f"first contentful paint {paint:.0f} ms (target {PAINT_TARGET_MS:g} ms, ratio "
          f"{paint / PAINT_TARGET_MS:.2f})")  # fmt: skip
    print(f"draw per display frame: median {med:.2f} ms, p95 {p95:.2f} ms over {n} "
          f"frames (target {FRAME_TARGET_MS:g} ms, ratio {p95 / FRAME_TARGET_MS:.2f}); median "
          f"interval between frames {perf['gapMs']:.1f} ms")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
