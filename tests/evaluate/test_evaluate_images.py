"""Image-level box metrics: IoU, greedy matching within images, AP@0.5, precision/recall."""

from __future__ import annotations

import math
from fractions import Fraction as F

import numpy as np
import pytest

from roadwatch.errors import InputError
from roadwatch.evaluate.images import (
    box_iou,
    calibration_table,
    expected_calibration_error,
    image_ap,
    image_ap_range,
    match_boxes,
    precision_recall_at,
    ranking_ap,
    roc_auc,
)


def approx(frac: F) -> pytest.approx:
    return pytest.approx(float(frac), abs=1e-12)


@pytest.mark.parametrize(
    ("a", "b", "expected"),
    [
        ([0, 0, 10, 10], [5, 0, 15, 10], F(50, 150)),  # half-shifted: 50 / (100 + 100 - 50)
        ([0, 0, 10, 10], [0, 0, 10, 10], F(1)),
        ([0, 0, 10, 10], [10, 0, 20, 10], F(0)),  # touching edges
        ([0, 0, 10, 10], [2, 2, 4, 4], F(4, 100)),  # contained
        ([0, 0, 0, 0], [0, 0, 0, 0], F(0)),  # empty union
        ([21, 21, 31, 31], [20, 20, 30, 30], F(81, 119)),
    ],
)
def test_box_iou(a, b, expected):
    got = box_iou(np.array([a], dtype=float), np.array([b], dtype=float))
    assert got[0] == approx(expected)


# Two images. Image 1: G0 [0,0,10,10], G1 [20,20,30,30]. Image 2: G2 [0,0,10,10].
GT = np.array([[0, 0, 10, 10], [20, 20, 30, 30], [0, 0, 10, 10]], dtype=float)
GT_IMG = np.array([1, 1, 2])
PRED = np.array(
    [
        [0, 0, 10, 10],  # a, img 1, 0.9: G0 -> TP
        [0, 0, 10, 10],  # b, img 1, 0.8: G0 again -> FP
        [0, 0, 10, 10],  # c, img 2, 0.7: G2 -> TP
        [20, 20, 30, 30],  # d, img 2, 0.6: G1 is in image 1, not here -> FP
        [21, 21, 31, 31],  # e, img 1, 0.5: G1 with IoU 81/119 = 0.68 -> TP at 0.5
    ],
    dtype=float,
)
SCORES = np.array([0.9, 0.8, 0.7, 0.6, 0.5])
PRED_IMG = np.array([1, 1, 2, 2, 1])


def test_match_boxes_by_hand():
    hit = match_boxes(PRED, SCORES, PRED_IMG, GT, GT_IMG)
    assert hit.tolist() == [True, False, True, False, True]
    hit = match_boxes(PRED, SCORES, PRED_IMG, GT, GT_IMG, iou=0.7)  # e: 0.68 < 0.7
    assert hit.tolist() == [True, False, True, False, False]


def test_image_ap_by_hand():
    # ranked hits T F T F T, 3 truths; precisions 1, 1/2, 2/3, 1/2, 3/5
    # monotone at hits: rank 1 -> 1, rank 3 -> max(2/3, 1/2, 3/5) = 2/3, rank 5 -> 3/5
    # AP = 1/3 (1 + 2/3 + 3/5) = 34/45
    assert image_ap(PRED, SCORES, PRED_IMG, GT, GT_IMG) == approx(F(34, 45))
    # at IoU 0.7: T F T F F -> AP = 1/3 + 1/3 * 2/3 = 5/9
    assert image_ap(PRED, SCORES, PRED_IMG, GT, GT_IMG, iou=0.7) == approx(F(5, 9))


def test_input_order_does_not_matter():
    perm = np.array([4, 2, 0, 3, 1])
    assert image_ap(PRED[perm], SCORES[perm], PRED_IMG[perm], GT[::-1], GT_IMG[::-1]) == approx(
        F(34, 45)
    )


@pytest.mark.parametrize(
    ("threshold", "precision", "recall"),
    [
        (0.65, F(2, 3), F(2, 3)),  # a, b, c kept: a, c hit
        (0.5, F(3, 5), F(1)),  # all kept
        (0.85, F(1), F(1, 3)),  # a only
    ],
)
def test_precision_recall_at(threshold, precision, recall):
    p, r = precision_recall_at(PRED, SCORES, PRED_IMG, GT, GT_IMG, threshold=threshold)
    assert p == approx(precision) and r == approx(recall)


def test_nothing_above_threshold_and_no_truth():
    p, r = precision_recall_at(PRED, SCORES, PRED_IMG, GT, GT_IMG, threshold=0.95)
    assert math.isnan(p) and r == 0.0
    p, r = precision_recall_at(PRED, SCORES, PRED_IMG, np.zeros((0, 4)), [])
    assert p == 0.0 and math.isnan(r)
    assert math.isnan(image_ap(PRED, SCORES, PRED_IMG, np.zeros((0, 4)), []))
    assert image_ap(np.zeros((0, 4)), [], [], GT, GT_IMG) == 0.0


