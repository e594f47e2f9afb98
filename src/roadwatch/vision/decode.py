"""Decoding of the YOLOv8 detection head and non-maximum suppression, in numpy.

The exported YOLOv8 head gives one tensor of shape ``(batch, 4 + nc, anchors)``: for every anchor
the box centre ``cx, cy`` and size ``w, h`` in input pixels, then one sigmoid score per class (no
separate objectness). Decoding keeps, per anchor, the best class and its score, drops scores under
the threshold, turns boxes into corners and runs class-aware greedy NMS.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from roadwatch.errors import InputError

#: Default score threshold for decoding (the verifier applies its own, higher one later), 0..1.
DEFAULT_SCORE_THRESHOLD = 0.25
#: Default IoU above which the lower-scoring of two same-class boxes is suppressed, 0..1.
DEFAULT_IOU_THRESHOLD = 0.45
#: Most boxes that enter NMS per image (highest scores first); bounds the O(n^2) IoU matrix.
MAX_NMS_CANDIDATES = 3000
#: Most boxes kept per image after NMS.
MAX_DETECTIONS = 300


@dataclass(frozen=True, eq=False)
class Detections:
    """Boxes of one image: ``boxes`` ``(n, 4)`` x1, y1, x2, y2 in pixels (float64),
    ``scores`` ``(n,)`` 0..1, ``classes`` ``(n,)`` int64 class index; sorted by score, best first."""

    boxes: np.ndarray
    scores: np.ndarray
    classes: np.ndarray

    def __len__(self) -> int:
        return int(self.scores.shape[0])

    @classmethod
    def empty(cls) -> Detections:
        return cls(np.zeros((0, 4)), np.zeros(0), np.zeros(0, dtype=np.int64))

    def select(self, mask: np.ndarray) -> Detections:
        """The detections where ``mask`` (bool or index array) holds."""
        return Detections(self.boxes[mask], self.scores[mask], self.classes[mask])


def xywh_to_xyxy(xywh: np.ndarray) -> np.ndarray:
    """Centre/size boxes ``(..., 4)`` -> corner boxes ``(..., 4)`` (same units)."""
    xywh = np.asarray(xywh, dtype=np.float64)
    half = xywh[..., 2:4] / 2.0
    return np.concatenate([xywh[..., 0:2] - half, xywh[..., 0:2] + half], axis=-1)


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU matrix ``(n, m)`` of corner boxes ``a`` ``(n, 4)`` and ``b`` ``(m, 4)``; 0 where both are empty."""
    a = np.asarray(a, dtype=np.float64).reshape(-1, 4)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 4)
    lt = np.maximum(a[:, None, :2], b[None, :, :2])
    rb = np.minimum(a[:, None, 2:], b[None, :, 2:])
    wh = np.clip(rb - lt, 0.0, None)
    inter = wh[..., 0] * wh[..., 1]
    area_a = np.clip(a[:, 2] - a[:, 0], 0, None) * np.clip(a[:, 3] - a[:, 1], 0, None)
    area_b = np.clip(b[:, 2] - b[:, 0], 0, None) * np.clip(b[:, 3] - b[:, 1], 0, None)
    union = area_a[:, None] + area_b[None, :] - inter
    with np.errstate(invalid="ignore", divide="ignore"):
        iou = np.where(union > 0, inter / union, 0.0)
    return iou


def nms(
    boxes: np.ndarray,
    scores: np.ndarray,
    iou_threshold: float = DEFAULT_IOU_THRESHOLD,
    classes: np.ndarray | None = None,
) -> np.ndarray:
    """Greedy non-maximum suppression; returns the kept indices, best score first.

    A box is suppressed when its IoU with a higher-scoring kept box is above ``iou_threshold``
    (boxes of different ``classes`` never suppress each other). The IoU matrix is computed once;
    the greedy pass only loops over the boxes that are kept.
    """
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    scores = np.asarray(scores, dtype=np.float64).reshape(-1)
    if boxes.shape[0] != scores.shape[0]:
        raise InputError(f"{boxes.shape[0]} boxes but {scores.shape[0]} scores", field="scores")
    n = scores.shape[0]
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    order = np.argsort(-scores, kind="stable")
    iou = box_iou(boxes[order], boxes[order])
    if classes is not None:
        cls = np.asarray(classes).reshape(-1)[order]
        iou = np.where(cls[:, None] == cls[None, :], iou, 0.0)
    suppress = iou > iou_threshold
    alive = np.ones(n, dtype=bool)
    keep: list[int] = []
    i = 0
    while i < n:
        keep.append(i)
        alive &= ~suppress[i]
        alive[i] = False
        nxt = np.flatnonzero(alive[i + 1 :])
        if nxt.size == 0:
            break
        i = i + 1 + int(nxt[0])
    return order[np.asarray(keep, dtype=np.int64)]


def decode_yolov8(
    output: np.ndarray,
    *,
    score_threshold: float = DEFAULT_SCORE_THRESHOLD,
    iou_threshold: float = DEFAULT_IOU_THRESHOLD,
    max_candidates: int = MAX_NMS_CANDIDATES,
    max_detections: int = MAX_DETECTIONS,
) -> list[Detections]:
    """Decode a YOLOv8 head output ``(batch, 4 + nc, anchors)`` into one :class:`Detections` per image.

    Boxes are returned in input pixels (x1, y1, x2, y2). ``score_threshold`` is inclusive.
    """
    out = np.asarray(output)
    if out.ndim == 2:
        out = out[None]
    if out.ndim != 3 or out.shape[1] < 5:
        raise InputError(
            f"expected a YOLOv8 head output (batch, 4 + classes, anchors), got shape {out.shape}",
            field="output",
        )
    results: list[Detections] = []
    for pred in out:
        cls_scores = pred[4:]  # (nc, anchors)
        # the best score of every anchor first (a max over rows, cheap); the best class only for
        # the anchors that pass the threshold
        score_all = cls_scores.max(axis=0)
        idx = np.flatnonzero(score_all >= np.float64(score_threshold))  # compared in float64
        if idx.size == 0:
            results.append(Detections.empty())
            continue
        score = score_all[idx].astype(np.float64)
        if idx.size > max_candidates:
            top = np.argpartition(-score, max_candidates - 1)[:max_candidates]
            idx, score = idx[top], score[top]
        best = np.argmax(cls_scores[:, idx], axis=0)
        boxes = xywh_to_xyxy(pred[:4, idx].T)
        keep = nms(boxes, score, iou_threshold, classes=best)[:max_detections]
        results.append(Detections(boxes[keep], score[keep], best[keep].astype(np.int64)))
    return results
