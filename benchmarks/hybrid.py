"""Rules-only vs vision-only vs hybrid on the simulation suite (accident events), side by side.

Each scenario is simulated in SUMO (extra ``sim``), seen by TUMTraf-like gantry cameras (16 mm
lens, 8 m high) that cover the sensors' field of view; their images are SYNTHETIC renderings of
the simulated world (roadwatch.vision.render; the truth's crashed vehicles are drawn as wrecks
from their impact on), run through the ONNX model (default: the shipped demo model).

* rules: ``roadwatch.pipeline.detect.detect`` on every frame;
* vision: the image detector on every frame of every camera (3 consecutive frames at 0.8);
* hybrid: rules on every frame, the verifier only around the rule candidates.

Prints P / R / F1 / AP of the accident events per mode (pooled over the suite, matching as
``roadwatch evaluate``), the share of frames the image detector ran on, and the time.

    .venv/bin/python benchmarks/hybrid.py                      # the default suite
    .venv/bin/python benchmarks/hybrid.py --duration 40 --kinds rear_end,jam --seeds 1
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from roadwatch.config import load_config
from roadwatch.evaluate.metrics import ScenarioCase, evaluate_many
from roadwatch.pipeline.detect import detect
from roadwatch.pipeline.hybrid import run_hybrid
from roadwatch.sim.scenarios import CRASH_KINDS
from roadwatch.sim.simulate import simulate
from roadwatch.vision.onnx_detector import OnnxDetector
from roadwatch.vision.render import Style
from roadwatch.vision.synth import (
    FOCAL_16MM_PX,
    SimulatedImages,
    gantry_cameras,
    wrecks_from_events,
)

ROOT = Path(__file__).resolve().parents[1]
DEMO_MODEL = ROOT / "src" / "roadwatch" / "models" / "accident_demo.onnx"
KINDS = "rear_end,pileup,side_swipe,breakdown_lane,jam,near_miss,normal"
#: Gantry positions (x, m) of the cameras (16 mm lens, looking along +x: each sees ~25..150 m
#: ahead), 80 m apart over the sensors' field of view (1000..1400 m).
CAMERA_X = "1000,1080,1160,1240"
#: Camera pitch for the 16 mm lens, rad.
CAMERA_PITCH = 0.095


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kinds", default=KINDS)
    ap.add_argument("--seeds", default="1", help="comma-separated seeds; every kind runs each")
    ap.add_argument("--crash-seeds", default="1,2", help="seeds of the crash kinds")
    ap.add_argument("--duration", type=float, default=40.0, help="s per scenario")
    ap.add_argument("--noise", default="moderate")
    ap.add_argument("--model", type=Path, default=DEMO_MODEL)
    ap.add_argument("--scale", type=float, default=0.25, help="image size relative to 1920x1200")
    ap.add_argument("--modes", default="rules,hybrid,vision")
    ap.add_argument("--cameras", default=CAMERA_X, help="gantry x positions, m")
    ap.add_argument("--candidates", default=None, help="override [vision] candidate_types")
    ap.add_argument("--json", type=Path, default=None, help="also write the figures here")
    a = ap.parse_args()

    cfg = load_config("default")
    if a.candidates:
        cfg = cfg.with_(vision={"candidate_types": a.candidates})
    camera_x = [float(v) for v in a.cameras.split(",")]
    det = OnnxDetector(
        a.model,
        imgsz=cfg.vision.imgsz or None,
        score_threshold=cfg.vision.decode_confidence,
        iou_threshold=cfg.vision.nms_iou,
    )
    modes = a.modes.split(",")
    cases: dict[str, list[ScenarioCase]] = {m: [] for m in modes}
    cost = {
        m: {"frames": 0, "frames_verified": 0, "images": 0, "seconds": 0.0, "candidates": 0}
        for m in modes
    }
    for kind in a.kinds.split(","):
        seeds = a.crash_seeds if kind in CRASH_KINDS else a.seeds
        for seed in (int(s) for s in seeds.split(",")):
            sc = simulate(kind, seed=seed, duration_s=a.duration, noise=a.noise)
            lane_y = float(np.mean([ln.xy[:, 1].mean() for ln in sc.lanes if ln.kind == "driving"]))
            cams = gantry_cameras(
                camera_x, lane_y, focal_px=FOCAL_16MM_PX, pitch_rad=CAMERA_PITCH, scale=a.scale
            )
            lighting = ("day", "day", "dusk", "night")[seed % 4]
            images = SimulatedImages(
                sc.recording,
                sc.lanes,
                cams,
                wrecks_from_events(sc.events),
                style=Style(lighting=lighting, seed=seed),
            )
            t0 = time.perf_counter()
            rules = detect(sc.recording, sc.lanes, cfg)
            t_rules = time.perf_counter() - t0
            line = [f"{kind:>18} seed {seed} ({lighting:>5}):"]
            for m in modes:
                t0 = time.perf_counter()
                res = run_hybrid(
                    sc.recording,
                    sc.lanes,
                    cfg,
                    detector=det.detect,
                    images=images,
                    mode=m,
                    rule_events=rules,
                )
                dt = time.perf_counter() - t0 + (t_rules if m != "vision" else 0.0)
                cases[m].append(ScenarioCase.from_meta(res.events, sc.events, sc.meta))
                c = cost[m]
                c["frames"] += res.frames_total
                c["frames_verified"] += res.frames_verified
                c["images"] += res.images_run
                c["seconds"] += dt
                c["candidates"] += res.candidates
                n_acc = sum(1 for e in res.events if e.type == "accident" and e.counts)
                line.append(f"{m} {n_acc} acc ({res.verified_share:.1%} frames)")
            n_true = sum(1 for e in sc.events if e.type == "accident")
            print(" ".join(line) + f"; truth {n_true} acc", flush=True)
    print()
    print(
        f"{'mode':>7} {'TP':>4} {'FP':>4} {'FN':>4} {'P':>6} {'R':>6} {'F1':>6} {'AP':>6} {'frames run':>11} {'images':>7} {'cand':>5} {'s':>7}"
    )
    out = {}
    for m in modes:
        rep = evaluate_many(cases[m], types={"accident"})
        row = rep.row("accident")
        c = cost[m]
        share = c["frames_verified"] / c["frames"] if c["frames"] else 0.0

        def f(v):
            return "  —  " if v is None else f"{v:6.3f}"

        print(
            f"{m:>7} {row.tp:4d} {row.fp:4d} {row.fn:4d} {f(row.precision)} {f(row.recall)} {f(row.f1)} "
            f"{f(row.ap)} {share:10.2%} {c['images']:7d} {c['candidates']:5d} {c['seconds']:7.1f}"
        )
        out[m] = {**row.to_dict(), **c, "verified_share": share}
    if a.json:
        a.json.write_text(json.dumps(out, indent=2, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
