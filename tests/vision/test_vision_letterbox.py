"""Letterbox geometry: scale, padding and the box round trip, worked out by hand."""

from __future__ import annotations

import numpy as np
import pytest

from roadwatch.errors import InputError
from roadwatch.vision.letterbox import PAD_VALUE, PIXEL_SCALE, Letterbox, letterbox, letterbox_into


def test_fit_full_hd_camera_into_640() -> None:
    # 1920 x 1200: scale = min(640/1920, 640/1200) = 1/3 -> 640 x 400, pad (640-400)/2 = 120 rows
    lb = Letterbox.fit(1920, 1200, 640)
    assert lb.scale == pytest.approx(1 / 3)
    assert (lb.new_width, lb.new_height, lb.pad_x, lb.pad_y) == (640, 400, 0, 120)
    np.testing.assert_allclose(
        lb.to_input(np.array([[960, 600, 1920, 1200]])), [[320, 320, 640, 520]]
    )


def test_portrait_pads_columns() -> None:
    # 50 x 100 into 64: scale 0.64 -> 32 x 64, pad_x = 16
    lb = Letterbox.fit(50, 100, 64)
    assert (lb.new_width, lb.new_height, lb.pad_x, lb.pad_y) == (32, 64, 16, 0)


def test_rect_full_hd_camera_at_640() -> None:
    # 1920 x 1200, scale 1/3 -> 640 x 400; 400 rounded up to a multiple of 32 is 13 * 32 = 416,
    # pad (416 - 400) / 2 = 8 rows above and below
    lb = Letterbox.fit(1920, 1200, 640, rect=True)
    assert lb.scale == pytest.approx(1 / 3)
    assert (lb.width, lb.height, lb.shape) == (640, 416, (416, 640))
    assert (lb.new_width, lb.new_height, lb.pad_x, lb.pad_y) == (640, 400, 0, 8)
    src = np.array([[0, 0, 1920, 1200], [960, 600, 1920, 1200], [300, 150, 600, 450]])
    # x / 3, y / 3 + 8
    expected = np.array([[0, 8, 640, 408], [320, 208, 640, 408], [100, 58, 200, 158]])
    np.testing.assert_allclose(lb.to_input(src), expected)
    np.testing.assert_allclose(lb.to_source(expected), src)


@pytest.mark.parametrize(
    ("w", "h", "size", "shape", "pads"),
    [
        (1920, 1200, 1280, (1280, 800), (0, 0)),  # scale 2/3 -> 1280 x 800, 800 = 25 * 32
        (1920, 1080, 640, (640, 384), (0, 12)),  # 360 -> 384, (384 - 360) / 2 = 12
        (1200, 1920, 640, (416, 640), (8, 0)),  # portrait: columns padded
        (1000, 611, 640, (640, 416), (0, 12)),  # 611 * 0.64 = 391.04 -> 391; 25 rows: 12 + 13
        (640, 384, 640, (640, 384), (0, 0)),  # already a multiple: no padding, no resize
    ],
)
def test_rect_shapes(w: int, h: int, size: int, shape: tuple, pads: tuple) -> None:
    lb = Letterbox.fit(w, h, size, rect=True)
    assert (lb.width, lb.height) == shape
    assert (lb.pad_x, lb.pad_y) == pads
    square = Letterbox.fit(w, h, size)
    assert (square.width, square.height) == (size, size)
    assert (square.new_width, square.new_height) == (lb.new_width, lb.new_height)


def test_rect_stride() -> None:
    # 100 x 50 at 100 with stride 64: 100 -> 128, 50 -> 64; pads 14 and 7
    lb = Letterbox.fit(100, 50, 100, rect=True, stride=64)
    assert (lb.width, lb.height, lb.pad_x, lb.pad_y) == (128, 64, 14, 7)
    with pytest.raises(InputError):
        Letterbox.fit(100, 50, 100, rect=True, stride=0)


@pytest.mark.parametrize("rect", [False, True])
@pytest.mark.parametrize(
    ("w", "h", "size"), [(1920, 1200, 1280), (1920, 1200, 320), (640, 480, 416), (333, 777, 640)]
)
def test_round_trip(w: int, h: int, size: int, rect: bool) -> None:
    lb = Letterbox.fit(w, h, size, rect=rect)
    boxes = np.array([[0, 0, w, h], [10.5, 20.25, 100, 200], [w / 2, h / 3, w - 1, h - 1]])
    np.testing.assert_allclose(lb.to_source(lb.to_input(boxes)), boxes, atol=1e-9)


def test_image_is_placed_in_the_middle() -> None:
    img = np.zeros((100, 200, 3), dtype=np.uint8)
    img[:, :, 0] = 255  # red
    out, lb = letterbox(img, 100)  # scale 0.5 -> 100 x 50, pad_y 25
    assert out.shape == (100, 100, 3)
    assert lb.pad_y == 25
    assert (out[:25] == PAD_VALUE).all() and (out[75:] == PAD_VALUE).all()
    assert (out[25:75, :, 0] == 255).all() and (out[25:75, :, 1] == 0).all()


def test_rect_image_is_padded_to_the_stride() -> None:
    img = np.zeros((100, 200, 3), dtype=np.uint8)
    img[:, :, 1] = 200
    out, lb = letterbox(img, 128, rect=True)  # scale 0.64 -> 128 x 64, already multiples of 32
    assert out.shape == (64, 128, 3) and (lb.pad_x, lb.pad_y) == (0, 0)
    assert (out[:, :, 1] == 200).all()
    out, lb = letterbox(img, 100, rect=True)  # 100 x 50 -> 128 x 64: 14 columns, 7 rows of grey
    assert out.shape == (64, 128, 3) and (lb.pad_x, lb.pad_y) == (14, 7)
    assert (out[:7] == PAD_VALUE).all() and (out[57:] == PAD_VALUE).all()
    assert (out[:, :14] == PAD_VALUE).all() and (out[:, 114:] == PAD_VALUE).all()
    assert (out[7:57, 14:114, 1] == 200).all()


@pytest.mark.parametrize("rect", [False, True])
@pytest.mark.parametrize(("w", "h", "size"), [(1920, 1200, 640), (333, 777, 320), (64, 48, 64)])
def test_letterbox_into_equals_letterbox_scaled(w: int, h: int, size: int, rect: bool) -> None:
    from PIL import Image

    img = np.random.default_rng(w + h).integers(0, 256, (h, w, 3), dtype=np.uint8)
    expected, lb = letterbox(img, size, rect=rect)
    out = np.full((3, lb.height, lb.width), np.nan, dtype=np.float32)
    letterbox_into(Image.fromarray(img), lb, out)
    # same arithmetic as uint8 -> float32 then times 1/255 in float32: bit-identical
    np.testing.assert_array_equal(out, expected.transpose(2, 0, 1).astype(np.float32) * PIXEL_SCALE)
    with pytest.raises(InputError, match="float32 buffer"):
        letterbox_into(Image.fromarray(img), lb, np.zeros((3, lb.height, lb.width + 1), np.float32))


def test_bad_images() -> None:
    with pytest.raises(InputError):
        letterbox(np.zeros((10, 10), dtype=np.uint8), 32)
    with pytest.raises(InputError):
        letterbox(np.zeros((10, 10, 3), dtype=np.float32), 32)
    with pytest.raises(InputError):
        Letterbox.fit(0, 10, 32)
