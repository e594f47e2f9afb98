"""YOLOv8 head decoding and NMS against hand-made tensors (expected numbers worked out by hand)."""

from __future__ import annotations

import numpy as np
import pytest

from roadwatch.errors import InputError
from roadwatch.vision.decode import box_iou, decode_yolov8, nms, xywh_to_xyxy


def _head(columns: list[tuple[float, ...]]) -> np.ndarray:
    """(1, 4 + nc, anchors) from per-anchor tuples (cx, cy, w, h, s0, s1, ...)."""
    return np.asarray(columns, dtype=np.float32).T[None]


def test_xywh_to_xyxy() -> None:
    np.testing.assert_allclose(xywh_to_xyxy(np.array([[50, 40, 20, 10]])), [[40, 35, 60, 45]])


def test_box_iou_by_hand() -> None:
    # overlap 1x1 = 1, union 4 + 4 - 1 = 7
    iou = box_iou(np.array([[0, 0, 2, 2]]), np.array([[1, 1, 3, 3], [5, 5, 6, 6], [0, 0, 2, 2]]))
    np.testing.assert_allclose(iou, [[1 / 7, 0.0, 1.0]])


def test_decode_keeps_best_class_and_suppresses_overlap() -> None:
    out = _head(
        [
            (50, 50, 20, 20, 0.9, 0.1),  # -> [40, 40, 60, 60], class 0, 0.9
            (52, 50, 20, 20, 0.8, 0.2),  # IoU with the first 360/440 = 0.82: suppressed
            (52, 50, 20, 20, 0.1, 0.7),  # same place, other class: kept
            (200, 200, 10, 40, 0.2, 0.24),  # best score 0.24 < 0.25: dropped
        ]
    )
    (det,) = decode_yolov8(out, score_threshold=0.25, iou_threshold=0.45)
    np.testing.assert_allclose(det.boxes, [[40, 40, 60, 60], [42, 40, 62, 60]])
    np.testing.assert_allclose(det.scores, [0.9, 0.7], rtol=1e-6)
    np.testing.assert_array_equal(det.classes, [0, 1])


def test_decode_threshold_is_inclusive_and_batches_are_independent() -> None:
    a = _head([(10, 10, 4, 4, 0.25), (100, 100, 4, 4, 0.2)])
    b = _head([(10, 10, 4, 4, 0.1), (100, 100, 4, 4, 0.6)])
    dets = decode_yolov8(np.concatenate([a, b]), score_threshold=0.25)
    assert len(dets) == 2
    np.testing.assert_allclose(dets[0].boxes, [[8, 8, 12, 12]])
    np.testing.assert_allclose(dets[1].boxes, [[98, 98, 102, 102]])
    assert len(decode_yolov8(b, score_threshold=0.7)[0]) == 0


@pytest.mark.parametrize(("threshold", "kept"), [(0.5, [0, 1]), (0.49, [0])])
def test_nms_threshold_is_strict(threshold: float, kept: list[int]) -> None:
    # IoU of the two boxes: 50 / 100 = 0.5 exactly
    boxes = np.array([[0, 0, 10, 10], [0, 0, 10, 5]], dtype=float)
    np.testing.assert_array_equal(nms(boxes, np.array([0.9, 0.8]), threshold), kept)


def test_nms_suppressed_box_does_not_suppress_others() -> None:
    # A-B and B-C overlap by 50 / 150 = 0.33; A and C do not touch
    boxes = np.array([[10, 0, 20, 10], [0, 0, 10, 10], [5, 0, 15, 10]], dtype=float)
    scores = np.array([0.7, 0.9, 0.8])  # order by score: A (1), B (2), C (0)
    np.testing.assert_array_equal(nms(boxes, scores, 0.3), [1, 0])


def test_nms_empty_and_mismatch() -> None:
    assert nms(np.zeros((0, 4)), np.zeros(0)).shape == (0,)
    with pytest.raises(InputError):
        nms(np.zeros((2, 4)), np.zeros(3))


def test_decode_rejects_wrong_shape() -> None:
    with pytest.raises(InputError, match="YOLOv8 head"):
        decode_yolov8(np.zeros((1, 3, 10)))
