"""Rectangular vs square inputs through OnnxDetector, on tiny YOLOv8-shaped ONNX graphs built here
(needs the ``onnx`` package to build them; onnxruntime runs them).

The graph (the ``cell_model`` fixture of conftest.py) is a stand-in for a detector that sees each
32 x 32 input cell on its own. With images whose coloured blocks cover whole cells in both layouts, the square and the
rectangular input must give the same detections in source pixels.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from roadwatch.errors import InputError
from roadwatch.vision.onnx_detector import OnnxDetector

CELL = 32  # px, the stride of the cell graph (conftest.py)
BACKGROUND = 50  # grey of the test images (scores 0 like the letterbox grey)


def _image(width: int, height: int, blocks: list[tuple[int, int, int, int, str]]) -> np.ndarray:
    """A grey image with red / green blocks ``(x0, y0, x1, y1, colour)`` in pixels."""
    img = np.full((height, width, 3), BACKGROUND, dtype=np.uint8)
    for x0, y0, x1, y1, colour in blocks:
        img[y0:y1, x0:x1] = (255, 0, 0) if colour == "red" else (0, 255, 0)
    return img


@pytest.fixture(scope="module")
def models(tmp_path_factory: pytest.TempPathFactory, cell_model) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("cells")
    return {
        "dynamic": cell_model(d / "dyn.onnx", box=32, shape=["batch", 3, "height", "width"]),
        "dynamic_nms": cell_model(d / "nms.onnx", box=96, shape=["batch", 3, "height", "width"]),
        "static": cell_model(d / "static.onnx", box=32, shape=[1, 3, 640, 640]),
        "half_fixed": cell_model(d / "half.onnx", box=32, shape=["batch", 3, 384, "width"]),
    }


def test_rect_input_and_boxes_by_hand(models: dict[str, Path]) -> None:
    # 1280 x 768 at 640: scale 0.5 -> 640 x 384, already a multiple of 32: rect input 640 x 384
    # with no padding; the square input pads (640 - 384) / 2 = 128 rows above and below.
    # red source block x 128..192, y 64..128 -> input cell x 64..96, y 32..64 (row 1, column 2);
    # green x 640..768, y 384..512 -> input x 320..384, y 192..256: the 2 x 2 cells of rows 6-7,
    # columns 10-11. Each cell gives one 32 px box = 64 source px, score 1.
    img = _image(1280, 768, [(128, 64, 192, 128, "red"), (640, 384, 768, 512, "green")])
    expected_boxes = [
        [128, 64, 192, 128],
        [640, 384, 704, 448],
        [704, 384, 768, 448],
        [640, 448, 704, 512],
        [704, 448, 768, 512],
    ]
    rect = OnnxDetector(models["dynamic"], score_threshold=0.5)
    assert rect.rect and rect.imgsz == 640 and rect.stride == 32
    (batch,) = rect.preprocess([img])
    assert batch.inputs.shape == (1, 3, 384, 640)
    assert batch.letterboxes[0].pad_y == 0
    square = OnnxDetector(models["dynamic"], score_threshold=0.5, rect=False)
    assert square.preprocess([img])[0].inputs.shape == (1, 3, 640, 640)
    for det in (rect, square):
        (d,) = det.detect([img])
        np.testing.assert_allclose(d.boxes, expected_boxes)
        np.testing.assert_allclose(d.scores, 1.0, atol=1e-6)
        np.testing.assert_array_equal(d.classes, [0, 1, 1, 1, 1])


def _blocks(rng: np.random.Generator, width: int, height: int, unit: int) -> list:
    """Random red / green blocks on a ``unit`` px grid (whole input cells in both layouts)."""
    out = []
    for _ in range(6):
        x0 = int(rng.integers(0, width // unit - 2)) * unit
        y0 = int(rng.integers(0, height // unit - 2)) * unit
        w, h = (int(v) * unit for v in rng.integers(1, 3, size=2))
        out.append((x0, y0, x0 + w, y0 + h, "red" if rng.random() < 0.5 else "green"))
    return out


@pytest.mark.parametrize(
    ("width", "height", "imgsz"),
    [
        (1280, 768, 640),  # rect 640 x 384, square pads 128 rows
        (768, 1280, 640),  # portrait: rect 384 x 640, square pads 128 columns
        (1920, 1152, 640),  # scale 1/3: rect 640 x 384; 96 source px per cell
        (1280, 1024, 1280),  # scale 1: rect 1280 x 1024, square pads 128 rows
    ],
)
def test_square_and_rect_decode_the_same(
    models: dict[str, Path], width: int, height: int, imgsz: int
) -> None:
    rng = np.random.default_rng(width * 7 + height)
    scale = min(imgsz / width, imgsz / height)
    unit = round(CELL / scale)
    images = [_image(width, height, _blocks(rng, width, height, unit)) for _ in range(3)]
    square = OnnxDetector(models["dynamic_nms"], imgsz=imgsz, rect=False, score_threshold=0.25)
    rect = OnnxDetector(models["dynamic_nms"], imgsz=imgsz, score_threshold=0.25)
    (batch,) = rect.preprocess(images)  # one shape: one batch of 3
    expect_h = -(-round(height * scale) // CELL) * CELL
    expect_w = -(-round(width * scale) // CELL) * CELL
    assert batch.inputs.shape == (3, 3, expect_h, expect_w)
    got_square, got_rect = square.detect(images), rect.detect(images)
    assert sum(len(d) for d in got_rect) > 6  # boxes were found (and NMS dropped some)
    for a, b in zip(got_square, got_rect, strict=True):
        np.testing.assert_allclose(b.boxes, a.boxes, atol=1e-6)
        np.testing.assert_allclose(b.scores, a.scores, atol=1e-6)
        np.testing.assert_array_equal(b.classes, a.classes)


def test_mixed_sizes_are_grouped_and_keep_their_order(models: dict[str, Path]) -> None:
    rng = np.random.default_rng(3)
    wide = [_image(1280, 768, _blocks(rng, 1280, 768, 64)) for _ in range(2)]
    tall = _image(768, 1280, _blocks(rng, 768, 1280, 64))
    images = [wide[0], tall, wide[1]]
    det = OnnxDetector(models["dynamic_nms"], score_threshold=0.25)
    batches = det.preprocess(images)
    assert [b.indices for b in batches] == [(0, 2), (1,)]
    assert [b.inputs.shape for b in batches] == [(2, 3, 384, 640), (1, 3, 640, 384)]
    together = det.detect(images)
    for img, d in zip(images, together, strict=True):
        (alone,) = det.detect([img])
        np.testing.assert_allclose(d.boxes, alone.boxes)
        np.testing.assert_array_equal(d.classes, alone.classes)
    assert det.detect([]) == []


def test_static_model_falls_back_to_the_square(models: dict[str, Path]) -> None:
    img = _image(1280, 768, [(128, 64, 192, 128, "red")])
    det = OnnxDetector(models["static"], score_threshold=0.5)
    assert not det.rect and det.imgsz == 640 and det.fixed_batch == 1
    (batch,) = det.preprocess([img, img])
    assert batch.inputs.shape == (2, 3, 640, 640)
    assert batch.letterboxes[0].pad_y == 128
    a, b = det.detect([img, img])  # the fixed batch of 1 is run image by image
    np.testing.assert_allclose(a.boxes, [[128, 64, 192, 128]])
    np.testing.assert_allclose(b.boxes, a.boxes)
    with pytest.raises(InputError, match="cannot run rectangular inputs"):
        OnnxDetector(models["static"], rect=True)
    with pytest.raises(InputError, match="imgsz 320 does not fit"):
        OnnxDetector(models["static"], imgsz=320)
    with pytest.raises(InputError, match=r"input is \?x384 px") as err:
        OnnxDetector(models["half_fixed"])
    assert "half.onnx" in str(err.value)
