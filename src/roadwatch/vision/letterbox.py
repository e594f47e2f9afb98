"""Letterbox: fit an image into a square network input keeping its aspect ratio.

The image is scaled by ``scale = min(size / width, size / height)``, centred, and the border is
filled with a grey value. :class:`Letterbox` holds that geometry and maps boxes both ways
(source pixels <-> input pixels), so detections come back in the pixels of the original image.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from PIL import Image

from roadwatch.errors import InputError

#: Grey value of the border (the value YOLOv8 was trained with), 0..255.
PAD_VALUE = 114


@dataclass(frozen=True)
class Letterbox:
    """Geometry of one letterbox transform; all values in pixels.

    A source pixel coordinate ``u`` maps to the input coordinate ``u * scale + pad_x`` (``v`` to
    ``v * scale + pad_y``). ``new_width`` x ``new_height`` is the scaled image inside the
    ``size`` x ``size`` input.
    """

    src_width: int
    src_height: int
    size: int
    scale: float
    new_width: int
    new_height: int
    pad_x: int
    pad_y: int

    @classmethod
    def fit(cls, src_width: int, src_height: int, size: int) -> Letterbox:
        """The letterbox that fits a ``src_width`` x ``src_height`` image into ``size`` x ``size``."""
        if src_width <= 0 or src_height <= 0:
            raise InputError(f"image size must be positive, got {src_width}x{src_height}")
        if size <= 0:
            raise InputError(f"input size must be positive, got {size}", field="imgsz")
        scale = min(size / src_width, size / src_height)
        new_w = min(size, max(1, round(src_width * scale)))
        new_h = min(size, max(1, round(src_height * scale)))
        return cls(
            src_width=int(src_width),
            src_height=int(src_height),
            size=int(size),
            scale=float(scale),
            new_width=int(new_w),
            new_height=int(new_h),
            pad_x=(size - new_w) // 2,
            pad_y=(size - new_h) // 2,
        )

    def to_input(self, boxes: np.ndarray) -> np.ndarray:
        """Boxes ``(n, 4)`` x1, y1, x2, y2 in source pixels -> input pixels."""
        b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
        offset = np.array([self.pad_x, self.pad_y, self.pad_x, self.pad_y], dtype=np.float64)
        return b * self.scale + offset

    def to_source(self, boxes: np.ndarray, *, clip: bool = True) -> np.ndarray:
        """Boxes ``(n, 4)`` x1, y1, x2, y2 in input pixels -> source pixels (clipped to the image)."""
        b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
        offset = np.array([self.pad_x, self.pad_y, self.pad_x, self.pad_y], dtype=np.float64)
        out = (b - offset) / self.scale
        if clip:
            out[:, 0::2] = np.clip(out[:, 0::2], 0.0, float(self.src_width))
            out[:, 1::2] = np.clip(out[:, 1::2], 0.0, float(self.src_height))
        return out


def letterbox(
    image: np.ndarray | Image.Image, size: int, *, pad_value: int = PAD_VALUE
) -> tuple[np.ndarray, Letterbox]:
    """Letterbox one RGB image into ``size`` x ``size``.

    ``image``: ``(H, W, 3)`` uint8 array or a PIL image. Returns the ``(size, size, 3)`` uint8
    input and its :class:`Letterbox` geometry. Resampling: an integer box-filter reduction where
    the image shrinks by 2x or more, then bilinear to the exact size.
    """
    pil = image if isinstance(image, Image.Image) else _to_pil(image)
    if pil.mode != "RGB":
        pil = pil.convert("RGB")
    lb = Letterbox.fit(pil.width, pil.height, size)
    if (lb.new_width, lb.new_height) != (pil.width, pil.height):
        # a large reduction first by an integer box filter (fast, anti-aliased), then bilinear
        factor = int(min(pil.width / lb.new_width, pil.height / lb.new_height))
        if factor >= 2:
            pil = pil.reduce(factor)
        pil = pil.resize((lb.new_width, lb.new_height), Image.Resampling.BILINEAR)
    out = np.full((size, size, 3), pad_value, dtype=np.uint8)
    out[lb.pad_y : lb.pad_y + lb.new_height, lb.pad_x : lb.pad_x + lb.new_width] = np.asarray(pil)
    return out, lb


def _to_pil(image: np.ndarray) -> Image.Image:
    arr = np.asarray(image)
    if arr.ndim != 3 or arr.shape[2] != 3:
        raise InputError(f"expected an (H, W, 3) RGB image, got shape {arr.shape}", field="image")
    if arr.dtype != np.uint8:
        raise InputError(f"expected a uint8 image, got {arr.dtype}", field="image")
    return Image.fromarray(arr)
