"""Image-level metrics for the vision stage: box matching by IoU, AP, precision/recall.

Boxes are ``(n, 4)`` arrays ``x1, y1, x2, y2`` in pixels (``x2 >= x1``, ``y2 >= y1``) of one
class; each box belongs to the image named by its entry in the matching ``*_image_ids`` array
(any integers or strings). Matching is one-to-one within an image and greedy in ranking order
(score descending, ties by input order): each prediction takes the still-unmatched true box with
the largest IoU among those with ``IoU >= iou`` (ties: the earlier true box), else it is a false
positive. AP is the all-point interpolated AP of :func:`roadwatch.evaluate.metrics.average_precision`
(VOC 2010+ style) over all predictions of all images ranked together.

Vectorised: the greedy runs in rounds, round ``r`` taking the ``r``-th ranked prediction of every
image at once (predictions of different images never compete for a true box).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from roadwatch.errors import InputError
from roadwatch.evaluate.metrics import average_precision

#: Default IoU a predicted box needs with a true box to match it (PASCAL VOC's 0.5).
DEFAULT_IOU = 0.5
#: Default score threshold of :func:`precision_recall_at`.
DEFAULT_SCORE_THRESHOLD = 0.5


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Elementwise IoU of boxes ``a[i]`` and ``b[i]`` (both ``(n, 4)`` xyxy); 0 for empty unions."""
    w = np.clip(np.minimum(a[:, 2], b[:, 2]) - np.maximum(a[:, 0], b[:, 0]), 0.0, None)
    h = np.clip(np.minimum(a[:, 3], b[:, 3]) - np.maximum(a[:, 1], b[:, 1]), 0.0, None)
    inter = w * h
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    union = area_a + area_b - inter
    out = np.zeros(len(inter))
    np.divide(inter, union, out=out, where=union > 0)
    return out


