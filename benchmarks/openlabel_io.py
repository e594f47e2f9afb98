"""OpenLABEL read/write throughput on a synthetic recording (detections per second).

Run: ``.venv/bin/python benchmarks/openlabel_io.py [n_tracks] [n_frames]``. Prints the time of
writing one multi-frame file and a folder of per-frame files, and of reading each back.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from roadwatch.io.openlabel import read_openlabel, write_openlabel
from roadwatch.recording import Recording

#: Frame interval of the synthetic recording, s (10 Hz like NGSIM and TUMTraf).
DT_S = 0.1


def synthetic(n_tracks: int, n_frames: int) -> Recording:
    rng = np.random.default_rng(0)
    k = np.tile(np.arange(n_frames), n_tracks)
    track = np.repeat(np.arange(n_tracks), n_frames)
    speed = rng.uniform(10, 35, n_tracks)[track]
    return Recording.from_columns(
        1646667310.0 + DT_S * k,
        np.char.add("veh", track.astype(str)).astype(object),
        speed * DT_S * k,
        (track % 4) * 3.75,
        frame=k,
        z=np.full(k.size, 0.8),
        yaw=rng.normal(0, 0.05, k.size),
        score=rng.uniform(0.5, 1, k.size),
    )


def timed(label: str, n: int, fn) -> object:
    t0 = time.perf_counter()
    out = fn()
    dt = time.perf_counter() - t0
    print(f"{label:<28} {dt:8.3f} s   {n / dt:12,.0f} detections/s")
    return out


def main() -> None:
    n_tracks = int(sys.argv[1]) if len(sys.argv) > 1 else 50
    n_frames = int(sys.argv[2]) if len(sys.argv) > 2 else 600
    rec = synthetic(n_tracks, n_frames)
    n = rec.n_rows
    _ = rec.frame_times, rec.track_offsets  # build the cached views outside the timings
    print(f"{n_tracks} tracks x {n_frames} frames = {n:,} detections")
    with tempfile.TemporaryDirectory() as tmp:
        one, folder = Path(tmp) / "all.json", Path(tmp) / "seq"
        timed("write multi-frame file", n, lambda: write_openlabel(rec, one, per_frame=False))
        timed("write per-frame folder", n, lambda: write_openlabel(rec, folder))
        a = timed("read multi-frame file", n, lambda: read_openlabel(one))
        b = timed("read per-frame folder", n, lambda: read_openlabel(folder))
        size = one.stat().st_size
        print(f"multi-frame file: {size / 1e6:.1f} MB ({size / n:.0f} B per detection)")
    assert a.recording.n_rows == b.recording.n_rows == n


if __name__ == "__main__":
    main()
