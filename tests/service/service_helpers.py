"""Helpers of the service tests: a real ``roadwatch serve`` process on a free loopback port, and recordings to feed it.

:class:`Server` starts the service as users do (``python -m roadwatch serve …``), waits for
health, and can be stopped with SIGTERM or killed with SIGKILL and started again on the same
data folder. ``scenarios`` are the bundled example and a synthetic stretch (free flow with a
vehicle broken down on the shoulder and a wrong-way driver), each written as a scenario folder
(``tracks.parquet`` + ``lanes.geojson``) that ``roadwatch detect --stream`` reads too.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import httpx
import numpy as np

from roadwatch.io.lanes import write_lanes
from roadwatch.io.table import write_table
from roadwatch.pipeline.synthetic import free_flow
from roadwatch.recording import Recording
from roadwatch.road.lanes import straight_road
from roadwatch.service.replay import recording_frames

#: Seconds a server may take to answer health (numba's cache loads on the first start).
START_TIMEOUT_S = 90.0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    """One service process; ``url`` its base URL, ``log`` its stderr file."""

    def __init__(self, data: Path, args: list[str], env: dict[str, str] | None = None):
        self.data = data
        self.args = args
        self.env = {**os.environ, **(env or {})}
        for key in ("ROADWATCH_INGEST_TOKEN", "ROADWATCH_OPERATOR_TOKEN"):
            if env is None or key not in env:
                self.env.pop(key, None)
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.log = data / "server.log"
        self.proc: subprocess.Popen | None = None

    def start(self) -> Server:
        self.data.mkdir(parents=True, exist_ok=True)
        cmd = [sys.executable, "-m", "roadwatch", "serve", "--data", str(self.data)]
        cmd += ["--port", str(self.port), *self.args]
        with open(self.log, "ab") as log:
            self.proc = subprocess.Popen(cmd, env=self.env, stdout=log, stderr=log)
        deadline = time.monotonic() + START_TIMEOUT_S
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"server exited {self.proc.returncode}: {self.log.read_text()}")
            try:
                if httpx.get(self.url + "/api/v1/health", timeout=1).status_code == 200:
                    return self
            except httpx.HTTPError:
                pass
            time.sleep(0.1)
        raise RuntimeError(f"server did not answer health: {self.log.read_text()}")

    def kill(self) -> None:
        """SIGKILL: no chance to clean up."""
        assert self.proc is not None
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(10)

    def terminate(self) -> int:
        assert self.proc is not None
        self.proc.send_signal(signal.SIGTERM)
        return self.proc.wait(60)

    def client(self, token: str | None = None) -> httpx.Client:
        headers = {} if token is None else {"Authorization": f"Bearer {token}"}
        return httpx.Client(base_url=self.url, headers=headers, timeout=30)

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(10)


def synthetic_scenario(folder: Path, duration_s: float = 50.0) -> Path:
    """Free flow at 10 Hz with a breakdown on the shoulder (from 5 s) and a wrong-way driver."""
    base = free_flow(duration_s=duration_s, hz=10.0, n_vehicles=24, seed=4)
    tt = np.round(np.arange(0, duration_s, 0.1), 3)
    extra = [(t, "S", 300.0, 1.75) for t in tt if t >= 5]
    extra += [(t, "W", 950 - 28 * t, 12.9) for t in tt if t < 30]
    t = np.concatenate([base.timestamp, [e[0] for e in extra]])
    ids = np.concatenate([base.track_id.astype(str), [e[1] for e in extra]])
    x = np.concatenate([base.x, [e[2] for e in extra]])
    y = np.concatenate([base.y, [e[3] for e in extra]])
    rec = Recording.from_columns(t, ids, x, y)
    folder.mkdir(parents=True, exist_ok=True)
    write_table(rec, folder / "tracks.parquet")
    write_lanes(straight_road(), folder / "lanes.geojson")
    return folder


def ndjson(frames: list[dict]) -> bytes:
    import orjson

    return b"\n".join(orjson.dumps(f) for f in frames)


def post_all(client: httpx.Client, site: str, frames: list[dict], chunk: int = 50) -> None:
    """Post frames as JSON Lines in chunks (retrying on 503)."""
    for k in range(0, len(frames), chunk):
        body = ndjson(frames[k : k + chunk])
        while True:
            r = client.post(
                f"/api/v1/sites/{site}/frames",
                content=body,
                headers={"Content-Type": "application/x-ndjson"},
            )
            if r.status_code != 503:
                break
            time.sleep(0.05)
        assert r.status_code == 202, r.text


def frames_of(folder: Path) -> list[dict]:
    return recording_frames(folder)


def detect_stream(cli, folder: Path, out: Path) -> list[dict]:
    """The events of ``roadwatch detect FOLDER --stream``."""
    import orjson

    res = cli("detect", folder, "--stream", "--out", out)
    assert res.exit_code == 0, res.output
    return [orjson.loads(ln) for ln in (out / "events.jsonl").read_bytes().splitlines() if ln]


def wait_for(pred, timeout: float = 60.0, every: float = 0.1):
    """Poll ``pred()`` until it returns something truthy; returns it."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        got = pred()
        if got:
            return got
        time.sleep(every)
    raise AssertionError("condition not met in time")


def detect_stream_images(cli, folder: Path, images: Path, out: Path) -> list[dict]:
    """The events of ``roadwatch detect FOLDER --stream --images IMAGES`` (the hybrid)."""
    import orjson

    res = cli("detect", folder, "--stream", "--images", images, "--out", out)
    assert res.exit_code == 0, res.output
    return [orjson.loads(ln) for ln in (out / "events.jsonl").read_bytes().splitlines() if ln]


class Receiver:
    """A webhook endpoint: answers 503 while ``down`` (and, with ``flaky``, to the first
    attempt of every odd version once it is up), else records and answers 204."""

    def __init__(self, *, down: bool = True, flaky: bool = False) -> None:
        self.down = down
        self.flaky = flaky
        self.got: list[tuple[dict, bytes]] = []
        self.refused = 0
        tried: set[str] = set()
        outer = self

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self) -> None:
                body = self.rfile.read(int(self.headers["Content-Length"]))
                key = self.headers["Idempotency-Key"]
                odd = int(key.rpartition(":")[2]) % 2
                first_odd = outer.flaky and not outer.down and odd and key not in tried
                if not outer.down:
                    tried.add(key)
                if outer.down or first_odd:
                    outer.refused += 1
                    self.send_response(503)
                else:
                    outer.got.append((dict(self.headers), body))
                    self.send_response(204)
                self.end_headers()

            def log_message(self, *args) -> None:
                pass

        self.port = free_port()
        self.http = ThreadingHTTPServer(("127.0.0.1", self.port), Handler)
        threading.Thread(target=self.http.serve_forever, daemon=True).start()

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}/hook"
