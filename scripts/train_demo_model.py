"""Retrain the demo accident model shipped as ``src/roadwatch/models/accident_demo.onnx``.

SYNTHETIC: the frames are renderings of random motorway scenes (roadwatch.vision.synth), not
camera images; the model only demonstrates the pipeline end to end and is no accident detector
for real cameras. Needs the ``train`` extra (ultralytics, torch, onnx, onnxslim); runs offline on
the CPU. Steps: render frames -> YOLO dataset (80/10/10 by sequence, stratified) -> train a
reduced YOLOv8 (width 0.25, depth 0.33, channels capped at 64: 0.9 M parameters) -> export ONNX
-> image-level AP@0.5 and P/R at confidence 0.8 (and at ``--low-confidence``) on the test split
and on ``--heldout`` fresh frames (seeds from 500,000, never used in training), per condition,
with roadwatch's own onnxruntime inference.

The shipped model was made by exactly these three commands (one torch thread pinned to one core
of a 2-core machine shared with other jobs): 16 epochs from scratch (66.5 min), 7 more from those
weights (27 min) and 23 more from the second stage's (84.4 min; held-out AP@0.5 0.852 after the
second stage, 0.944 after the third); the third output was copied to ``src/roadwatch/models/``.
Each stage restarts the learning-rate schedule from its ``--init`` weights. ``--hours`` lets
ultralytics fit the epochs to the time, so a rerun elsewhere gives a similar model, not a
bit-identical one; on a GPU the whole schedule takes minutes.

    taskset -c 1 env OMP_NUM_THREADS=1 .venv-train/bin/python scripts/train_demo_model.py \
        --frames 2500 --imgsz 416 --epochs 40 --hours 1.1 --threads 1 --heldout 300 \
        --work runs/demo_model6 --output runs/demo_model6/accident_demo.onnx
    cp runs/demo_model6/train/weights/best.pt runs/demo_model6/stage1_best.pt
    mkdir -p runs/demo_model6b && ln -sfn ../demo_model6/dataset runs/demo_model6b/dataset
    taskset -c 1 env OMP_NUM_THREADS=1 .venv-train/bin/python scripts/train_demo_model.py \
        --skip-render --init runs/demo_model6/stage1_best.pt --imgsz 416 --epochs 10 \
        --hours 0.45 --threads 1 --heldout 300 \
        --work runs/demo_model6b --output runs/demo_model6b/accident_demo.onnx
    cp runs/demo_model6b/train/weights/best.pt runs/demo_model6b/stage2_best.pt
    mkdir -p runs/demo_model6c && ln -sfn ../demo_model6/dataset runs/demo_model6c/dataset
    taskset -c 1 env OMP_NUM_THREADS=1 .venv-train/bin/python scripts/train_demo_model.py \
        --skip-render --init runs/demo_model6b/stage2_best.pt --imgsz 416 --epochs 30 \
        --hours 1.4 --threads 1 --heldout 300 \
        --work runs/demo_model6c --output runs/demo_model6c/accident_demo.onnx
"""

from __future__ import annotations

import argparse
import io
import os
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from roadwatch.evaluate.images import image_ap, precision_recall_at
from roadwatch.io.yolo import load_image, read_yolo, write_yolo_dataset
from roadwatch.vision import demo_model_path
from roadwatch.vision.dataset import LabelledImage, composition, split_by_sequence
from roadwatch.vision.onnx_detector import OnnxDetector
from roadwatch.vision.synth import random_frame
from roadwatch.vision.train import (
    REDUCED_MAX_CHANNELS,
    REDUCED_WIDTH,
    limit_torch_threads,
    recipe,
    reduced_model_yaml,
    train,
)

ROOT = Path(__file__).resolve().parents[1]
DEMO_MODEL = demo_model_path()
#: Confidence at which the verifier counts a detection (the paper's 0.8).
VERIFY_CONFIDENCE = 0.8
#: First seed of the held-out frames (training renders seeds from ``--seed``, 1000, up; the same
#: seeds as ``benchmarks/vision.py``).
HELD_OUT_SEED = 500_000


def render_items(n_frames: int, seed0: int) -> list[LabelledImage]:
    """``n_frames`` random synthetic frames (seeds from ``seed0``), JPEG quality 90, one sequence
    each."""
    items = []
    for k in range(n_frames):
        seed = seed0 + k
        rendered, _spec = random_frame(seed)
        buf = io.BytesIO()
        rendered.image.save(buf, format="JPEG", quality=90)
        w, h = rendered.image.size
        items.append(
            LabelledImage(
                name=f"synth_{seed:06d}",
                sequence=f"synth_{seed:06d}",
                width=w,
                height=h,
                boxes=rendered.boxes,
                classes=np.zeros(len(rendered.boxes), dtype=np.int64),
                data=buf.getvalue(),
            )
        )
    return items


def render_dataset(n_frames: int, out: Path, seed0: int) -> Path:
    t0 = time.perf_counter()
    items = render_items(n_frames, seed0)
    acc = np.array([it.has_accident for it in items])
    splits = split_by_sequence([it.sequence for it in items], acc, seed=seed0)
    print(f"rendered {n_frames} frames in {time.perf_counter() - t0:.0f} s")
    for row in composition(splits, acc):
        print(
            f"  {row.split:>6}: {row.accident:4d} accident  {row.no_accident:4d} no accident  "
            f"{row.total:4d} total  {100 * row.accident_share:5.1f} % with an accident"
        )
    return write_yolo_dataset(items, splits, out, overwrite=True)


