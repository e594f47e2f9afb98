"""Rules-only vs vision-only vs hybrid on simulation suites (accident events), side by side.

Each scenario is simulated in SUMO (extra ``sim``; scenarios are cached as ``roadwatch suite``
caches them, ``~/.cache/roadwatch/suite``) and seen by TUMTraf-like gantry cameras (16 mm lens,
8 m high) that cover the sensors' field of view. The images are SYNTHETIC renderings
(roadwatch.vision.render) of the simulated WORLD — the clean tracks of the same SUMO run, the
truth's crashed vehicles drawn as wrecks from their impact on — not of the tracker's noisy
output: perception noise (ghosts, gaps, jitter) is what the rules see, the cameras see the road.
They go through the ONNX model (default: the shipped ``accident_demo.onnx``, read when the
benchmark starts, so a retrained model there is picked up by re-running).

Suites: the same kinds and seeds at each noise level of ``--noises`` (default moderate and heavy),
so every suite has the same worlds and images; only the tracks the rules see differ. Modes:

* rules: ``roadwatch.pipeline.detect.detect`` on every frame;
* vision: the image detector on every frame of every camera (3 consecutive frames at the
  preset's ``confidence``);
* hybrid: rules on every frame, the verifier only around the rule candidates (the accidents the
  rules withdrew are not re-checked);
* hybrid+w: the same, re-checking the accidents the rules withdrew too (``check_withdrawn``).

Prints per suite and mode P / R / F1 / AP of the accident events (pooled over the suite, matched
as ``roadwatch evaluate``), TP / FP / FN, the share of frames the image detector ran on, the
images it needed and the candidates checked, and the same over all suites pooled (with more than
one); then (``--verdicts``) what the hybrid did to each rule accident.
Detections are cached per (world, camera, frame) and shared by the modes and suites, so each
image is rendered and detected once; the costs printed are what each mode needed on its own.

    .venv/bin/python benchmarks/hybrid.py                          # both suites, ~12 min, 1 core
    .venv/bin/python benchmarks/hybrid.py --kinds rear_end,jam --seeds 1 --noises heavy
    .venv/bin/python benchmarks/hybrid.py --model runs/x/best.onnx --confidence 0.4,0.8
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from roadwatch.config import load_config
from roadwatch.evaluate.metrics import ScenarioCase, evaluate_many
from roadwatch.evaluate.suite import ScenarioKey
from roadwatch.events import Event
from roadwatch.pipeline.detect import detect
from roadwatch.runners.suite import default_cache_dir, load_or_generate
from roadwatch.vision import demo_model_path
from roadwatch.vision.camera import Camera
from roadwatch.vision.hybrid import run_hybrid
from roadwatch.vision.onnx_detector import OnnxDetector
from roadwatch.vision.render import Style
from roadwatch.vision.synth import (
    FOCAL_16MM_PX,
    SimulatedImages,
    gantry_cameras,
    wrecks_from_events,
)

DEMO_MODEL = demo_model_path()
KINDS = "rear_end,pileup,side_swipe,breakdown_lane,jam,near_miss,normal"
#: Gantry positions (x, m) of the cameras (16 mm lens, looking along +x: each sees ~25..150 m
#: ahead), 80 m apart over the sensors' field of view (1000..1400 m).
CAMERA_X = "1000,1080,1160,1240"
#: Camera pitch for the 16 mm lens, rad.
CAMERA_PITCH = 0.095
#: Lighting of a world by seed (seed % 4).
LIGHTINGS = ("day", "day", "dusk", "night")


class MatchedFrames:
    """An image source over a recording whose frames are not those of the rendered world: frame
    ``k`` of the recording shows the world frame at the same time (within half a frame)."""

    def __init__(self, inner: SimulatedImages, times: np.ndarray, world_times: np.ndarray):
        self.inner = inner
        j = np.clip(np.searchsorted(world_times, times), 1, len(world_times) - 1)
        j = np.where(np.abs(world_times[j - 1] - times) <= np.abs(world_times[j] - times), j - 1, j)
        half = 0.5 * float(np.median(np.diff(world_times))) if len(world_times) > 1 else 0.0
        ok = np.abs(world_times[j] - times) <= half + 1e-9
        self._frames = np.flatnonzero(ok).astype(np.int64)
        self._world = j

    @property
    def cameras(self) -> Mapping[str, Camera]:
        return self.inner.cameras

    def frames(self, camera: str) -> np.ndarray:
        return self._frames

    def load(self, camera: str, frame: int) -> np.ndarray:
        return self.inner.load(camera, int(self._world[int(frame)]))


def _model_id(path: Path) -> str:
    data = path.read_bytes()
    return f"{path.name} ({len(data) / 1e6:.2f} MB, sha256 {hashlib.sha256(data).hexdigest()[:12]})"


def _fmt(v: float | None) -> str:
    return "    — " if v is None else f"{v:6.3f}"


def _verdicts(rules: list[Event], hybrid: list[Event]) -> list[str]:
    """One line per rule accident: rules status -> hybrid status, the cameras' evidence."""
    out = []
    for ev in (e for e in hybrid if e.type == "accident" and "vision" in e.details):
        vis = ev.details["vision"]
        cams = ", ".join(
            f"{c} run {d['best_run']}/{d['frames']}" for c, d in vis.get("cameras", {}).items()
        )
        blind = ", ".join(
            f"{c} {d['height_px']:.1f}px/{d['visible_share']:.0%}"
            for c, d in vis.get("not_seeing", {}).items()
        )
        before = next(
            (r.status for r in rules if r.type == "accident" and r.track_ids == ev.track_ids),
            "?",
        )
        out.append(
            f"    t {ev.start_time:6.1f} s x {ev.x:7.1f} m: rules {before:>9} -> {ev.status:>9}"
            f"; asked [{cams or '-'}]; not seeing [{blind or '-'}]"
        )
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kinds", default=KINDS)
    ap.add_argument("--seeds", default="1,2,3", help="comma-separated seeds; every kind runs each")
    ap.add_argument("--noises", default="moderate,heavy", help="one suite per noise level")
    ap.add_argument("--duration", type=float, default=30.0, help="s per scenario")
    ap.add_argument("--rate", type=int, default=10, help="frame rate, Hz (10 or 25)")
    ap.add_argument("--model", type=Path, default=DEMO_MODEL)
    ap.add_argument("--preset", default="default")
    ap.add_argument(
        "--confidence",
        default=None,
        help="override [vision] confidence; several (0.4,0.8): the image modes at each, labelled"
        " mode@confidence, on the same detections",
    )
    ap.add_argument("--min-region-px", type=float, default=None, help="override min_region_px")
    ap.add_argument("--scale", type=float, default=0.25, help="image size relative to 1920x1200")
    ap.add_argument("--modes", default="rules,hybrid,hybrid+w,vision")
    ap.add_argument("--cameras", default=CAMERA_X, help="gantry x positions, m")
    ap.add_argument("--candidates", default=None, help="override [vision] candidate_types")
    ap.add_argument("--cache", type=Path, default=None, help="scenario cache (default: suite's)")
    ap.add_argument("--verdicts", action="store_true", help="print the hybrid's verdicts")
    ap.add_argument("--json", type=Path, default=None, help="also write the figures here")
    a = ap.parse_args()

    cfg = load_config(a.preset)
    over = {}
    if a.candidates:
        over["candidate_types"] = a.candidates
    confidences = [float(c) for c in a.confidence.split(",")] if a.confidence else []
    if len(confidences) == 1:
        over["confidence"] = confidences[0]
    if a.min_region_px is not None:
        over["min_region_px"] = a.min_region_px
    if over:
        cfg = cfg.with_(vision=over)
    camera_x = [float(v) for v in a.cameras.split(",")]
    det = OnnxDetector(
        a.model,
        imgsz=cfg.vision.imgsz or None,
        score_threshold=cfg.vision.decode_confidence,
        iou_threshold=cfg.vision.nms_iou,
    )
    # mode label -> (run_hybrid mode, config)
    runs = {}
    for m in a.modes.split(","):
        mcfg = (
            cfg.with_(vision={"check_withdrawn": m.endswith("+w")})
            if m.startswith("hybrid")
            else cfg
        )
        if m == "rules" or len(confidences) < 2:
            runs[m] = (m.split("+")[0], mcfg)
        else:
            for c in confidences:
                runs[f"{m}@{c:g}"] = (m.split("+")[0], mcfg.with_(vision={"confidence": c}))
    modes = list(runs)
    noises = a.noises.split(",")
    cache_dir = a.cache or default_cache_dir()
    v = cfg.vision
    print(
        f"model {_model_id(a.model)}, input {det.imgsz} px; preset {a.preset}: confidence "
        f"{v.confidence}, {v.min_consecutive_frames} frames, min_region_px {v.min_region_px}, "
        f"min_visible_share {v.min_visible_share}, check_withdrawn {v.check_withdrawn}; {a.rate} Hz x {a.duration:g} s, seeds {a.seeds}",
        flush=True,
    )
    modes_with_verdicts = next((m for m in modes if m.startswith("hybrid")), "")
    cases = {(n, m): [] for n in noises for m in modes}
    cost = {
        (n, m): {"frames": 0, "frames_verified": 0, "images": 0, "candidates": 0}
        for n in noises
        for m in modes
    }
    verdicts: dict[str, list[str]] = {n: [] for n in noises}
    t_start = time.perf_counter()
    t_images = 0.0
    n_computed = 0
    skipped: list[str] = []
    for kind in a.kinds.split(","):
        for seed in (int(s) for s in a.seeds.split(",")):
            try:
                world, _ = load_or_generate(
                    ScenarioKey(kind, seed, "clean", a.rate, a.duration), cache_dir
                )
            except RuntimeError as err:  # SUMO could not stage it: left out of every suite
                skipped.append(f"{kind} seed {seed}: {err}")
                print(f"{kind:>15} seed {seed}: not staged, left out", flush=True)
                continue
            lane_y = float(
                np.mean([ln.xy[:, 1].mean() for ln in world.lanes if ln.kind == "driving"])
            )
            cams = gantry_cameras(
                camera_x, lane_y, focal_px=FOCAL_16MM_PX, pitch_rad=CAMERA_PITCH, scale=a.scale
            )
            lighting = LIGHTINGS[seed % 4]
            images = SimulatedImages(
                world.recording,
                world.lanes,
                cams,
                wrecks_from_events(world.truth),
                style=Style(lighting=lighting, seed=seed),
            )
            shared: dict = {}  # (camera, world frame) -> detections, for every mode and suite
            for noise in noises:
                sc, _ = load_or_generate(
                    ScenarioKey(kind, seed, noise, a.rate, a.duration), cache_dir
                )
                times = sc.recording.frame_times
                if np.array_equal(times, world.recording.frame_times):
                    source, cache = images, shared
                else:  # frames differ from the world's: map by time, own cache
                    source, cache = MatchedFrames(images, times, world.recording.frame_times), {}
                rules = detect(sc.recording, sc.lanes, cfg)
                line = [f"{kind:>15} seed {seed} ({lighting:>5}) {noise:>8}:"]
                for m in modes:
                    before = len(cache)
                    t0 = time.perf_counter()
                    res = run_hybrid(
                        sc.recording,
                        sc.lanes,
                        runs[m][1],
                        detector=det.detect,
                        images=source,
                        mode=runs[m][0],
                        rule_events=rules,
                        cache=cache,
                    )
                    if len(cache) > before:
                        t_images += time.perf_counter() - t0
                        n_computed += len(cache) - before
                    cases[(noise, m)].append(ScenarioCase.from_meta(res.events, sc.truth, sc.meta))
                    c = cost[(noise, m)]
                    c["frames"] += res.frames_total
                    c["frames_verified"] += res.frames_verified
                    c["images"] += res.images_run
                    c["candidates"] += res.candidates
                    n_acc = sum(1 for e in res.events if e.type == "accident" and e.counts)
                    line.append(f"{m} {n_acc}")
                    if m == modes_with_verdicts:
                        verdicts[noise] += [
                            f"  {kind} seed {seed}:",
                            *_verdicts(rules, res.events),
                        ]
                n_true = sum(1 for e in sc.truth if e.type == "accident" and e.counts)
                print(" ".join(line) + f"; truth {n_true} accidents", flush=True)
    wall = time.perf_counter() - t_start
    print()
    print(
        f"{'suite':>9} {'mode':>12} {'TP':>4} {'FP':>4} {'FN':>4} {'P':>6} {'R':>6} {'F1':>6} "
        f"{'AP':>6} {'frames run':>11} {'images':>7} {'cand':>5}"
    )
    out: dict = {
        "model": _model_id(a.model),
        "preset": a.preset,
        "vision": {k: getattr(v, k) for k in v.__dataclass_fields__},
        "args": {k: str(val) for k, val in vars(a).items()},
        "skipped": skipped,
        "suites": {},
    }
    # every suite, then (with several) all suites pooled: the same scenarios' cases together
    suites = {noise: (noise,) for noise in noises}
    if len(noises) > 1:
        suites["pooled"] = tuple(noises)
    for name, members in suites.items():
        out["suites"][name] = {}
        for m in modes:
            pooled = [case for noise in members for case in cases[(noise, m)]]
            row = evaluate_many(pooled, types={"accident"}).row("accident")
            c = {k: sum(cost[(noise, m)][k] for noise in members) for k in cost[(members[0], m)]}
            share = c["frames_verified"] / c["frames"] if c["frames"] else 0.0
            print(
                f"{name:>9} {m:>12} {row.tp:4d} {row.fp:4d} {row.fn:4d} {_fmt(row.precision)} "
                f"{_fmt(row.recall)} {_fmt(row.f1)} {_fmt(row.ap)} {share:10.2%} "
                f"{c['images']:7d} {c['candidates']:5d}"
            )
            out["suites"][name][m] = {**row.to_dict(), **c, "verified_share": share}
    per_image = 1000 * t_images / n_computed if n_computed else 0.0
    print(
        f"\n{len(cases[(noises[0], modes[0])])} scenarios per suite, wall {wall:.0f} s; "
        f"{n_computed} images rendered + detected ({per_image:.1f} ms each)"
    )
    for s in skipped:
        print(f"left out: {s}")
    if a.verdicts:
        for noise in noises:
            print(f"\n{modes_with_verdicts} verdicts on rule accidents, {noise}:")
            print("\n".join(verdicts[noise]))
    out["wall_s"], out["ms_per_image"] = wall, per_image
    if a.json:
        a.json.write_text(json.dumps(out, indent=2, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