def test_prediction_takes_the_best_free_truth():
    # one image: G0 [0,0,10,10], G1 [4,0,14,10]
    gt = np.array([[0, 0, 10, 10], [4, 0, 14, 10]], dtype=float)
    # P0 (0.9) [3,0,13,10]: IoU with G0 = 70/130, with G1 = 90/110 -> G1
    # P1 (0.8) [1,0,11,10]: IoU with G0 = 90/110, G1 is taken -> G0 (IoU 90/110 >= 0.5)
    pred = np.array([[3, 0, 13, 10], [1, 0, 11, 10]], dtype=float)
    assert match_boxes(pred, [0.9, 0.8], [0, 0], gt, [0, 0]).tolist() == [True, True]
    # a second prediction that overlaps only the taken truth is an FP
    pred = np.array([[4, 0, 14, 10], [5, 0, 15, 10]], dtype=float)
    assert match_boxes(pred, [0.9, 0.8], [0, 0], gt, [0, 0]).tolist() == [True, False]


def test_score_ties_follow_input_order():
    gt = np.array([[0, 0, 10, 10]], dtype=float)
    pred = np.array([[0, 0, 10, 10], [0, 0, 10, 10]], dtype=float)
    assert match_boxes(pred, [0.5, 0.5], [0, 0], gt, [0]).tolist() == [True, False]
    # AP: T then F, one truth -> 1 (the later FP adds no recall)
    assert image_ap(pred, [0.5, 0.5], [0, 0], gt, [0]) == 1.0
    # reversed tie with a worse box first: [F, T] -> AP = 1/2
    pred2 = np.array([[50, 50, 60, 60], [0, 0, 10, 10]], dtype=float)
    assert image_ap(pred2, [0.5, 0.5], [0, 0], gt, [0]) == approx(F(1, 2))


def test_string_image_ids():
    hit = match_boxes(PRED, SCORES, PRED_IMG.astype(str), GT, GT_IMG.astype(str))
    assert hit.tolist() == [True, False, True, False, True]
    names = np.array(["frame_000.jpg", "frame_001.jpg"])
    hit = match_boxes(GT[:2], [0.9, 0.9], names, GT[:2], names[::-1])
    assert hit.tolist() == [False, False]  # right boxes, wrong images


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"pred_boxes": np.zeros((2, 3))}, "pred_boxes"),
        ({"gt_boxes": np.array([[10, 0, 0, 10.0]])}, "gt_boxes"),
        ({"pred_boxes": np.array([[0, 0, np.nan, 1]])}, "pred_boxes"),
        ({"pred_scores": [0.1, 0.2]}, "pred_scores"),
        ({"gt_image_ids": [0, 1]}, "gt_image_ids"),
        ({"iou": 0.0}, "iou"),
        ({"iou": 1.5}, "iou"),
    ],
)
def test_bad_arguments(kwargs, fragment):
    args = {
        "pred_boxes": np.array([[0, 0, 1, 1.0]]),
        "pred_scores": [0.5],
        "pred_image_ids": [0],
        "gt_boxes": np.array([[0, 0, 1, 1.0]]),
        "gt_image_ids": [0],
    } | kwargs
    with pytest.raises(InputError, match=fragment):
        match_boxes(**args)


def _reference_hits(pb, ps, pi, gb, gi, thr):
    """Plain-loop reference of the documented rule."""
    order = sorted(range(len(pb)), key=lambda k: (-ps[k], k))
    used = [False] * len(gb)
    hit = [False] * len(pb)
    for k in order:
        best, best_iou = -1, -1.0
        for j in range(len(gb)):
            if used[j] or gi[j] != pi[k]:
                continue
            v = box_iou(pb[k : k + 1], gb[j : j + 1])[0]
            if v >= thr and v > best_iou:
                best, best_iou = j, v
        if best >= 0:
            used[best] = True
            hit[k] = True
    return hit