def _scores(pb, ps, pi, gb, gi, low: float) -> dict[str, float]:
    args = tuple(np.concatenate(x) if x else np.zeros((0, 4)) for x in (pb, ps, pi, gb, gi))
    ap = image_ap(*args, iou=0.5)
    p, r = precision_recall_at(*args, threshold=VERIFY_CONFIDENCE, iou=0.5)
    pl, rl = precision_recall_at(*args, threshold=low, iou=0.5)
    return {
        "ap50": ap,
        f"P@{VERIFY_CONFIDENCE}": p,
        f"R@{VERIFY_CONFIDENCE}": r,
        f"P@{low}": pl,
        f"R@{low}": rl,
        "boxes": float(len(args[3])),
    }


def evaluate_onnx(model: Path, dataset: Path, imgsz: int, low: float) -> dict[str, float]:
    test = [
        it for it in read_yolo(dataset) if it.path is not None and it.path.parent.name == "test"
    ]
    det = OnnxDetector(model, imgsz=imgsz, score_threshold=0.001)
    pb, ps, pi, gb, gi = [], [], [], [], []
    t0 = time.perf_counter()
    for k, it in enumerate(test):
        (d,) = det.detect([load_image(it.path)])
        pb.append(d.boxes)
        ps.append(d.scores)
        pi.append(np.full(len(d), k))
        gb.append(it.boxes)
        gi.append(np.full(len(it.boxes), k))
    ms = (time.perf_counter() - t0) / max(1, len(test)) * 1000
    return {**_scores(pb, ps, pi, gb, gi, low), "ms_per_frame": ms, "frames": len(test)}


def evaluate_held_out(model: Path, n_frames: int, imgsz: int, low: float) -> None:
    """AP@0.5 and P/R on ``n_frames`` fresh frames (seeds from :data:`HELD_OUT_SEED`), overall
    and per lighting and weather; printed."""
    det = OnnxDetector(model, imgsz=imgsz, score_threshold=0.001)
    per: dict[str, list] = {}
    rows = []
    for k in range(n_frames):
        rendered, spec = random_frame(HELD_OUT_SEED + k)
        (d,) = det.detect([np.asarray(rendered.image)])
        item = (
            d.boxes,
            d.scores,
            np.full(len(d), k),
            rendered.boxes,
            np.full(len(rendered.boxes), k),
        )
        rows.append(item)
        for key in ("all", spec.lighting, spec.weather):
            per.setdefault(key, []).append(item)
    for key in ("all", "day", "dusk", "night", "clear", "rain", "fog"):
        if key not in per:
            continue
        items = per[key]
        sc = _scores(*(list(col) for col in zip(*items, strict=True)), low)
        print(
            f"held-out {key:>5} ({len(items):3d} frames, {int(sc.pop('boxes')):3d} accidents): "
            + ", ".join(f"{k} {v:.3f}" for k, v in sc.items())
        )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=2000)
    ap.add_argument("--epochs", type=int, default=40)
    ap.add_argument("--imgsz", type=int, default=416)
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--work", type=Path, default=ROOT / "runs" / "demo_model")
    ap.add_argument("--output", type=Path, default=DEMO_MODEL)
    ap.add_argument("--skip-render", action="store_true", help="reuse the rendered dataset")
    ap.add_argument("--hours", type=float, default=None, help="train for this long instead (h)")
    ap.add_argument("--init", type=Path, default=None, help="start from these weights (.pt)")
    ap.add_argument("--render-only", action="store_true", help="only render the dataset")
    ap.add_argument("--width", type=float, default=REDUCED_WIDTH, help="width multiplier")
    ap.add_argument("--max-channels", type=int, default=REDUCED_MAX_CHANNELS)
    ap.add_argument("--threads", type=int, default=None, help="torch CPU threads for training")
    ap.add_argument("--heldout", type=int, default=0, help="also score this many fresh frames")
    ap.add_argument("--low-confidence", type=float, default=0.4, help="second P/R threshold")
    ap.add_argument("--eval-only", action="store_true", help="only score --output")
    a = ap.parse_args()
    if a.threads:
        os.environ["OMP_NUM_THREADS"] = str(a.threads)
    if a.eval_only:
        print(
            "test split: "
            + ", ".join(
                f"{k} {v:.3f}"
                for k, v in evaluate_onnx(
                    a.output, a.work / "dataset", a.imgsz, a.low_confidence
                ).items()
            )
        )
        if a.heldout:
            evaluate_held_out(a.output, a.heldout, a.imgsz, a.low_confidence)
        return 0
    dataset = a.work / "dataset"
    if not a.skip_render:
        render_dataset(a.frames, dataset, a.seed)
    if a.render_only:
        return 0
    model = a.init or reduced_model_yaml(
        a.work / "yolov8n-accident-demo.yaml", nc=1, width=a.width, max_channels=a.max_channels
    )
    if a.threads:
        limit_torch_threads(a.threads)
    t0 = time.perf_counter()
    result = train(
        dataset / "data.yaml",
        a.work,
        model=model,
        imgsz=a.imgsz,
        epochs=a.epochs,
        batch=a.batch,
        seed=a.seed,
        extra=recipe(fine_tune=bool(a.init), hours=a.hours),
    )
    print(f"trained in {time.perf_counter() - t0:.0f} s: {result.weights}")
    a.output.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(result.onnx, a.output)
    print(f"wrote {a.output} ({a.output.stat().st_size / 1e6:.2f} MB)")
    scores = evaluate_onnx(a.output, dataset, a.imgsz, a.low_confidence)
    print("test split: " + ", ".join(f"{k} {v:.3f}" for k, v in scores.items()))
    if a.heldout:
        evaluate_held_out(a.output, a.heldout, a.imgsz, a.low_confidence)
    return 0


if __name__ == "__main__":
    sys.exit(main())
