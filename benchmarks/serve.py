"""The live service under load: many sites at 25 Hz with 40 vehicles each, fed over loopback
HTTP (one frame per request, paced in real time) to a real ``roadwatch serve`` process with a
webhook receiver, an SSE client and (when Mosquitto runs on 127.0.0.1:1883) MQTT.

Prints: frames/s accepted against frames/s offered; refused (503) requests; per site the lag
at the end (wall minus data clock: growing lag = not real time); p50/p99 of frame-in -> events
stored (the server's histogram, interpolated in its buckets) and of event stored -> delivered
per sink (SSE and webhook measured at the receiver from ``updated_at``; MQTT from the server's
histogram); server memory (RSS) at the start and the end of the feed and their ratio.

    .venv/bin/python benchmarks/serve.py [--sites 8] [--seconds 60] [--vehicles 40] [--hz 25]
        [--frames-per-body 1]
    .venv/bin/python benchmarks/serve.py --hybrid [--seconds 10]

``--frames-per-body N``: each request carries N consecutive frames (a JSON array), sent every
N / hz s, as a gateway that batches a camera's frames would. The server's CPU per frame is split
by stage (parse, log, detect, book, commit: its ``roadwatch_cpu_seconds`` counter, each the
thread's own CPU time) and the rest (HTTP, threads, dispatch, SSE).

``--hybrid``: the live hybrid instead — one site (the bundled example) with one gantry camera
at its accident; JPEGs rendered from the example (960 x 600) posted as fast as one keep-alive
connection takes them for ``--seconds`` (images/s, server CPU per image), then the example's
frames: the verifier's wall time per candidate (the server's histogram) and its verdict, and
frame-in -> stored p50/p99 of the frames around the candidate, sent one per request in real time
while the verifier runs (:data:`PACED_BEFORE_S`, :data:`PACED_S`).

Bounded in time: the feed runs ``--seconds`` (plus the start of the server).
"""

from __future__ import annotations

import argparse
import asyncio
import datetime as dt
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import ClassVar

import httpx
import numpy as np
import orjson
from _traffic import traffic

from roadwatch.io.lanes import write_lanes
from roadwatch.road.lanes import straight_road
from roadwatch.service.replay import frame_bodies

SAMPLE_EVERY_S = 1.0
#: s: ``--hybrid`` paces the example's frames in real time from this long before its accident ...
PACED_BEFORE_S = 2.0
#: ... for this long (the candidate, its image window and the verifier's run fall within).
PACED_S = 8.0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def iso_s(iso: str) -> float:
    return dt.datetime.fromisoformat(iso.replace("Z", "+00:00")).timestamp()


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def hist_buckets(text: str, name: str, label: str | None = None) -> dict[float, float]:
    """A Prometheus histogram's cumulative bucket counts by upper bound (s), summed over
    labels, optionally only those containing ``label``."""
    buckets: dict[float, float] = {}
    for line in text.splitlines():
        if not line.startswith(name + "_bucket{") or (label and label not in line):
            continue
        le = line.split('le="')[1].split('"')[0]
        bound = float("inf") if le == "+Inf" else float(le)
        buckets[bound] = buckets.get(bound, 0.0) + float(line.rsplit(" ", 1)[1])
    return buckets


def hist_quantiles(text: str, name: str, label: str | None, qs: tuple[float, ...]) -> list[float]:
    """Quantiles (s) from a Prometheus histogram's cumulative buckets (summed over labels,
    optionally only those containing ``label``), linearly interpolated within a bucket."""
    return bucket_quantiles(hist_buckets(text, name, label), qs)


def bucket_quantiles(buckets: dict[float, float], qs: tuple[float, ...]) -> list[float]:
    """Quantiles (s) of cumulative bucket counts, linearly interpolated within a bucket."""
    if not buckets or max(buckets.values()) <= 0:
        return [float("nan")] * len(qs)
    bounds = sorted(buckets)
    total = buckets[bounds[-1]]
    out = []
    for q in qs:
        want, lo, below = q * total, 0.0, 0.0
        for b in bounds:
            if buckets[b] >= want:
                hi = b if np.isfinite(b) else lo
                frac = 0.0 if buckets[b] == below else (want - below) / (buckets[b] - below)
                out.append(lo + frac * (hi - lo))
                break
            lo, below = b, buckets[b]
    return out