@pytest.mark.parametrize("seed", range(5))
def test_vectorised_matching_agrees_with_a_plain_loop(seed):
    rng = np.random.default_rng(seed)
    n_img, n_gt, n_pred = 6, 30, 60

    def boxes(n):
        xy = rng.uniform(0, 40, size=(n, 2))
        wh = rng.uniform(5, 15, size=(n, 2))
        return np.hstack([xy, xy + wh])

    gb, gi = boxes(n_gt), rng.integers(0, n_img, n_gt)
    # predictions: jittered truths plus random boxes, scores with ties
    src = rng.integers(0, n_gt, n_pred // 2)
    pb = np.vstack([gb[src] + rng.normal(0, 2, (len(src), 4)).clip(-2, 2), boxes(n_pred // 2)])
    pb[:, 2:] = np.maximum(pb[:, 2:], pb[:, :2])
    pi = np.concatenate([gi[src], rng.integers(0, n_img, n_pred // 2)])
    ps = rng.integers(0, 5, n_pred) / 4.0
    got = match_boxes(pb, ps, pi, gb, gi, iou=0.5)
    assert got.tolist() == _reference_hits(pb, ps, pi, gb, gi, 0.5)
    assert got.sum() > 0


@pytest.mark.parametrize(
    ("scores", "labels", "auc"),
    [
        # positives 0.9, 0.6 vs negatives 0.7, 0.5: pairs won 1, 1, 1, 0 -> 3 / 4
        ([0.9, 0.7, 0.6, 0.5], [1, 0, 1, 0], 0.75),
        ([0.2, 0.2, 0.2], [1, 0, 1], 0.5),  # all tied: one half per pair
        # positive 0.5 ties negative 0.5 (1/2), beats 0.1 (1); positive 0.9 beats both (2)
        ([0.9, 0.5, 0.5, 0.1], [1, 1, 0, 0], 3.5 / 4),
        ([0.1, 0.9], [1, 0], 0.0),
    ],
)
def test_roc_auc_by_hand(scores, labels, auc):
    assert roc_auc(scores, labels) == pytest.approx(auc)


def test_roc_auc_and_ranking_ap_need_both_classes():
    assert math.isnan(roc_auc([0.1, 0.2], [1, 1]))
    assert math.isnan(ranking_ap([0.1, 0.2], [0, 0]))
    with pytest.raises(InputError, match="2 scores but 3 labels"):
        roc_auc([0.1, 0.2], [1, 0, 1])


@pytest.mark.parametrize(
    ("scores", "labels", "ap"),
    [
        # ranked P N P N: recall 1/2 at precision 1, then 1/2 more at 2/3
        ([0.9, 0.7, 0.6, 0.5], [1, 0, 1, 0], 0.5 * 1 + 0.5 * F(2, 3)),
        # one tie group of P and N at the top: recall 1/2 at precision 1/2, then P alone (2/3)
        ([0.8, 0.8, 0.3], [1, 0, 1], 0.5 * 0.5 + 0.5 * F(2, 3)),
    ],
)
def test_ranking_ap_by_hand(scores, labels, ap):
    assert ranking_ap(scores, labels) == pytest.approx(float(ap))


def test_calibration_table_by_hand():
    scores = [0.05, 0.12, 0.18, 0.95, 1.0, 0.5]
    right = [0, 1, 0, 1, 1, 0]
    table = calibration_table(scores, right, bins=4)  # [0, .25) [.25, .5) [.5, .75) [.75, 1]
    assert [b.count for b in table] == [3, 0, 1, 2]
    assert [b.positives for b in table] == [1, 0, 0, 2]
    assert table[0].rate == pytest.approx(1 / 3)
    assert table[0].mean_score == pytest.approx(0.35 / 3)
    assert math.isnan(table[1].rate) and table[1].to_dict()["rate"] is None
    assert table[3].mean_score == pytest.approx(0.975)
    # |0.11667 - 0.3333| * 3 + |0.5 - 0| * 1 + |0.975 - 1| * 2, over 6
    ece = (abs(0.35 / 3 - 1 / 3) * 3 + 0.5 + 0.025 * 2) / 6
    assert expected_calibration_error(table) == pytest.approx(ece)


def test_ap_over_iou_range_by_hand():
    # one true box [0, 0, 32, 24]; the prediction [0, 0, 32, 32] has IoU 768 / 1024 = 0.75: a hit
    # at IoU 0.50 ... 0.75 (6 of the 10 COCO thresholds, AP 1 each), a miss above (AP 0)
    gt = np.array([[0.0, 0.0, 32.0, 24.0]])
    pred = np.array([[0.0, 0.0, 32.0, 32.0]])
    assert image_ap_range(pred, [0.9], [0], gt, [0]) == pytest.approx(0.6)


def test_threshold_at_false_positive_rate_by_hand():
    from roadwatch.evaluate.images import threshold_at_false_positive_rate

    # 20 negatives 0.01 ... 0.20 and positives 0.15, 0.19, 0.5, 0.9: at most 5 % = 1 negative
    # may be flagged: t = 0.20 (0.19 would flag two negatives)
    neg = [round(0.01 * k, 2) for k in range(1, 21)]
    pos = [0.15, 0.19, 0.5, 0.9]
    scores = neg + pos
    labels = [0] * 20 + [1] * 4
    t, recall, fpr = threshold_at_false_positive_rate(scores, labels, 0.05)
    assert t == pytest.approx(0.2) and recall == pytest.approx(0.5) and fpr == pytest.approx(0.05)
    # with 10 % two negatives may be flagged: t = 0.19, the positive at 0.19 counts too
    t, recall, fpr = threshold_at_false_positive_rate(scores, labels, 0.10)
    assert t == pytest.approx(0.19) and recall == pytest.approx(0.75) and fpr == pytest.approx(0.1)
    # no negative may be flagged: the lowest score above the best negative
    t, recall, _ = threshold_at_false_positive_rate(scores, labels, 0.0)
    assert t == pytest.approx(0.5) and recall == pytest.approx(0.5)
