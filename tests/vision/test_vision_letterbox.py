"""Letterbox geometry: scale, padding and the box round trip, worked out by hand."""

from __future__ import annotations

import numpy as np
import pytest

from roadwatch.errors import InputError
from roadwatch.vision.letterbox import PAD_VALUE, Letterbox, letterbox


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


@pytest.mark.parametrize(
    ("w", "h", "size"), [(1920, 1200, 1280), (1920, 1200, 320), (640, 480, 416), (333, 777, 640)]
)
def test_round_trip(w: int, h: int, size: int) -> None:
    lb = Letterbox.fit(w, h, size)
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


def test_bad_images() -> None:
    with pytest.raises(InputError):
        letterbox(np.zeros((10, 10), dtype=np.uint8), 32)
    with pytest.raises(InputError):
        letterbox(np.zeros((10, 10, 3), dtype=np.float32), 32)
    with pytest.raises(InputError):
        Letterbox.fit(0, 10, 32)