class Hook(BaseHTTPRequestHandler):
    latencies: ClassVar[list[float]] = []

    def do_POST(self) -> None:
        body = self.rfile.read(int(self.headers["Content-Length"]))
        Hook.latencies.append(time.time() - iso_s(orjson.loads(body)["updated_at"]))
        self.send_response(204)
        self.end_headers()

    def log_message(self, *args) -> None:
        pass


def sse_reader(url: str, out: list[float], stop: threading.Event) -> None:
    with httpx.Client(timeout=None) as c, c.stream("GET", url + "/api/v1/events/stream") as r:
        for line in r.iter_lines():
            if line.startswith("data: "):
                out.append(time.time() - iso_s(orjson.loads(line[6:])["updated_at"]))
            if stop.is_set():
                return


async def post(reader, writer, head: bytes, body: bytes) -> int:
    """One HTTP/1.1 keep-alive POST on an open connection; the status code."""
    writer.write(head + str(len(body)).encode() + b"\r\n\r\n" + body)
    status = int((await reader.readline()).split()[1])
    length = 0
    while (line := await reader.readline()) not in (b"\r\n", b""):
        if line.lower().startswith(b"content-length:"):
            length = int(line.split(b":")[1])
    await reader.readexactly(length)
    return status


async def feeder(
    port: int, site: str, bodies: list[tuple[bytes, int]], t0: float, hz: float, stats: dict
):
    """One site's camera-rate feed over one keep-alive connection (a lean client: the load
    generator shares the cores with the server); ``bodies``: (body, frames in it); ``hz``: bodies
    per second."""
    reader, writer = await asyncio.open_connection("127.0.0.1", port)
    head = (f"POST /api/v1/sites/{site}/frames HTTP/1.1\r\nHost: 127.0.0.1\r\n"
            "Content-Type: application/json\r\nContent-Length: ").encode()  # fmt: skip
    for k, (body, n) in enumerate(bodies):
        delay = t0 + k / hz - time.time()
        if delay > 0:
            await asyncio.sleep(delay)
        while (status := await post(reader, writer, head, body)) == 503:
            stats["refused"] += 1
            await asyncio.sleep(0.02)
        stats["accepted" if status == 202 else "errors"] += n
    writer.close()


def feed_all(
    port: int, bodies: dict[str, list[tuple[bytes, int]]], t0: float, hz: float, stats: dict
):
    async def run() -> None:
        await asyncio.gather(*(feeder(port, s, b, t0, hz, stats[s]) for s, b in bodies.items()))

    asyncio.run(run())


