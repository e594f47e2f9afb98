"""Letterbox: fit an image into a network input keeping its aspect ratio.

The image is scaled by ``scale = min(size / width, size / height)`` (its long side becomes
``size``), centred, and the border is filled with a grey value. The input is either the square
``size`` x ``size`` (what a model exported with a fixed input needs) or, with ``rect``, the scaled
image padded only up to the next multiple of the model's stride on each side (what ultralytics'
``predict`` does; a 1920 x 1200 image at ``size`` 640 becomes a 640 x 416 input instead of
640 x 640, a third fewer pixels to run). :class:`Letterbox` holds that geometry and maps boxes
both ways (source pixels <-> input pixels), so detections come back in the pixels of the
original image.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from PIL import Image

from roadwatch.errors import InputError

#: Grey value of the border (the value YOLOv8 was trained with), 0..255.
PAD_VALUE = 114
#: Largest downsampling step of YOLOv8 (its input sides must be multiples of it), pixels.
STRIDE = 32
#: Factor that turns 0..255 pixel values into the model's 0..1 (float32, as ultralytics uses).
PIXEL_SCALE = np.float32(1.0 / 255.0)


@dataclass(frozen=True)
class Letterbox:
    """Geometry of one letterbox transform; all values in pixels.

    A source pixel coordinate ``u`` maps to the input coordinate ``u * scale + pad_x`` (``v`` to
    ``v * scale + pad_y``). ``new_width`` x ``new_height`` is the scaled image inside the
    ``width`` x ``height`` input; ``size`` is the requested input size (the long side).
    """

    src_width: int
    src_height: int
    size: int
    width: int
    height: int
    scale: float
    new_width: int
    new_height: int
    pad_x: int
    pad_y: int

    @classmethod
    def fit(
        cls, src_width: int, src_height: int, size: int, *, rect: bool = False, stride: int = STRIDE
    ) -> Letterbox:
        """The letterbox of a ``src_width`` x ``src_height`` image at input size ``size``.

        Square (default): the input is ``size`` x ``size``. ``rect``: each input side is the
        scaled image's side rounded up to a multiple of ``stride`` (the padding split evenly,
        the odd pixel at the bottom / right).
        """
        if src_width <= 0 or src_height <= 0:
            raise InputError(f"image size must be positive, got {src_width}x{src_height}")
        if size <= 0:
            raise InputError(f"input size must be positive, got {size}", field="imgsz")
        if stride <= 0:
            raise InputError(f"stride must be positive, got {stride}", field="stride")
        scale = min(size / src_width, size / src_height)
        new_w = min(size, max(1, round(src_width * scale)))
        new_h = min(size, max(1, round(src_height * scale)))
        if rect:
            width = -(-new_w // stride) * stride
            height = -(-new_h // stride) * stride
        else:
            width = height = int(size)
        return cls(
            src_width=int(src_width),
            src_height=int(src_height),
            size=int(size),
            width=int(width),
            height=int(height),
            scale=float(scale),
            new_width=int(new_w),
            new_height=int(new_h),
            pad_x=(width - new_w) // 2,
            pad_y=(height - new_h) // 2,
        )

    @property
    def shape(self) -> tuple[int, int]:
        """The input's ``(height, width)``, pixels."""
        return (self.height, self.width)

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


def as_rgb(image: np.ndarray | Image.Image) -> Image.Image:
    """An RGB PIL image from an ``(H, W, 3)`` uint8 array or any PIL image."""
    pil = image if isinstance(image, Image.Image) else _to_pil(image)
    return pil if pil.mode == "RGB" else pil.convert("RGB")


def resize(image: Image.Image, lb: Letterbox) -> np.ndarray:
    """The scaled image of ``lb``, ``(new_height, new_width, 3)`` uint8.

    Resampling: an integer box-filter reduction where the image shrinks by 2x or more, then
    bilinear to the exact size (skipped when the reduction already gives it).
    """
    pil = image
    if (lb.new_width, lb.new_height) != (pil.width, pil.height):
        # a large reduction first by an integer box filter (fast, anti-aliased), then bilinear
        factor = int(min(pil.width / lb.new_width, pil.height / lb.new_height))
        if factor >= 2:
            pil = pil.reduce(factor)
        if (lb.new_width, lb.new_height) != (pil.width, pil.height):
            pil = pil.resize((lb.new_width, lb.new_height), Image.Resampling.BILINEAR)
    return np.asarray(pil)


def letterbox(
    image: np.ndarray | Image.Image,
    size: int,
    *,
    rect: bool = False,
    stride: int = STRIDE,
    pad_value: int = PAD_VALUE,
) -> tuple[np.ndarray, Letterbox]:
    """Letterbox one RGB image at input size ``size`` (square, or ``rect`` as in :meth:`Letterbox.fit`).

    ``image``: ``(H, W, 3)`` uint8 array or a PIL image. Returns the ``(height, width, 3)`` uint8
    input and its :class:`Letterbox` geometry; resampling as in :func:`resize`.
    """
    pil = as_rgb(image)
    lb = Letterbox.fit(pil.width, pil.height, size, rect=rect, stride=stride)
    out = np.full((lb.height, lb.width, 3), pad_value, dtype=np.uint8)
    out[lb.pad_y : lb.pad_y + lb.new_height, lb.pad_x : lb.pad_x + lb.new_width] = resize(pil, lb)
    return out, lb


def letterbox_into(
    image: Image.Image, lb: Letterbox, out: np.ndarray, *, pad_value: int = PAD_VALUE
) -> None:
    """Write the letterboxed ``image`` (RGB, ``lb.src_width`` x ``lb.src_height``) into ``out``,
    a ``(3, lb.height, lb.width)`` float32 model input in 0..1.

    The scaled image is transposed to channels-first and multiplied by 1/255 in one pass straight
    into ``out``; only the border strips are filled with the grey. Values equal those of
    :func:`letterbox` converted to float32 and multiplied by :data:`PIXEL_SCALE`.
    """
    if out.shape != (3, lb.height, lb.width) or out.dtype != np.float32:
        raise InputError(
            f"expected a (3, {lb.height}, {lb.width}) float32 buffer, got {out.shape} {out.dtype}",
            field="out",
        )
    x0, y0 = lb.pad_x, lb.pad_y
    x1, y1 = x0 + lb.new_width, y0 + lb.new_height
    grey = np.float32(pad_value) * PIXEL_SCALE
    out[:, :y0] = grey
    out[:, y1:] = grey
    out[:, y0:y1, :x0] = grey
    out[:, y0:y1, x1:] = grey
    np.multiply(resize(image, lb).transpose(2, 0, 1), PIXEL_SCALE, out=out[:, y0:y1, x0:x1])


def _to_pil(image: np.ndarray) -> Image.Image:
    arr = np.asarray(image)
    if arr.ndim != 3 or arr.shape[2] != 3:
        raise InputError(f"expected an (H, W, 3) RGB image, got shape {arr.shape}", field="image")
    if arr.dtype != np.uint8:
        raise InputError(f"expected a uint8 image, got {arr.dtype}", field="image")
    return Image.fromarray(arr)