def _boxes(value: object, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.size == 0:
        return arr.reshape(0, 4)
    if arr.ndim != 2 or arr.shape[1] != 4:
        raise InputError(
            f"expected an (n, 4) array of xyxy boxes, got shape {arr.shape}", field=name
        )
    if not np.isfinite(arr).all():
        raise InputError("boxes must be finite", field=name)
    bad = np.flatnonzero((arr[:, 2] < arr[:, 0]) | (arr[:, 3] < arr[:, 1]))
    if bad.size:
        raise InputError(f"box {bad[0]} has x2 < x1 or y2 < y1: {arr[bad[0]].tolist()}", field=name)
    return arr


def _ids(value: object, n: int, name: str) -> np.ndarray:
    arr = np.asarray(value).reshape(-1) if np.size(value) else np.zeros(0, dtype=np.int64)
    if len(arr) != n:
        raise InputError(f"expected {n} image ids (one per box), got {len(arr)}", field=name)
    return arr


def match_boxes(
    pred_boxes: np.ndarray,
    pred_scores: np.ndarray,
    pred_image_ids: np.ndarray,
    gt_boxes: np.ndarray,
    gt_image_ids: np.ndarray,
    iou: float = DEFAULT_IOU,
) -> np.ndarray:
    """Bool per prediction (input order): did it match a true box (rules in the module docstring)."""
    pb, gb = _boxes(pred_boxes, "pred_boxes"), _boxes(gt_boxes, "gt_boxes")
    scores = np.asarray(pred_scores, dtype=np.float64).reshape(-1)
    if len(scores) != len(pb):
        raise InputError(f"expected {len(pb)} scores, got {len(scores)}", field="pred_scores")
    if not np.isfinite(scores).all():
        raise InputError("scores must be finite", field="pred_scores")
    if isinstance(iou, bool) or not math.isfinite(iou) or not 0.0 < iou <= 1.0:
        raise InputError(f"IoU threshold must be within (0, 1], got {iou!r}", field="iou")
    pid = _ids(pred_image_ids, len(pb), "pred_image_ids")
    gid = _ids(gt_image_ids, len(gb), "gt_image_ids")
    n_p, n_g = len(pb), len(gb)
    hit = np.zeros(n_p, dtype=bool)
    if n_p == 0 or n_g == 0:
        return hit
    try:
        _, codes = np.unique(np.concatenate([pid, gid]), return_inverse=True)
    except TypeError:  # mixed id kinds: compare them as strings
        _, codes = np.unique(np.concatenate([pid, gid]).astype(str), return_inverse=True)
    codes = codes.reshape(-1)
    pimg, gimg = codes[:n_p], codes[n_p:]
    n_img = int(codes.max()) + 1

    # every (prediction, true box) pair of the same image, as flat arrays
    g_order = np.argsort(gimg, kind="stable")
    g_count = np.bincount(gimg, minlength=n_img)
    g_start = np.concatenate([[0], np.cumsum(g_count)[:-1]])
    reps = g_count[pimg]
    pair_p = np.repeat(np.arange(n_p), reps)
    within = np.arange(len(pair_p)) - np.repeat(np.cumsum(reps) - reps, reps)
    pair_g = g_order[np.repeat(g_start[pimg], reps) + within]
    pair_iou = box_iou(pb[pair_p], gb[pair_g])
    keep = pair_iou >= iou
    pair_p, pair_g, pair_iou = pair_p[keep], pair_g[keep], pair_iou[keep]
    if len(pair_p) == 0:
        return hit

    # rank of each prediction within its image (score descending, then input order)
    rank = np.lexsort((np.arange(n_p), -scores))
    by_image = rank[np.argsort(pimg[rank], kind="stable")]
    p_count = np.bincount(pimg, minlength=n_img)
    p_start = np.concatenate([[0], np.cumsum(p_count)[:-1]])
    rank_in_image = np.empty(n_p, dtype=np.int64)
    rank_in_image[by_image] = np.arange(n_p) - p_start[pimg[by_image]]

    # candidate pairs by round, then prediction, then best IoU first, then earlier true box
    pair_round = rank_in_image[pair_p]
    order = np.lexsort((pair_g, -pair_iou, pair_p, pair_round))
    pair_p, pair_g, pair_round = pair_p[order], pair_g[order], pair_round[order]
    bounds = np.flatnonzero(np.diff(pair_round)) + 1
    starts = np.concatenate([[0], bounds])
    ends = np.concatenate([bounds, [len(pair_p)]])
    used = np.zeros(n_g, dtype=bool)
    for s, e in zip(starts, ends, strict=True):
        rp, rg = pair_p[s:e], pair_g[s:e]
        free = ~used[rg]
        rp, rg = rp[free], rg[free]
        if len(rp) == 0:
            continue
        first = np.flatnonzero(np.concatenate([[True], rp[1:] != rp[:-1]]))
        hit[rp[first]] = True
        used[rg[first]] = True
    return hit


def image_ap(
    pred_boxes: np.ndarray,
    pred_scores: np.ndarray,
    pred_image_ids: np.ndarray,
    gt_boxes: np.ndarray,
    gt_image_ids: np.ndarray,
    iou: float = DEFAULT_IOU,
) -> float:
    """AP of predicted boxes at IoU ``iou`` (AP@0.5 by default); NaN when there are no true boxes."""
    hit = match_boxes(pred_boxes, pred_scores, pred_image_ids, gt_boxes, gt_image_ids, iou)
    scores = np.asarray(pred_scores, dtype=np.float64).reshape(-1)
    order = np.lexsort((np.arange(len(scores)), -scores))
    ap = average_precision(hit[order], int(np.asarray(gt_boxes).size // 4))
    return math.nan if ap is None else ap


def precision_recall_at(
    pred_boxes: np.ndarray,
    pred_scores: np.ndarray,
    pred_image_ids: np.ndarray,
    gt_boxes: np.ndarray,
    gt_image_ids: np.ndarray,
    threshold: float = DEFAULT_SCORE_THRESHOLD,
    iou: float = DEFAULT_IOU,
) -> tuple[float, float]:
    """``(precision, recall)`` of the predictions with ``score >= threshold`` at IoU ``iou``.

    Precision is NaN when no prediction reaches the threshold, recall NaN without true boxes.
    (Matching all predictions and keeping those above the threshold gives the same hits, since
    the greedy takes higher scores first.)
    """
    hit = match_boxes(pred_boxes, pred_scores, pred_image_ids, gt_boxes, gt_image_ids, iou)
    kept = np.asarray(pred_scores, dtype=np.float64).reshape(-1) >= threshold
    tp = int(np.count_nonzero(hit & kept))
    n_kept = int(np.count_nonzero(kept))
    n_gt = int(np.asarray(gt_boxes).size // 4)
    precision = tp / n_kept if n_kept else math.nan
    recall = tp / n_gt if n_gt else math.nan
    return precision, recall


#: IoU thresholds of AP@0.5:0.95 (COCO): 0.50, 0.55, ..., 0.95.
COCO_IOUS: tuple[float, ...] = tuple(round(0.5 + 0.05 * k, 2) for k in range(10))
#: Score bins of the calibration table: ten equal bins over 0..1 (the last one includes 1).
CALIBRATION_BINS = 10


def image_ap_range(
    pred_boxes: np.ndarray,
    pred_scores: np.ndarray,
    pred_image_ids: np.ndarray,
    gt_boxes: np.ndarray,
    gt_image_ids: np.ndarray,
    ious: tuple[float, ...] = COCO_IOUS,
) -> float:
    """Mean of :func:`image_ap` over the IoU thresholds ``ious`` (AP@0.5:0.95 by default)."""
    aps = [
        image_ap(pred_boxes, pred_scores, pred_image_ids, gt_boxes, gt_image_ids, t) for t in ious
    ]
    return float(np.mean(aps))


def _scored_labels(scores: object, labels: object) -> tuple[np.ndarray, np.ndarray]:
    s = np.asarray(scores, dtype=np.float64).reshape(-1)
    y = np.asarray(labels, dtype=bool).reshape(-1)
    if len(s) != len(y):
        raise InputError(f"{len(s)} scores but {len(y)} labels", field="labels")
    if not np.isfinite(s).all():
        raise InputError("scores must be finite", field="scores")
    return s, y


def roc_auc(scores: object, labels: object) -> float:
    """ROC AUC of ``scores`` for the positives ``labels``: the probability that a random positive
    scores above a random negative, ties counting one half (Mann-Whitney U over mid-ranks); NaN
    without positives or without negatives."""
    s, y = _scored_labels(scores, labels)
    n_pos, n_neg = int(y.sum()), int((~y).sum())
    if n_pos == 0 or n_neg == 0:
        return math.nan
    _, inverse, counts = np.unique(s, return_inverse=True, return_counts=True)
    mid_rank = np.cumsum(counts) - (counts - 1) / 2.0  # 1-based mid-rank of each distinct score
    ranks = mid_rank[inverse.reshape(-1)]
    return float((ranks[y].sum() - n_pos * (n_pos + 1) / 2.0) / (n_pos * n_neg))


def ranking_ap(scores: object, labels: object) -> float:
    """Average precision of ranking by ``scores`` (positives ``labels``): the sum over distinct
    score thresholds, high to low, of the recall gained times the precision there (tied scores
    are one threshold, no interpolation); NaN without positives."""
    s, y = _scored_labels(scores, labels)
    n_pos = int(y.sum())
    if n_pos == 0:
        return math.nan
    order = np.argsort(-s, kind="stable")
    s, y = s[order], y[order]
    last = np.flatnonzero(np.concatenate([s[1:] != s[:-1], [True]]))  # end of each tie group
    tp = np.cumsum(y)[last]
    precision = tp / (last + 1)
    recall_gain = np.diff(np.concatenate([[0], tp])) / n_pos
    return float((recall_gain * precision).sum())


@dataclass(frozen=True)
class CalibrationBin:
    """Scores in ``[lo, hi)`` (the last bin includes 1): ``count`` of them, ``positives`` that
    were right (a matched box, an accident image), their ``mean_score`` (NaN when empty)."""

    lo: float
    hi: float
    count: int
    positives: int
    mean_score: float

    @property
    def rate(self) -> float:
        """Observed share right in the bin (the reliability), NaN when empty."""
        return self.positives / self.count if self.count else math.nan

    def to_dict(self) -> dict[str, float | int | None]:
        return {
            "lo": self.lo,
            "hi": self.hi,
            "count": self.count,
            "positives": self.positives,
            "mean_score": None if math.isnan(self.mean_score) else self.mean_score,
            "rate": None if math.isnan(self.rate) else self.rate,
        }


def calibration_table(
    scores: object, outcomes: object, bins: int = CALIBRATION_BINS
) -> list[CalibrationBin]:
    """Reliability per score bin: ``bins`` equal bins over 0..1; scores outside 0..1 clipped."""
    s, y = _scored_labels(scores, outcomes)
    k = np.clip((np.clip(s, 0.0, 1.0) * bins).astype(np.int64), 0, bins - 1)
    count = np.bincount(k, minlength=bins)
    pos = np.bincount(k, weights=y, minlength=bins)
    total = np.bincount(k, weights=s, minlength=bins)
    return [
        CalibrationBin(
            lo=b / bins,
            hi=(b + 1) / bins,
            count=int(count[b]),
            positives=int(pos[b]),
            mean_score=float(total[b] / count[b]) if count[b] else math.nan,
        )
        for b in range(bins)
    ]


def expected_calibration_error(table: list[CalibrationBin]) -> float:
    """Count-weighted mean of ``|mean_score - rate|`` over the bins; NaN when all are empty."""
    n = sum(b.count for b in table)
    if n == 0:
        return math.nan
    return float(sum(b.count * abs(b.mean_score - b.rate) for b in table if b.count) / n)


#: Largest share of normal images a verifier threshold may flag (the issue's target: 5 %).
MAX_NORMAL_FLAGGED = 0.05


def threshold_at_false_positive_rate(
    scores: object, labels: object, max_fpr: float = MAX_NORMAL_FLAGGED
) -> tuple[float, float, float]:
    """The lowest score threshold ``t`` (one of the scores, or just above the best) at which the
    share of negatives with ``score >= t`` is at most ``max_fpr``; returns ``(t, recall, fpr)``
    there (recall of the positives, NaN without positives)."""
    s, y = _scored_labels(scores, labels)
    if not 0.0 <= max_fpr <= 1.0:
        raise InputError(f"max_fpr must be within 0..1, got {max_fpr}", field="max_fpr")
    neg = np.sort(s[~y])[::-1]
    k = math.floor(max_fpr * len(neg) + 1e-9)  # negatives that may be flagged
    candidates = np.unique(s)
    ok = [t for t in candidates if np.count_nonzero(neg >= t) <= k]
    t = float(min(ok)) if ok else float(np.nextafter(s.max(), np.inf))
    recall = float(np.mean(s[y] >= t)) if y.any() else math.nan
    fpr = float(np.mean(neg >= t)) if len(neg) else 0.0
    return t, recall, fpr
