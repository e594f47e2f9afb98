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
