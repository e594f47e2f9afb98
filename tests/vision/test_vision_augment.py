"""Photometric degradations: same size, reproducible by seed, and each one changes the image the
way it says (darker at night, greyer in fog, softer when blurred)."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from roadwatch.vision import augment
from roadwatch.vision.augment import degrade


def _checker(size: int = 64) -> Image.Image:
    y, x = np.mgrid[0:size, 0:size]
    arr = np.where(((x // 8) + (y // 8)) % 2 == 0, 220, 40).astype(np.uint8)
    return Image.fromarray(np.stack([arr, arr // 2, 255 - arr], axis=-1))


def test_same_size_and_reproducible() -> None:
    img = Image.new("RGB", (80, 48), (120, 130, 140))
    a, da = degrade(img, np.random.default_rng(3))
    b, db = degrade(img, np.random.default_rng(3))
    assert a.size == (80, 48) and da == db
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


@pytest.mark.parametrize("only", ["night", "fog", "blur", "resolution", "jpeg", "rain", "colour"])
def test_each_degradation(monkeypatch: pytest.MonkeyPatch, only: str) -> None:
    probs = {k: (1.0 if k == only else 0.0) for k in augment._PROBS}
    monkeypatch.setattr(augment, "_PROBS", probs)
    src = _checker()
    out, done = degrade(src, np.random.default_rng(0))
    assert [k for k, v in done.__dict__.items() if v] == [only]
    a, b = np.asarray(src, dtype=np.float64), np.asarray(out, dtype=np.float64)
    assert np.abs(a - b).mean() > 0.5  # it changed the image
    contrast = lambda im: np.abs(np.diff(im, axis=1)).mean()  # noqa: E731
    if only == "night":  # gamma >= 1.8 on 0..1 values: darker
        assert b.mean() < a.mean() - 20
    if only == "fog":  # a grey veil: less contrast between the squares
        assert b.std() < a.std() * 0.85
    if only in ("blur", "resolution"):
        assert contrast(b) < contrast(a) * 0.9
