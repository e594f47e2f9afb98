"""Scoring an image model on a labelled dataset (``roadwatch dataset eval``).

Every image goes through :class:`~roadwatch.vision.onnx_detector.OnnxDetector` one at a time (the
time per image is letterbox + forward + decode + NMS, the image already decoded); only class 0
(accident) detections count. Box metrics match detections to the true boxes
(:mod:`roadwatch.evaluate.images`); image metrics use the best accident score of each image (0
for an image without a detection) against "has an accident box".
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from roadwatch.evaluate.images import (
    DEFAULT_IOU,
    CalibrationBin,
    calibration_table,
    expected_calibration_error,
    image_ap,
    image_ap_range,
    match_boxes,
    precision_recall_at,
    ranking_ap,
    roc_auc,
    threshold_at_false_positive_rate,
)
from roadwatch.io.yolo import load_image
from roadwatch.vision.dataset import LabelledImage
from roadwatch.vision.decode import Detections
from roadwatch.vision.onnx_detector import OnnxDetector

#: Decoding score threshold while scoring: low, so the AP sees the whole ranking (ultralytics'
#: validation uses 0.001 too).
EVAL_DECODE_SCORE = 0.001
#: Class index of an accident box.
ACCIDENT_CLASS = 0


@dataclass(frozen=True)
class DatasetScore:
    """Figures of one model on one dataset. Box AP at IoU 0.5 and averaged over 0.5:0.95; image
    AUC / AP of the best score per image; at ``confidence``: box precision / recall and the
    image-level share of accident images flagged (``image_recall``) and of normal images
    flagged (``normal_flagged``); calibration tables per 0.1 score bin (boxes: share of the
    detections that match a true box; images: share of the images that hold an accident) and
    their expected calibration error; ``fpr5_confidence``: the lowest image score threshold that
    flags at most 5 % of the normal images, and ``fpr5_image_recall`` the share of accident
    images it flags; time per image, ms (median and mean)."""

    images: int
    accident_images: int
    boxes: int
    detections: int
    confidence: float
    box_ap50: float
    box_ap50_95: float
    image_auc: float
    image_ap: float
    box_precision: float
    box_recall: float
    image_recall: float
    normal_flagged: float
    box_calibration: tuple[CalibrationBin, ...]
    image_calibration: tuple[CalibrationBin, ...]
    box_ece: float
    image_ece: float
    fpr5_confidence: float
    fpr5_image_recall: float
    ms_per_image: float
    ms_per_image_mean: float

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for key, value in self.__dict__.items():
            if isinstance(value, tuple):
                out[key] = [b.to_dict() for b in value]
            elif isinstance(value, float) and math.isnan(value):
                out[key] = None
            else:
                out[key] = value
        return out


@dataclass(frozen=True)
class Predictions:
    """Detections of a model on a dataset, flattened: boxes ``(n, 4)`` px, scores ``(n,)``, the
    image index of each; ``best`` the best accident score per image; ``ms`` time per image."""

    boxes: np.ndarray
    scores: np.ndarray
    image_ids: np.ndarray
    best: np.ndarray
    ms: np.ndarray


def predict_dataset(detector: OnnxDetector, items: Sequence[LabelledImage]) -> Predictions:
    """Run ``detector`` on every image of ``items`` (one image per call, timed)."""
    boxes, scores, ids, best, ms = [], [], [], [], []
    for k, it in enumerate(items):
        image = _image_of(it)
        t0 = time.perf_counter()
        det: Detections = detector.detect([image])[0]
        ms.append((time.perf_counter() - t0) * 1000.0)
        acc = det.select(det.classes == ACCIDENT_CLASS)
        boxes.append(acc.boxes.reshape(-1, 4))
        scores.append(acc.scores)
        ids.append(np.full(len(acc), k, dtype=np.int64))
        best.append(float(acc.scores.max()) if len(acc) else 0.0)
    return Predictions(
        boxes=np.concatenate(boxes) if boxes else np.zeros((0, 4)),
        scores=np.concatenate(scores) if scores else np.zeros(0),
        image_ids=np.concatenate(ids) if ids else np.zeros(0, dtype=np.int64),
        best=np.asarray(best, dtype=np.float64),
        ms=np.asarray(ms, dtype=np.float64),
    )


def _image_of(it: LabelledImage) -> np.ndarray:
    if it.path is not None:
        return load_image(it.path)
    import io

    from PIL import Image

    with Image.open(io.BytesIO(it.data or b"")) as im:
        return np.asarray(im.convert("RGB"))


def score_predictions(
    items: Sequence[LabelledImage], pred: Predictions, *, confidence: float
) -> DatasetScore:
    """The figures of :class:`DatasetScore` from predictions on ``items`` (same order)."""
    gt_boxes = [it.boxes[it.classes == ACCIDENT_CLASS] for it in items]
    gt = np.concatenate(gt_boxes) if gt_boxes else np.zeros((0, 4))
    gt_ids = np.concatenate([np.full(len(b), k) for k, b in enumerate(gt_boxes)] or [[]])
    has_acc = np.array([len(b) > 0 for b in gt_boxes], dtype=bool)
    args = (pred.boxes, pred.scores, pred.image_ids, gt, gt_ids)
    hit = match_boxes(*args, iou=DEFAULT_IOU)
    precision, recall = precision_recall_at(*args, threshold=confidence)
    flagged = pred.best >= confidence
    box_cal = tuple(calibration_table(pred.scores, hit))
    image_cal = tuple(calibration_table(pred.best, has_acc))
    t5, r5, _ = threshold_at_false_positive_rate(pred.best, has_acc)
    return DatasetScore(
        images=len(items),
        accident_images=int(has_acc.sum()),
        boxes=len(gt),
        detections=len(pred.scores),
        confidence=float(confidence),
        box_ap50=image_ap(*args),
        box_ap50_95=image_ap_range(*args),
        image_auc=roc_auc(pred.best, has_acc),
        image_ap=ranking_ap(pred.best, has_acc),
        box_precision=precision,
        box_recall=recall,
        image_recall=float(flagged[has_acc].mean()) if has_acc.any() else math.nan,
        normal_flagged=float(flagged[~has_acc].mean()) if (~has_acc).any() else math.nan,
        box_calibration=box_cal,
        image_calibration=image_cal,
        box_ece=expected_calibration_error(list(box_cal)),
        image_ece=expected_calibration_error(list(image_cal)),
        fpr5_confidence=t5,
        fpr5_image_recall=r5,
        ms_per_image=float(np.median(pred.ms)) if len(pred.ms) else math.nan,
        ms_per_image_mean=float(pred.ms.mean()) if len(pred.ms) else math.nan,
    )