def cpu_s(pid: int) -> float:
    """User + system CPU time (s) of a process so far."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def pct(xs: list[float], q: float) -> float:
    return float(np.percentile(xs, q)) if xs else float("nan")


def start_server(
    args: list[str], tmp: Path, env_extra: dict[str, str] | None = None
) -> tuple[subprocess.Popen, int]:
    """A ``roadwatch serve`` process on a free port, once its health answers: (process, port);
    ``env_extra``: environment variables it gets (the caller's ``ROADWATCH_*`` ones it does
    not)."""
    port = free_port()
    cmd = [sys.executable, "-m", "roadwatch", "serve", "--data", str(tmp / "data"), "--port",
           str(port), *args]  # fmt: skip
    env = {k: v for k, v in os.environ.items() if not k.startswith("ROADWATCH_")}
    env.update(env_extra or {})
    with open(tmp / "server.log", "wb") as log:
        proc = subprocess.Popen(cmd, env=env, stderr=log)
    while True:
        try:
            if httpx.get(f"http://127.0.0.1:{port}/api/v1/health", timeout=1).status_code == 200:
                return proc, port
        except httpx.HTTPError:
            time.sleep(0.2)


def feed_bodies(c: httpx.Client, frames: list[dict], per_body: int = 100) -> None:
    """Post ``frames`` in bodies of ``per_body`` (NDJSON), retrying while the site answers 503."""
    for k in range(0, len(frames), per_body):
        body = b"\n".join(orjson.dumps(f) for f in frames[k : k + per_body])
        while c.post("/api/v1/sites/demo/frames", content=body).status_code == 503:
            time.sleep(0.05)


def caught_up(c: httpx.Client, name: str, frames: int, timeout_s: float = 120.0) -> dict:
    """The buckets of histogram ``name`` once it has counted ``frames`` (the site has processed
    what it was sent), or after ``timeout_s``."""
    end = time.time() + timeout_s
    while True:
        buckets = hist_buckets(c.get("/metrics").text, name)
        if buckets.get(float("inf"), 0.0) >= frames or time.time() > end:
            return buckets
        time.sleep(0.05)


def bench_hybrid(seconds: float) -> None:
    import io

    from roadwatch.io.events import read_events
    from roadwatch.io.images import write_cameras_json
    from roadwatch.io.inputs import read_recording
    from roadwatch.io.lanes import read_lanes
    from roadwatch.service.replay import DEMO_DIR, recording_frames
    from roadwatch.vision.synth import SimulatedImages, gantry_cameras, wrecks_from_events

    acc_t, acc_x, acc_y = 75.6, 1090.5, 12.87  # the example's accident as the rules raise it
    tmp = Path(tempfile.mkdtemp(prefix="rw-bench-hybrid-"))
    rec = read_recording(DEMO_DIR / "tracks.parquet")
    cams = gantry_cameras([acc_x - 50.0], acc_y, scale=0.5)
    src = SimulatedImages(rec, read_lanes(DEMO_DIR / "lanes.geojson"), cams,
                          wrecks_from_events(read_events(DEMO_DIR / "truth.jsonl")))  # fmt: skip
    write_cameras_json(cams, tmp / "cameras.json")
    times = rec.frame_times
    window = np.flatnonzero((times >= acc_t - 0.5) & (times <= acc_t + 4.0))
    jpegs = []
    for k in window:
        buf = io.BytesIO()
        src.render("gantry0", int(k)).image.save(buf, "JPEG", quality=90)
        jpegs.append((float(times[k]), buf.getvalue()))
    (tmp / "service.toml").write_text(
        f'[sites.demo]\nlanes = "{DEMO_DIR / "lanes.geojson"}"\ncameras = "{tmp / "cameras.json"}"\n'
    )
    proc, port = start_server(["--config", str(tmp / "service.toml")], tmp)
    url = f"http://127.0.0.1:{port}"
    path = "/api/v1/sites/demo/cameras/gantry0/images"
    with httpx.Client(base_url=url, timeout=30) as c:
        # the ingest rate: the same pictures again and again on later timestamps (before the
        # example's clock), as fast as one connection takes them
        n, t_img, cpu0, t0 = 0, -1e6, cpu_s(proc.pid), time.time()
        while time.time() - t0 < seconds:
            t_img += 0.04
            r = c.post(path, params={"timestamp": t_img}, content=jpegs[n % len(jpegs)][1])
            assert r.status_code == 202, r.text
            n += 1
        wall, cpu = time.time() - t0, cpu_s(proc.pid) - cpu0
        mb = sum(len(j) for _, j in jpegs) / len(jpegs) / 1e6
        print(f"image ingest: {n} JPEGs of {mb:.3f} MB in {wall:.1f} s: {n / wall:.0f} images/s "
              f"({n / wall * mb:.1f} MB/s) over one connection; server CPU {cpu / n * 1e3:.2f} ms "
              f"per image ({n / cpu:.0f} images per CPU s); ring holds {r.json()['buffered']}")  # fmt: skip
        for t, data in jpegs:  # the window's images, then the example's frames
            assert c.post(path, params={"timestamp": t}, content=data).status_code == 202
        # the example's frames: in bodies of 100 up to PACED_BEFORE_S before the accident, then
        # one per request in real time for PACED_S (the verifier runs among them), then the rest
        frames = recording_frames(DEMO_DIR)
        ts = np.array([f["timestamp"] for f in frames])
        paced = np.flatnonzero((ts >= acc_t - PACED_BEFORE_S) & (ts < acc_t + PACED_S))
        feed_bodies(c, frames[: paced[0]])
        stored = "roadwatch_frame_to_stored_seconds"
        before = caught_up(c, stored, int(paced[0]))
        start, t_data0 = time.perf_counter(), ts[paced[0]]
        for k in paced.tolist():
            time.sleep(max(0.0, ts[k] - t_data0 - (time.perf_counter() - start)))
            assert (
                c.post("/api/v1/sites/demo/frames", content=orjson.dumps(frames[k])).status_code
                == 202
            )
        during = caught_up(c, stored, int(paced[-1]) + 1)
        feed_bodies(c, frames[paced[-1] + 1 :])
        c.post("/api/v1/sites/demo/end")
        text = c.get("/metrics").text
        events = c.get("/api/v1/events", params={"type": "accident"}).json()["events"]
    proc.terminate()
    proc.wait(60)

    def total(prefix: str) -> float:
        return sum(float(ln.rsplit(" ", 1)[1]) for ln in text.splitlines() if ln.startswith(prefix))

    n_c, s_c = total("roadwatch_verify_seconds_count"), total("roadwatch_verify_seconds_sum")
    print(f"verifier: {n_c:.0f} candidates, {s_c / max(n_c, 1) * 1e3:.0f} ms wall per candidate "
          f"(frame log read, {len(jpegs)} images in the window, JPEG decode, ONNX on CPU)")  # fmt: skip
    print(f"frames processed before the paced ones: {before.get(float('inf'), 0):.0f} of "
          f"{paced[0]}; after them {during.get(float('inf'), 0):.0f} of {paced[-1] + 1}")  # fmt: skip
    diff = {b: during[b] - before.get(b, 0.0) for b in during}
    p50, p99 = (1e3 * q for q in bucket_quantiles(diff, (0.5, 0.99)))
    print(f"frames paced in real time around the candidate ({len(paced)}, one per request, "
          f"{acc_t - PACED_BEFORE_S:g}-{acc_t + PACED_S:g} s; the verifier runs among them): "
          f"frame-in -> stored p50 {p50:.1f} ms, p99 {p99:.1f} ms")  # fmt: skip
    for ev in events:
        v = ev["details"].get("vision", {})
        print(f"accident {ev['id']}: {ev['status']}, sources {ev['sources']}, cameras "
              f"{ev['details'].get('cameras')}, images run {sum(c['frames'] for c in v.get('cameras', {}).values())}")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sites", type=int, default=8)
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--vehicles", type=int, default=40)
    ap.add_argument("--hz", type=float, default=25.0)
    ap.add_argument("--frames-per-body", type=int, default=1, help="frames per request")
    ap.add_argument("--hybrid", action="store_true", help="the live hybrid's figures instead")
    args = ap.parse_args()
    if args.hybrid:
        bench_hybrid(args.seconds)
        return
    tmp = Path(tempfile.mkdtemp(prefix="rw-bench-"))
    lanes = tmp / "lanes.geojson"
    write_lanes(straight_road(), lanes)
    hook = ThreadingHTTPServer(("127.0.0.1", free_port()), Hook)
    threading.Thread(target=hook.serve_forever, daemon=True).start()
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    cmd = [sys.executable, "-m", "roadwatch", "serve", "--data", str(tmp / "data"), "--port",
           str(port), "--webhook", f"http://127.0.0.1:{hook.server_address[1]}/hook"]  # fmt: skip
    try:
        socket.create_connection(("127.0.0.1", 1883), timeout=1).close()
        cmd += ["--mqtt", "127.0.0.1:1883"]
        mqtt = True
    except OSError:
        mqtt = False
    for i in range(args.sites):
        cmd += ["--site", f"s{i}={lanes}"]
    env = {k: v for k, v in os.environ.items() if not k.startswith("ROADWATCH_")}
    with open(tmp / "server.log", "wb") as log:
        proc = subprocess.Popen(cmd, env=env, stderr=log)
    while True:
        try:
            if httpx.get(url + "/api/v1/health", timeout=1).status_code == 200:
                break
        except httpx.HTTPError:
            time.sleep(0.2)
    start = time.time() + 2.0
    minutes = args.seconds / 60
    bodies = {}
    n_frames = 0
    for i in range(args.sites):
        rec = traffic(minutes=minutes, rate_hz=args.hz, n_objects=args.vehicles, t0=start)
        frames = [orjson.dumps(b) for b in frame_bodies(rec)]
        per = args.frames_per_body
        bodies[f"s{i}"] = [
            (frames[k] if per == 1 else b"[" + b",".join(frames[k : k + per]) + b"]",
             len(frames[k : k + per]))
            for k in range(0, len(frames), per)
        ]  # fmt: skip
        n_frames += len(frames)
    sse: list[float] = []
    stop = threading.Event()
    threading.Thread(target=sse_reader, args=(url, sse, stop), daemon=True).start()
    stats = {site: {"accepted": 0, "refused": 0, "errors": 0} for site in bodies}
    body_hz = args.hz / args.frames_per_body
    feed = threading.Thread(target=feed_all, args=(port, bodies, start, body_hz, stats))
    feed.start()
    time.sleep(max(0.0, start - time.time()))
    cpu0 = cpu_s(proc.pid)
    time.sleep(1.0)
    mem = [rss_mb(proc.pid)]
    while feed.is_alive():
        time.sleep(SAMPLE_EVERY_S)
        mem.append(rss_mb(proc.pid))
    wall = time.time() - start
    cpu = cpu_s(proc.pid) - cpu0
    time.sleep(2.0)  # deliveries in flight
    sites = httpx.get(url + "/api/v1/sites", timeout=30).json()["sites"]
    metrics = httpx.get(url + "/metrics", timeout=30).text
    stop.set()
    proc.terminate()
    proc.wait(60)
    hook.shutdown()
    accepted = sum(s["accepted"] for s in stats.values())
    refused = sum(s["refused"] for s in stats.values())
    offered = args.sites * args.hz
    print(
        f"sites {args.sites} x {args.hz:g} Hz x {args.vehicles} vehicles, {args.seconds:g} s feed,"
        f" {args.frames_per_body} frame(s) per request"
    )
    print(f"frames accepted {accepted}/{n_frames} in {wall:.1f} s: {accepted / wall:.0f} frames/s "
          f"(offered {offered:.0f}/s, ratio {accepted / wall / offered:.2f}); 503s {refused}")  # fmt: skip
    print(f"server CPU {cpu:.1f} s over the feed ({cpu / wall:.2f} cores): "
          f"{accepted / cpu:.0f} frames per CPU second (target 1000, ratio {accepted / cpu / 1000:.2f})")  # fmt: skip
    lags = [s["lag_s"] for s in sites.values() if s["lag_s"] is not None]
    print(f"lag at the end (wall - data clock): max {max(lags):.2f} s, mean {np.mean(lags):.2f} s")

    def total(prefix: str) -> float:
        return sum(
            float(ln.rsplit(" ", 1)[1]) for ln in metrics.splitlines() if ln.startswith(prefix)
        )

    det_sum = total("roadwatch_detect_seconds_sum")
    det_n = total("roadwatch_detect_seconds_count")
    print(f"detector: {det_sum / det_n * 1e3:.2f} ms CPU per frame (mean, its thread's CPU "
          f"time): at most {det_n / det_sum:.0f} frames/s per core for the detector alone")  # fmt: skip
    stages = ("parse", "log", "detect", "book", "commit")
    split = {st: total(f'roadwatch_cpu_seconds_total{{stage="{st}"}}') for st in stages}
    per_frame = {st: v / max(accepted, 1) * 1e3 for st, v in split.items()}
    rest = cpu / max(accepted, 1) * 1e3 - sum(per_frame.values())
    print("server CPU per frame: " + ", ".join(f"{st} {v:.3f} ms" for st, v in per_frame.items())
          + f", the rest (HTTP, threads, dispatch, SSE) {rest:.3f} ms")  # fmt: skip
    p = hist_quantiles(metrics, "roadwatch_frame_to_stored_seconds", None, (0.5, 0.99))
    print(
        f"frame-in -> events stored: p50 {p[0] * 1e3:.1f} ms, p99 {p[1] * 1e3:.1f} ms (histogram)"
    )
    print(f"event -> SSE:     p50 {pct(sse, 50) * 1e3:.1f} ms, p99 {pct(sse, 99) * 1e3:.1f} ms "
          f"({len(sse)} versions)")  # fmt: skip
    web = Hook.latencies
    print(f"event -> webhook: p50 {pct(web, 50) * 1e3:.1f} ms, p99 {pct(web, 99) * 1e3:.1f} ms "
          f"({len(web)} versions)")  # fmt: skip
    if mqtt:
        q = hist_quantiles(metrics, "roadwatch_delivery_seconds", 'sink="mqtt"', (0.5, 0.99))
        print(f"event -> MQTT:    p50 {q[0] * 1e3:.1f} ms, p99 {q[1] * 1e3:.1f} ms (histogram)")
    print(f"server RSS: {mem[0]:.0f} MB after 1 s, {mem[-1]:.0f} MB at the end "
          f"(ratio {mem[-1] / mem[0]:.2f}, max {max(mem):.0f} MB)")  # fmt: skip


if __name__ == "__main__":
    main()
