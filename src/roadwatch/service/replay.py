"""A replay source: a recording (table, OpenLABEL, bag, or a scenario folder with
``tracks.parquet``) fed frame by frame through the same ingest path as ``POST …/frames``
(validation, order, durable frame log, bounded queue), at ``speed`` times the data clock (0: as
fast as the site takes it). At its end the site's stream is closed, as ``roadwatch detect
--stream`` closes it, so the events equal that command's. A replay that is interrupted and
started again skips the frames the site has accepted already."""

from __future__ import annotations

import logging
import threading
import time
from importlib.resources import files
from pathlib import Path

from roadwatch.classes import CLASS_NAMES
from roadwatch.pipeline.detect import iter_frames
from roadwatch.recording import Recording
from roadwatch.service.frames import parse_frame
from roadwatch.service.runtime import Service
from roadwatch.service.site import Refused, SiteRunner

log = logging.getLogger("roadwatch.service")

DEMO_DIR = Path(str(files("roadwatch") / "examples" / "demo"))
#: Wait (s) before offering a frame again that a full queue refused (503).
RETRY_S = 0.05


def recording_frames(path: Path) -> list[dict]:
    """The frames of a recording file or scenario folder as ingest bodies."""
    from roadwatch.io.inputs import read_recording
    from roadwatch.io.scenario_dir import TRACKS_FILE

    scenario = path / TRACKS_FILE
    return frame_bodies(read_recording(scenario if scenario.is_file() else path))


def frame_bodies(rec: Recording) -> list[dict]:
    """The frames of a recording as ingest bodies (objects in the recording's track order,
    NaN optional columns left out)."""
    out = []
    for t, cols in iter_frames(rec):
        keys = [k for k in ("yaw", "vx", "vy", "score") if k in cols]
        objs = []
        for k in range(len(cols["x"])):
            o = {
                "track_id": str(cols["track_id"][k]),
                "x": float(cols["x"][k]),
                "y": float(cols["y"][k]),
                "class": CLASS_NAMES[int(cols["cls"][k])],
                "length": float(cols["length"][k]),
                "width": float(cols["width"][k]),
            }
            for key in keys:
                v = float(cols[key][k])
                if v == v:  # NaN: absent
                    o[key] = v
            objs.append(o)
        out.append({"timestamp": float(t), "objects": objs})
    return out


class Replay:
    """Feeds ``path`` into ``site`` of ``service`` (run it in a thread)."""

    def __init__(self, service: Service, site: str, path: Path, speed: float) -> None:
        self.service = service
        self.site_id = site
        self.path = path
        self.speed = speed
        self._stop = threading.Event()

    @property
    def site(self) -> SiteRunner:
        """The site's runner now (an instance sharing its store may swap it on a takeover)."""
        return self.service.sites[self.site_id]

    def stop(self) -> None:
        self._stop.set()

    def run(self) -> None:
        frames = recording_frames(self.path)
        log.info("replay: %d frames of %s into site %s", len(frames), self.path, self.site.id)
        t0_wall, t0_data = time.monotonic(), None
        sent = 0
        for k, body in enumerate(frames):
            if self._stop.is_set():
                return
            last = self.site.last_accepted
            if last is not None and body["timestamp"] <= last:
                continue
            if t0_data is None:
                t0_data = body["timestamp"]
            if self.speed > 0:
                due = t0_wall + (body["timestamp"] - t0_data) / self.speed
                self._stop.wait(max(0.0, due - time.monotonic()))
            frame = parse_frame(body, k + 1)
            while not self._stop.is_set():
                try:
                    self.site.accept([frame])
                    sent += 1
                    break
                except Refused as err:
                    if err.status != 503:
                        raise
                    self._stop.wait(RETRY_S)
        if not self._stop.is_set():
            n = self.site.end_stream()
            log.info("replay: done (%d frames sent); stream ended with %d changes", sent, n)
