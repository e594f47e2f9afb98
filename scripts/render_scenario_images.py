"""Render SYNTHETIC camera images of a simulated scenario, for ``roadwatch detect --images``.

Reads a scenario folder (``roadwatch simulate``: tracks.parquet, lanes.geojson, truth.jsonl),
places TUMTraf-like 16 mm gantry cameras over the sensors' field of view and writes
``OUT/cameras.json`` and ``OUT/<camera>/<frame>.jpg`` (the layout of docs/vision.md). The truth's
crashed vehicles are drawn as wrecks from their impact on. Then:

    roadwatch simulate scen --kind rear_end --seed 1 --duration 40 --noise moderate
    .venv/bin/python scripts/render_scenario_images.py scen scen/images
    roadwatch detect scen --images scen/images --out scen/out        # hybrid, demo model
    roadwatch detect scen --images scen/images --mode vision --out scen/out_vision
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from roadwatch.io.events import read_events
from roadwatch.io.images import write_cameras_json
from roadwatch.io.lanes import read_lanes
from roadwatch.io.table import read_table
from roadwatch.vision.render import Style
from roadwatch.vision.synth import (
    FOCAL_16MM_PX,
    SimulatedImages,
    gantry_cameras,
    wrecks_from_events,
)

#: Gantry x positions, m, and camera pitch, rad (as in benchmarks/hybrid.py).
CAMERA_X = "1000,1080,1160,1240"
CAMERA_PITCH = 0.095


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--cameras", default=CAMERA_X, help="gantry x positions, m")
    ap.add_argument("--scale", type=float, default=0.25, help="image size relative to 1920x1200")
    ap.add_argument("--lighting", default="day", choices=["day", "dusk", "night"])
    ap.add_argument("--every", type=int, default=1, help="render every n-th frame only")
    a = ap.parse_args()
    rec = read_table(a.scenario / "tracks.parquet")
    lanes = read_lanes(a.scenario / "lanes.geojson")
    truth_path = a.scenario / "truth.jsonl"
    truth = read_events(truth_path) if truth_path.is_file() else []
    y = float(np.mean([ln.xy[:, 1].mean() for ln in lanes if ln.kind == "driving"]))
    xs = [float(v) for v in a.cameras.split(",")]
    cams = gantry_cameras(xs, y, focal_px=FOCAL_16MM_PX, pitch_rad=CAMERA_PITCH, scale=a.scale)
    src = SimulatedImages(
        rec, lanes, cams, wrecks_from_events(truth), style=Style(lighting=a.lighting)
    )
    write_cameras_json(cams, a.out / "cameras.json")
    ids = rec.frame_ids
    for name in cams:
        (a.out / name).mkdir(parents=True, exist_ok=True)
        for k in range(0, rec.n_frames, a.every):
            src.render(name, k).image.save(a.out / name / f"{int(ids[k]):06d}.jpg", quality=90)
    print(f"wrote {src.renders} images of {len(cams)} cameras to {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
