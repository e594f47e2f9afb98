"""Image stage figures: ONNX inference ms/frame (640 and 1280, YOLOv8n size) vs ultralytics'
own predict on the same model, and the demo model's size, speed and image-level AP@0.5 / P / R at
confidence 0.8 on held-out SYNTHETIC frames (seeds the training never saw).

Run with the train environment (ultralytics is needed for the comparison and the export):

    .venv-train/bin/python benchmarks/vision.py [--frames 200] [--repeats 10]

Without ultralytics (``.venv/bin/python``) only the demo-model part runs.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from roadwatch.evaluate.images import image_ap, precision_recall_at
from roadwatch.vision.onnx_detector import OnnxDetector
from roadwatch.vision.synth import random_frame

ROOT = Path(__file__).resolve().parents[1]
DEMO_MODEL = ROOT / "src" / "roadwatch" / "models" / "accident_demo.onnx"
#: First seed of the held-out frames (training used seeds from 1000 up, a few thousand at most).
HELD_OUT_SEED = 500_000
CONFIDENCE = 0.8
#: The default preset's confidence (tuned to the demo model's scores).
DEFAULT_CONFIDENCE = 0.4


def time_onnx(det: OnnxDetector, images: list[np.ndarray], repeats: int) -> float:
    det.detect(images[:1])  # warm-up
    t0 = time.perf_counter()
    for _ in range(repeats):
        for im in images:
            det.detect([im])
    return (time.perf_counter() - t0) / (repeats * len(images)) * 1000.0


def demo_model(frames: int, repeats: int) -> None:
    if not DEMO_MODEL.is_file():
        print(f"no demo model at {DEMO_MODEL}")
        return
    det = OnnxDetector(DEMO_MODEL, score_threshold=0.001)
    pb, ps, pi, gb, gi = [], [], [], [], []
    images = []
    n_acc = 0
    for k in range(frames):
        rendered, spec = random_frame(HELD_OUT_SEED + k)
        im = np.asarray(rendered.image)
        images.append(im)
        (d,) = det.detect([im])
        pb.append(d.boxes)
        ps.append(d.scores)
        pi.append(np.full(len(d), k))
        gb.append(rendered.boxes)
        gi.append(np.full(len(rendered.boxes), k))
        n_acc += spec.accident
    args = tuple(np.concatenate(x) for x in (pb, ps, pi, gb, gi))
    ap50 = image_ap(*args, iou=0.5)
    p, r = precision_recall_at(*args, threshold=CONFIDENCE, iou=0.5)
    p4, r4 = precision_recall_at(*args, threshold=DEFAULT_CONFIDENCE, iou=0.5)
    size_mb = DEMO_MODEL.stat().st_size / 1e6
    ms = time_onnx(det, images[: min(10, len(images))], repeats)
    print(
        f"demo model {DEMO_MODEL.name}: {size_mb:.2f} MB, input {det.imgsz} px, providers {det.providers}"
    )
    print(
        f"  held-out synthetic frames: {frames} ({n_acc} with an accident, {len(args[3])} boxes): "
        f"AP@0.5 {ap50:.3f}, precision {p:.3f}, recall {r:.3f} at confidence {CONFIDENCE} "
        f"(paper), {p4:.3f} / {r4:.3f} at {DEFAULT_CONFIDENCE} (default preset)"
    )
    print(f"  {ms:.1f} ms/frame (960x600 image, letterbox + forward + decode + NMS, CPU)")


def yolov8n_comparison(repeats: int) -> None:
    try:
        from roadwatch.vision.train import offline_environment

        offline_environment()
        import torch
        from ultralytics import YOLO
    except ImportError:
        print("ultralytics not installed: skipping the YOLOv8n comparison (use .venv-train)")
        return
    torch.set_num_threads(2)
    images = [
        np.asarray(random_frame(HELD_OUT_SEED + 10_000 + k, scale=1.0)[0].image) for k in range(4)
    ]
    with tempfile.TemporaryDirectory() as tmp:
        model = YOLO("yolov8n.yaml", task="detect")  # YOLOv8n size, untrained: timing only
        pt = Path(tmp) / "yolov8n.pt"
        model.save(str(pt))
        print("YOLOv8n (3.2 M parameters, 80 classes), 1920x1200 input images, CPU:")
        print(
            f"{'imgsz':>6} {'roadwatch onnx':>15} {'ultralytics pt':>15} {'ultralytics onnx':>17} {'ratio pt/ours':>14}"
        )
        for imgsz in (640, 1280):
            onnx = Path(
                YOLO(str(pt)).export(
                    format="onnx", imgsz=imgsz, dynamic=False, simplify=True, device="cpu"
                )
            )
            ours = time_onnx(OnnxDetector(onnx, score_threshold=0.25), images, repeats)
            yp = YOLO(str(pt), task="detect")
            yo = YOLO(str(onnx), task="detect")
            res = {}
            for name, y in (("pt", yp), ("onnx", yo)):
                y.predict(images[0], imgsz=imgsz, device="cpu", verbose=False)
                t0 = time.perf_counter()
                for _ in range(repeats):
                    for im in images:
                        y.predict(im[:, :, ::-1], imgsz=imgsz, device="cpu", verbose=False)
                res[name] = (time.perf_counter() - t0) / (repeats * len(images)) * 1000.0
            print(
                f"{imgsz:6d} {ours:12.1f} ms {res['pt']:12.1f} ms {res['onnx']:14.1f} ms {res['pt'] / ours:13.2f}x"
            )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=200, help="held-out synthetic frames for AP")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--skip-yolov8n", action="store_true")
    ap.add_argument("--skip-demo", action="store_true")
    a = ap.parse_args()
    if not a.skip_demo:
        demo_model(a.frames, a.repeats)
    if not a.skip_yolov8n:
        yolov8n_comparison(a.repeats)
    return 0


if __name__ == "__main__":
    sys.exit(main())
