"""How often the verifier confirms a TRUE accident, by how tall its place is in the network input.

The sweep behind ``[vision] min_region_px``: for each simulated crash (SUMO, clean tracks,
SYNTHETIC images, the truth's crashed vehicles drawn as wrecks from their impact on) a gantry
camera (16 mm lens, 8 m high, pitched down by ``--pitch`` rad) is placed ``D`` m before the
impact for each ``D`` of ``--distances``, looking along the road. The verifier (the preset's
thresholds, with ``min_region_px`` and ``min_visible_share`` switched off) checks a candidate at
the truth's place, raised ``--delay`` s after the impact, naming the crashed vehicles. Printed
per bin of the place's height in network-input pixels (:func:`roadwatch.vision.verify.
place_visibility`): cameras, share that confirmed (3 consecutive supported frames), mean longest
run, at ``confidence`` of the preset and at 0.8.

    .venv/bin/python benchmarks/verify_visibility.py                 # the default sweep
    .venv/bin/python benchmarks/verify_visibility.py --seeds 1,2 --distances 40,80,120
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import sys
import time
from pathlib import Path

import numpy as np

from roadwatch.config import load_config
from roadwatch.evaluate.suite import ScenarioKey
from roadwatch.events import Event
from roadwatch.runners.suite import default_cache_dir, load_or_generate
from roadwatch.vision import demo_model_path
from roadwatch.vision.hybrid import candidate_of
from roadwatch.vision.onnx_detector import OnnxDetector
from roadwatch.vision.render import Style
from roadwatch.vision.synth import (
    FOCAL_16MM_PX,
    SimulatedImages,
    gantry_cameras,
    wrecks_from_events,
)
from roadwatch.vision.verify import Verifier, place_visibility

DEMO_MODEL = demo_model_path()
DISTANCES = "30,45,60,70,80,90,100,110,125,150"
#: Bin edges of the place's height, network-input px.
BINS = (0.0, 8.0, 10.0, 12.0, 14.0, 16.0, 18.0, 20.0, 24.0, 30.0, 40.0, 1000.0)
LIGHTINGS = ("day", "day", "dusk", "night")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kinds", default="rear_end,pileup,side_swipe")
    ap.add_argument("--seeds", default="1,2,3,4,5,6")
    ap.add_argument("--duration", type=float, default=40.0)
    ap.add_argument("--distances", default=DISTANCES, help="camera to impact, m")
    ap.add_argument("--delay", type=float, default=0.3, help="candidate after the impact, s")
    ap.add_argument("--pitch", type=float, default=0.095, help="camera pitch, rad")
    ap.add_argument("--scale", type=float, default=0.25, help="image size relative to 1920x1200")
    ap.add_argument("--model", type=Path, default=DEMO_MODEL)
    ap.add_argument("--preset", default="default")
    ap.add_argument("--json", type=Path, default=None)
    a = ap.parse_args()

    base = load_config(a.preset).vision
    off = {"min_region_px": 0.0, "min_visible_share": 0.0}
    dists = [float(d) for d in a.distances.split(",")]
    det = OnnxDetector(
        a.model,
        imgsz=base.imgsz or None,
        score_threshold=base.decode_confidence,
        iou_threshold=base.nms_iou,
    )
    confs = sorted({base.confidence, 0.8})
    rows: list[dict] = []
    t_start = time.perf_counter()
    for kind in a.kinds.split(","):
        for seed in (int(s) for s in a.seeds.split(",")):
            key = ScenarioKey(kind, seed, "clean", 10, a.duration)
            try:
                sc, _ = load_or_generate(key, default_cache_dir())
            except Exception as err:  # a scenario SUMO cannot stage is left out
                print(f"{key.name}: {err}", file=sys.stderr)
                continue
            for ev in (e for e in sc.truth if e.type == "accident" and e.counts):
                cand_ev = Event(
                    type="accident",
                    track_ids=ev.track_ids,
                    start_time=ev.start_time,
                    end_time=ev.start_time + a.delay,
                    x=ev.x,
                    y=ev.y,
                    detected_time=ev.start_time + a.delay,
                    candidate_time=ev.start_time + a.delay,
                    status="confirmed",
                )
                cams = {}
                for d in dists:
                    (cam,) = gantry_cameras(
                        [ev.x - d],
                        ev.y,
                        focal_px=FOCAL_16MM_PX,
                        pitch_rad=a.pitch,
                        scale=a.scale,
                        prefix=f"d{d:g}_",
                    ).values()
                    cams[cam.name] = (d, cam)
                images = SimulatedImages(
                    sc.recording,
                    sc.lanes,
                    {n: c for n, (_, c) in cams.items()},
                    wrecks_from_events(sc.truth),
                    style=Style(lighting=LIGHTINGS[seed % 4], seed=seed),
                )
                cache: dict = {}
                found: dict[float, dict] = {}
                for conf in confs:
                    cfg = dataclasses.replace(base, confidence=conf, min_cameras=len(cams), **off)
                    ver = Verifier(
                        det.detect,
                        images,
                        cfg,
                        sc.recording.frame_times,
                        input_px=det.imgsz,
                        cache=cache,
                    )
                    cand = candidate_of(sc.recording, cand_ev, cfg)
                    v = ver.verify(cand)
                    found[conf] = {e.camera: e for e in v.cameras}
                for name, (d, cam) in cams.items():
                    vis = place_visibility(
                        cam, cand, radius_m=base.region_radius_m, input_px=det.imgsz
                    )
                    row = {
                        "scenario": key.name,
                        "lighting": LIGHTINGS[seed % 4],
                        "distance_m": d,
                        "height_px": vis.height_px,
                        "visible_share": vis.visible_share,
                    }
                    for conf in confs:
                        e = found[conf].get(name)
                        row[f"confirmed@{conf:g}"] = bool(e and e.confirmed_frame is not None)
                        row[f"best_run@{conf:g}"] = int(e.best_run) if e else 0
                    rows.append(row)
            print(
                f"{key.name}: {len(rows)} camera rows, {time.perf_counter() - t_start:.0f} s",
                flush=True,
            )
    print()
    hdr = f"{'place height px (input)':>24} {'n':>4} {'dist m':>9}"
    for conf in confs:
        hdr += f" {'conf@' + format(conf, 'g'):>9} {'run@' + format(conf, 'g'):>8}"
    print(hdr)
    h = np.array([r["height_px"] for r in rows])
    for lo, hi in itertools.pairwise(BINS):
        sel = [r for r, x in zip(rows, h, strict=True) if lo <= x < hi]
        if not sel:
            continue
        d = [r["distance_m"] for r in sel]
        line = f"{f'{lo:g} .. {hi:g}':>24} {len(sel):4d} {f'{min(d):g}-{max(d):g}':>9}"
        for conf in confs:
            ok = np.mean([r[f"confirmed@{conf:g}"] for r in sel])
            run = np.mean([r[f"best_run@{conf:g}"] for r in sel])
            line += f" {ok:9.2f} {run:8.1f}"
        print(line)
    print(f"\n{len(rows)} camera placements, {time.perf_counter() - t_start:.0f} s")
    if a.json:
        a.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
