"""Photometric degradations of real camera frames for training (blur, JPEG, colour, weather, night).

Ultralytics' own augmentation covers geometry (scale, translation, flips, mosaic) and HSV colour;
what it lacks for roadside cameras is the look of a bad frame: soft focus, low resolution,
compression blocks, rain, fog and night. :func:`degrade` draws a random mix of those for one
image; geometry is unchanged, so the image's YOLO labels stay valid. Pure numpy + Pillow.
"""

from __future__ import annotations

import io
from dataclasses import dataclass

import numpy as np
from PIL import Image, ImageEnhance, ImageFilter

#: Probability of each degradation in one call of :func:`degrade`.
P_BLUR, P_RESOLUTION, P_JPEG, P_COLOUR, P_NIGHT, P_FOG, P_RAIN = 0.35, 0.3, 0.6, 0.8, 0.25, 0.2, 0.2
#: Gaussian blur radius, px; resolution loss factor (down then up); JPEG quality.
BLUR_RADIUS_PX = (0.6, 2.2)
RESOLUTION_FACTOR = (0.25, 0.6)
JPEG_QUALITY = (15, 70)
#: Brightness / contrast / saturation factors of the colour jitter.
COLOUR_RANGE = (0.6, 1.4)
#: Night: brightness factor (gamma on 0..1 values), blue tint and sensor noise (std, 0..255).
NIGHT_GAMMA = (1.8, 3.0)
NIGHT_NOISE = (4.0, 12.0)
#: Fog: share of the grey veil at the top and at the bottom of the image.
FOG_TOP, FOG_BOTTOM = (0.45, 0.8), (0.15, 0.4)
#: Rain: streaks per megapixel, length px (at 640 px width), veil share.
RAIN_STREAKS_PER_MPX = (400, 1500)
RAIN_LENGTH_PX = (8, 22)
RAIN_VEIL = (0.08, 0.25)


@dataclass(frozen=True)
class Degradation:
    """What :func:`degrade` applied (for logs and tests)."""

    blur: bool
    resolution: bool
    jpeg: bool
    colour: bool
    night: bool
    fog: bool
    rain: bool


def degrade(image: Image.Image, rng: np.random.Generator) -> tuple[Image.Image, Degradation]:
    """One randomly degraded copy of an RGB image (same size); returns it and what was done."""
    im = image.convert("RGB")
    w, h = im.size
    flags = {k: bool(rng.random() < p) for k, p in _PROBS.items()}
    if flags["colour"]:
        for enhancer in (ImageEnhance.Brightness, ImageEnhance.Contrast, ImageEnhance.Color):
            im = enhancer(im).enhance(float(rng.uniform(*COLOUR_RANGE)))
    arr = np.asarray(im, dtype=np.float32) / 255.0
    if flags["night"]:
        arr = arr ** float(rng.uniform(*NIGHT_GAMMA))
        arr = arr * np.array([0.85, 0.9, 1.1], dtype=np.float32)
        arr = arr + rng.normal(0.0, rng.uniform(*NIGHT_NOISE) / 255.0, arr.shape).astype(np.float32)
    if flags["fog"]:
        top, bottom = rng.uniform(*FOG_TOP), rng.uniform(*FOG_BOTTOM)
        share = np.linspace(top, bottom, h, dtype=np.float32)[:, None, None]
        grey = np.float32(rng.uniform(0.6, 0.85))
        arr = arr * (1.0 - share) + grey * share
    if flags["rain"]:
        arr = _rain(arr, rng)
    im = Image.fromarray((np.clip(arr, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8))
    if flags["resolution"]:
        f = float(rng.uniform(*RESOLUTION_FACTOR))
        small = im.resize((max(1, round(w * f)), max(1, round(h * f))), Image.BILINEAR)
        im = small.resize((w, h), Image.BILINEAR)
    if flags["blur"]:
        im = im.filter(ImageFilter.GaussianBlur(float(rng.uniform(*BLUR_RADIUS_PX))))
    if flags["jpeg"]:
        buf = io.BytesIO()
        im.save(buf, format="JPEG", quality=int(rng.integers(*JPEG_QUALITY)))
        buf.seek(0)
        with Image.open(buf) as jpg:
            im = jpg.convert("RGB")
    return im, Degradation(**flags)


_PROBS = {
    "blur": P_BLUR,
    "resolution": P_RESOLUTION,
    "jpeg": P_JPEG,
    "colour": P_COLOUR,
    "night": P_NIGHT,
    "fog": P_FOG,
    "rain": P_RAIN,
}


def _rain(arr: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Bright slanted streaks and a light veil on a float ``(h, w, 3)`` 0..1 image."""
    h, w = arr.shape[:2]
    veil = np.float32(rng.uniform(*RAIN_VEIL))
    out = arr * (1.0 - veil) + 0.7 * veil
    n = int(rng.uniform(*RAIN_STREAKS_PER_MPX) * h * w / 1e6)
    length = rng.uniform(*RAIN_LENGTH_PX) * w / 640.0
    slant = rng.uniform(-0.3, 0.3)
    x0 = rng.uniform(0, w, n)
    y0 = rng.uniform(0, h, n)
    steps = np.linspace(0.0, 1.0, max(2, int(length)))
    xs = np.clip((x0[:, None] + slant * length * steps).astype(np.int64), 0, w - 1)
    ys = np.clip((y0[:, None] + length * steps).astype(np.int64), 0, h - 1)
    out[ys.ravel(), xs.ravel()] = out[ys.ravel(), xs.ravel()] * 0.5 + 0.45
    return out
