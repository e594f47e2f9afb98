"""The image stage: cameras, rendering, ONNX inference, the verifier, datasets and training."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

#: File name of the shipped demo model (package data ``roadwatch/models/``).
DEMO_MODEL = "accident_demo.onnx"


def demo_model_path() -> Path:
    """The shipped demo model: a small accident detector trained on SYNTHETIC renderings only
    (``scripts/train_demo_model.py``), for the demo and the benchmarks, not for real cameras."""
    return Path(str(resources.files("roadwatch").joinpath("models", DEMO_MODEL)))
