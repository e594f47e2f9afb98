"""Train the verifier on REAL accident frames: re-split by clip, pre-train, fine-tune, score.

Data: the Roboflow "Accident detection model" dataset (CC BY 4.0, 1,258 CCTV / dashcam frames,
``../shared/data/accident-images/roboflow-accident-detection-v1``; see docs/vision.md for the
credit). Its exported splits mix frames of one clip, so it is re-split by clip here exactly as
``roadwatch dataset build SOURCE --out DIR --fractions 0.7,0.15,0.15`` does (the clip of a frame
from its file name, :func:`roadwatch.io.yolo.sequence_of`).

Training set: the real training clips, plus ``--copies`` photometrically degraded copies of each
(blur, resolution loss, JPEG, colour, night, fog, rain: :mod:`roadwatch.vision.augment`), plus
``--synthetic`` rendered motorway frames (:mod:`roadwatch.vision.synth`, seeds from 1000: the
gantry geometry the real set lacks, and they keep the synthetic skill the hybrid needs).
Ultralytics adds geometry and HSV (``scale`` 0.6, mosaic, flips). Validation (the checkpoint
choice) and test are real clips only.

Start (synthetic pre-training): ``--init-onnx`` rebuilds the shipped demo model's weights (its
``.pt`` was not kept; :func:`roadwatch.vision.train.weights_from_onnx` puts the ONNX export's
fused weights back into the reduced YOLOv8 definition, exactly: same detections), so the ~3 h of
CPU the demo model took on synthetic renders is the pre-training. ``--init`` takes a ``.pt``
instead; with neither, the reduced definition from scratch. No other pretrained weights: none
with a licence that allows shipping the result are obtainable offline here. Then the ONNX export
is scored with ``roadwatch dataset eval``'s code on the real val and test clips.

The run of this session (one torch thread, ``nice -n 19``, on a 2-core machine shared by six
jobs: the process got about 30 % of one core; ``--hours`` is wall time). Its start weights
``runs/real_model/demo_init.pt`` had been written by ``weights_from_onnx`` from the demo model
beforehand, which is what ``--init-onnx src/roadwatch/models/accident_demo.onnx`` does:

    nohup nice -n 19 env OMP_NUM_THREADS=1 .venv-train/bin/python scripts/train_real_model.py \
        --init runs/real_model/demo_init.pt --imgsz 320 --copies 1 \
        --synthetic 50 --hours 0.95 --threads 1 --work runs/real_model > runs/real_model.log 2>&1 &

Rendering a synthetic frame took ~5 s of wall time on that machine, hence only 50 of them.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from roadwatch.evaluate.scoring import EVAL_DECODE_SCORE, predict_dataset, score_predictions
from roadwatch.io.yolo import read_yolo, write_yolo_dataset
from roadwatch.vision.augment import degrade
from roadwatch.vision.dataset import (
    DEFAULT_FRACTIONS,
    SPLITS,
    LabelledImage,
    composition,
    split_by_sequence,
)
from roadwatch.vision.onnx_detector import OnnxDetector
from roadwatch.vision.train import (
    REDUCED_MAX_CHANNELS,
    REDUCED_WIDTH,
    export_onnx,
    limit_torch_threads,
    recipe,
    reduced_model_yaml,
    resume,
    train,
    weights_from_onnx,
    widen_weights,
)

sys.path.insert(0, str(Path(__file__).resolve().parent))
from train_demo_model import render_items

ROOT = Path(__file__).resolve().parents[1]
SOURCE = ROOT.parent / "shared" / "data" / "accident-images" / "roboflow-accident-detection-v1"
#: Shares of the clip split: more validation and test frames than the paper's 80/10/10, since
#: ~35 clips at 10 % would leave 3-4 clips to calibrate and to test on.
FRACTIONS = DEFAULT_FRACTIONS
#: Confidences at which the real-clip figures are printed (the default preset's and the paper's).
REPORT_CONFIDENCES = (0.4, 0.8)


def real_split(source: Path, seed: int) -> tuple[list[LabelledImage], np.ndarray]:
    items = read_yolo(source)
    acc = np.array([it.has_accident for it in items])
    split = split_by_sequence([it.sequence for it in items], acc, fractions=FRACTIONS, seed=seed)
    rows = composition(split, acc, [len(it.classes) for it in items], [it.sequence for it in items])
    for r in rows:
        print(
            f"  {r.split:>6}: {r.sequences:3d} clips {r.total:5d} frames {r.accident:4d} accident "
            f"({100 * r.accident_share:.1f} %) {r.boxes:4d} boxes"
        )
    return items, split


def degraded_copies(items: list[LabelledImage], copies: int, seed: int) -> list[LabelledImage]:
    import io

    from PIL import Image

    rng = np.random.default_rng(seed)
    out = []
    for it in items:
        with Image.open(it.path) as im:
            base = im.convert("RGB")
        for c in range(copies):
            img, _ = degrade(base, rng)
            buf = io.BytesIO()
            img.save(buf, format="JPEG", quality=95)
            out.append(
                LabelledImage(
                    name=f"{it.name}__aug{c}",
                    sequence=it.sequence,
                    width=it.width,
                    height=it.height,
                    boxes=it.boxes,
                    classes=it.classes,
                    data=buf.getvalue(),
                )
            )
    return out


def report(model: Path, items: list[LabelledImage], split: np.ndarray, imgsz: int) -> None:
    """Box AP, image AUC and the verdicts at the report confidences and at the calibrated one:
    the score that flags at most 5 % of the normal val frames (``vision.confidence``), applied
    unchanged to the test clips."""
    det = OnnxDetector(model, imgsz=imgsz, score_threshold=EVAL_DECODE_SCORE)
    calibrated = None
    for k in (1, 2):
        part = [it for it, s in zip(items, split, strict=True) if s == k]
        pred = predict_dataset(det, part)
        if calibrated is None:
            calibrated = score_predictions(part, pred, confidence=0.5).fpr5_confidence
            print(f"calibrated on the val clips: confidence {calibrated:.3f} flags <= 5 % normal")
        for conf in (*REPORT_CONFIDENCES, calibrated):
            sc = score_predictions(part, pred, confidence=conf)
            print(
                f"{model.name} real {SPLITS[k]} ({sc.images} frames): box AP50 {sc.box_ap50:.3f} "
                f"AP50-95 {sc.box_ap50_95:.3f} image AUC {sc.image_auc:.3f} AP {sc.image_ap:.3f}"
                f" | at {conf:.3f}: box P {sc.box_precision:.3f} R {sc.box_recall:.3f}, accident "
                f"images flagged {sc.image_recall:.3f}, normal {sc.normal_flagged:.3f}"
                f" | {sc.ms_per_image:.1f} ms/image"
            )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--source", type=Path, default=SOURCE)
    ap.add_argument("--work", type=Path, default=ROOT / "runs" / "real_model")
    ap.add_argument("--seed", type=int, default=0, help="seed of the clip split and the copies")
    ap.add_argument("--copies", type=int, default=1, help="degraded copies per real train frame")
    ap.add_argument("--synthetic", type=int, default=400, help="rendered frames added to train")
    ap.add_argument("--imgsz", type=int, default=320)
    ap.add_argument("--epochs", type=int, default=60)
    ap.add_argument("--hours", type=float, default=None, help="train for this long instead (h)")
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--workers", type=int, default=2, help="data-loader processes")
    ap.add_argument("--init", type=Path, default=None, help="start from these weights (.pt)")
    ap.add_argument("--init-onnx", type=Path, default=None, help="start from this ONNX export")
    ap.add_argument("--threads", type=int, default=None, help="torch CPU threads")
    ap.add_argument(
        "--max-channels",
        type=int,
        default=REDUCED_MAX_CHANNELS,
        help="channel cap of the model definition: 256 is the reduced demo model, 1024 "
        "ultralytics' YOLOv8n (3.0 M parameters); with --init-onnx of the reduced model, the "
        "wider model starts from its weights where they fit (vision.train.widen_weights)",
    )
    ap.add_argument("--eval-only", type=Path, default=None, help="only score this ONNX model")
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override one ultralytics training argument of the recipe (repeatable), e.g. "
        "--set mixup=0.15 --set cos_lr=true",
    )
    ap.add_argument(
        "--train-on-val",
        action="store_true",
        help="train on the validation clips too (their frames also stay the validation set "
        "ultralytics reports each epoch on) and export the last epoch, not the best: for a fixed "
        "schedule chosen on earlier runs; then only the test clips' figures are honest",
    )
    ap.add_argument(
        "--patience",
        type=int,
        default=100,
        help="stop after this many epochs without a better val fitness",
    )
    ap.add_argument(
        "--resume",
        type=Path,
        default=None,
        help="continue this run's checkpoint (its weights/last.pt, with the optimiser state) in WORK, "
        "rebuilding WORK's dataset first when it is missing; then score",
    )
    a = ap.parse_args()
    if a.threads:
        os.environ["OMP_NUM_THREADS"] = str(a.threads)
    print("real frames, split by clip:")
    items, split = real_split(a.source, a.seed)
    if a.eval_only:
        report(a.eval_only, items, split, a.imgsz)
        return 0
    if a.resume:
        last = a.work / "train" / "weights" / "last.pt"
        if not (a.work / "dataset" / "data.yaml").is_file():
            build_dataset(a, items, split)  # the same seed gives the same frames and copies
        if a.resume.resolve() != last.resolve():
            last.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(a.resume, last)
        if a.threads:
            limit_torch_threads(a.threads)
        return finish(resume(last, imgsz=a.imgsz), a, items, split)
    data_yaml = build_dataset(a, items, split)
    model = a.init or reduced_model_yaml(
        a.work / "yolov8n-accident-real.yaml",
        nc=1,
        width=REDUCED_WIDTH,
        max_channels=a.max_channels,
    )
    if a.init_onnx:
        reduced = reduced_model_yaml(a.work / "yolov8n-init.yaml", nc=1)
        init = weights_from_onnx(a.init_onnx, reduced, a.work / "init_from_onnx.pt")
        if a.max_channels == REDUCED_MAX_CHANNELS:
            model = init
        else:
            model, n = widen_weights(init, model, a.work / "init_widened.pt")
            print(f"start weights: {n} tensors from {a.init_onnx} (widened)")
    if a.threads:
        limit_torch_threads(a.threads)
    t0 = time.perf_counter()
    result = train(
        data_yaml,
        a.work,
        model=model,
        imgsz=a.imgsz,
        epochs=a.epochs,
        batch=a.batch,
        workers=a.workers,
        seed=a.seed,
        patience=a.patience,
        extra={**recipe(fine_tune=bool(a.init or a.init_onnx), hours=a.hours), **overrides(a.set)},
    )
    print(f"trained in {time.perf_counter() - t0:.0f} s: {result.weights}")
    return finish(result, a, items, split)


def overrides(pairs: list[str]) -> dict[str, object]:
    """``KEY=VALUE`` strings as ultralytics arguments, each value read as YAML (numbers,
    booleans, strings)."""
    import yaml

    out: dict[str, object] = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise SystemExit(f"--set wants KEY=VALUE, got {pair!r}")
        out[key.strip()] = yaml.safe_load(value)
    return out


def build_dataset(a: argparse.Namespace, items: list[LabelledImage], split: np.ndarray) -> Path:
    """WORK/dataset: every real frame in its clip split, plus (train) the degraded copies and
    the synthetic renders; returns its data.yaml."""
    t0 = time.perf_counter()
    train_items = [it for it, s in zip(items, split, strict=True) if s == 0]
    # --train-on-val: the validation clips' frames once more, as training frames
    val_copies = [
        dataclasses.replace(it, name=f"{it.name}__trainval")
        for it, s in zip(items, split, strict=True)
        if s == 1 and a.train_on_val
    ]
    extra = (
        val_copies
        + degraded_copies(train_items + val_copies, a.copies, a.seed)
        + render_items(a.synthetic, 1000)
    )
    all_items = items + extra
    all_split = np.concatenate([split, np.zeros(len(extra), dtype=np.int8)])
    data_yaml = write_yolo_dataset(all_items, all_split, a.work / "dataset", overwrite=True)
    print(
        f"training set: {len(train_items)} real + {len(extra)} copies / synthetic frames "
        f"({time.perf_counter() - t0:.0f} s)"
    )
    return data_yaml


def finish(result, a: argparse.Namespace, items: list[LabelledImage], split: np.ndarray) -> int:
    """Copy the export to WORK/accident_real.onnx and score it on the real val and test clips."""
    out = a.work / "accident_real.onnx"
    onnx = result.onnx
    if a.train_on_val:  # its "best" epoch was chosen on frames it trained on: take the last
        onnx = export_onnx(result.run_dir / "weights" / "last.pt", imgsz=a.imgsz)
    shutil.copyfile(onnx, out)
    print(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB)")
    report(out, items, split, a.imgsz)
    return 0


if __name__ == "__main__":
    sys.exit(main())
