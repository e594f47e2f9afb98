"""YOLOv8 inference through onnxruntime: letterbox, one batched forward, decode, NMS.

No torch is needed. The model is a YOLOv8 detection model exported to ONNX (as ``roadwatch train``
and ultralytics' ``export(format="onnx")`` write it): one input ``(batch, 3, height, width)``
float32 RGB in 0..1, one output ``(batch, 4 + nc, anchors)``. A model exported with a fixed batch
of 1 is run image by image; a dynamic-batch model gets all images of one input shape (e.g. one per
camera) in one call. A model with dynamic height and width is run at a rectangular input (the
image's aspect padded to the stride, as ultralytics' ``predict`` does: 640 x 416 for a 1920 x 1200
image at 640, a third fewer pixels than the square); a model with a fixed input gets the square.
CPU by default; CUDA / TensorRT providers are used when onnxruntime offers them.
"""

from __future__ import annotations

import ast
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from roadwatch.config import VisionConfig
from roadwatch.errors import InputError
from roadwatch.vision.decode import (
    DEFAULT_IOU_THRESHOLD,
    DEFAULT_SCORE_THRESHOLD,
    Detections,
    decode_yolov8,
)
from roadwatch.vision.letterbox import STRIDE, Letterbox, as_rgb, letterbox_into

#: Input size used when neither the model nor the caller fixes one, pixels.
DEFAULT_IMGSZ = 640
#: Providers tried in this order when present; the CPU provider is always last.
PREFERRED_PROVIDERS: tuple[str, ...] = (
    "TensorrtExecutionProvider",
    "CUDAExecutionProvider",
    "CoreMLExecutionProvider",
    "CPUExecutionProvider",
)


def available_providers(*, gpu: bool = True) -> list[str]:
    """The onnxruntime providers to use: accelerators first when present (``gpu``), then CPU."""
    import onnxruntime as ort

    have = set(ort.get_available_providers())
    wanted = PREFERRED_PROVIDERS if gpu else ("CPUExecutionProvider",)
    return [p for p in wanted if p in have] or ["CPUExecutionProvider"]


def cpu_cores() -> int:
    """CPU cores this process may run on (its affinity mask where the OS has one)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def session_options(threads: int | None = None, *, spin: bool = False):
    """onnxruntime session options: ``threads`` intra-op threads (default: :func:`cpu_cores`) and,
    unless ``spin``, worker threads that sleep between operators instead of busy-waiting.

    Graph optimisation level (all) and sequential execution are onnxruntime's defaults and are
    left so. Busy-waiting costs little on an idle machine but, where other processes share the
    cores (the rule engine, other cameras, anything else), a spinning pool competes with them and
    with itself: on a shared 2-core machine a YOLOv8n forward took 1.6-1.9x as long with
    spinning as without (``benchmarks/vision.py``).
    """
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.intra_op_num_threads = int(threads) if threads is not None else cpu_cores()
    if not spin:
        opts.add_session_config_entry("session.intra_op.allow_spinning", "0")
        opts.add_session_config_entry("session.inter_op.allow_spinning", "0")
    return opts


@dataclass(frozen=True, eq=False)
class InputBatch:
    """Images that share one input shape: ``indices`` into the list given to
    :meth:`OnnxDetector.preprocess`, ``inputs`` ``(n, 3, height, width)`` float32 in 0..1 and
    each image's :class:`Letterbox`."""

    indices: tuple[int, ...]
    inputs: np.ndarray
    letterboxes: tuple[Letterbox, ...]


class OnnxDetector:
    """A YOLOv8 ONNX model ready to run on RGB images.

    ``imgsz`` (pixels, the input's long side) overrides the model's own input size, which is read
    from a static input shape or from ultralytics' ``imgsz`` metadata. ``rect``: run at the
    image's aspect padded to the stride (needs dynamic height and width); ``None`` (default)
    does so whenever the model allows it, ``False`` always letterboxes to the square.
    ``score_threshold`` is the decoding threshold (keep it below the verifier's confidence so the
    verifier sees near misses); ``iou_threshold`` the NMS overlap. ``names`` maps class index to
    name (from the model's ``names`` metadata). ``threads``: onnxruntime intra-op threads
    (default: the cores this process may use); ``spin``: let them busy-wait between operators
    (see :func:`session_options`).
    """

    @classmethod
    def for_verifier(cls, model_path: str | Path, vision: VisionConfig) -> OnnxDetector:
        """The verifier's detector as ``[vision]`` sets it up: input size (0: the model's
        own), the decoding score and the NMS overlap (the one place this is built)."""
        return cls(
            model_path,
            imgsz=vision.imgsz or None,
            score_threshold=vision.decode_confidence,
            iou_threshold=vision.nms_iou,
        )

    def __init__(
        self,
        model_path: str | Path,
        *,
        imgsz: int | None = None,
        rect: bool | None = None,
        score_threshold: float = DEFAULT_SCORE_THRESHOLD,
        iou_threshold: float = DEFAULT_IOU_THRESHOLD,
        providers: Sequence[str] | None = None,
        threads: int | None = None,
        spin: bool = False,
    ) -> None:
        import onnxruntime as ort

        path = Path(model_path)
        if not path.is_file():
            raise InputError("model file not found", source=path, field="model")
        try:
            self.session = ort.InferenceSession(
                str(path),
                sess_options=session_options(threads, spin=spin),
                providers=list(providers or available_providers()),
            )
        except Exception as err:  # onnxruntime raises its own exception types
            raise InputError(
                f"not a loadable ONNX model ({err})", source=path, field="model"
            ) from None
        inputs = self.session.get_inputs()
        if len(inputs) != 1 or len(inputs[0].shape) != 4:
            raise InputError(
                "expected one image input (batch, 3, height, width)", source=path, field="model"
            )
        self.path = path
        self.input_name = inputs[0].name
        meta = self.session.get_modelmeta().custom_metadata_map
        self.names = _parse_names(meta.get("names"))
        self.stride = _parse_int(meta.get("stride")) or STRIDE
        static = [d if isinstance(d, int) and d > 0 else None for d in inputs[0].shape]
        self.fixed_batch = static[0]
        fixed_hw = static[2] is not None or static[3] is not None
        if fixed_hw and static[2] != static[3]:
            hw = "x".join("?" if d is None else str(d) for d in (static[3], static[2]))
            raise InputError(
                f"the model's input is {hw} px (width x height); only a square fixed input or "
                "a dynamic height and width are supported",
                source=path,
                field="model",
            )
        model_size = static[2] if fixed_hw else _parse_imgsz(meta.get("imgsz"))
        if imgsz is not None and fixed_hw and imgsz != model_size:
            raise InputError(
                f"the model's input is fixed at {model_size} px; imgsz {imgsz} does not fit",
                source=path,
                field="imgsz",
            )
        if rect and fixed_hw:
            raise InputError(
                f"the model's input is fixed at {model_size} x {model_size} px: it cannot run "
                "rectangular inputs (export it with dynamic height and width)",
                source=path,
                field="rect",
            )
        #: Whether inputs keep the image's aspect (padded to ``stride``) instead of the square.
        self.rect = bool(not fixed_hw if rect is None else rect)
        self.imgsz = int(imgsz or model_size or DEFAULT_IMGSZ)
        self.score_threshold = float(score_threshold)
        self.iou_threshold = float(iou_threshold)

    @property
    def providers(self) -> list[str]:
        return list(self.session.get_providers())

    def letterbox_for(self, width: int, height: int) -> Letterbox:
        """The letterbox this detector uses for a ``width`` x ``height`` image (pixels)."""
        return Letterbox.fit(width, height, self.imgsz, rect=self.rect, stride=self.stride)

    def preprocess(self, images: Sequence[np.ndarray | Image.Image]) -> list[InputBatch]:
        """Letterbox the images into float32 batches in 0..1, one per input shape (in the order
        each shape first occurs; images of one size, e.g. all cameras of a rig, share one)."""
        pils = [as_rgb(img) for img in images]
        lbs = [self.letterbox_for(p.width, p.height) for p in pils]
        groups: dict[tuple[int, int], list[int]] = {}
        for i, lb in enumerate(lbs):
            groups.setdefault(lb.shape, []).append(i)
        batches: list[InputBatch] = []
        for (height, width), idx in groups.items():
            inputs = np.empty((len(idx), 3, height, width), dtype=np.float32)
            for j, i in enumerate(idx):
                letterbox_into(pils[i], lbs[i], inputs[j])
            batches.append(InputBatch(tuple(idx), inputs, tuple(lbs[i] for i in idx)))
        return batches

    def forward(self, batch: np.ndarray) -> np.ndarray:
        """Raw head output ``(n, 4 + nc, anchors)`` for a preprocessed batch."""
        if self.fixed_batch is not None and batch.shape[0] != self.fixed_batch:
            parts = [
                self.session.run(None, {self.input_name: batch[i : i + self.fixed_batch]})[0]
                for i in range(0, batch.shape[0], self.fixed_batch)
            ]
            return np.concatenate(parts, axis=0)
        return self.session.run(None, {self.input_name: batch})[0]

    def detect(self, images: Sequence[np.ndarray | Image.Image]) -> list[Detections]:
        """Detections per image, boxes in each image's own pixels, best score first."""
        results: list[Detections | None] = [None] * len(images)
        for batch in self.preprocess(images):
            decoded = decode_yolov8(
                self.forward(batch.inputs),
                score_threshold=self.score_threshold,
                iou_threshold=self.iou_threshold,
            )
            for i, d, lb in zip(batch.indices, decoded, batch.letterboxes, strict=True):
                results[i] = Detections(lb.to_source(d.boxes), d.scores, d.classes)
        return results  # type: ignore[return-value]  # every index is filled


def _parse_names(text: str | None) -> dict[int, str]:
    """Ultralytics writes ``names`` as a Python dict literal, e.g. ``{0: 'accident'}``."""
    if not text:
        return {}
    try:
        value = ast.literal_eval(text)
    except (ValueError, SyntaxError):
        return {}
    if isinstance(value, dict):
        return {int(k): str(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return {i: str(v) for i, v in enumerate(value)}
    return {}


def _parse_int(text: str | None) -> int | None:
    try:
        value = ast.literal_eval(text) if text else None
    except (ValueError, SyntaxError):
        return None
    return value if isinstance(value, int) and value > 0 else None


def _parse_imgsz(text: str | None) -> int | None:
    if not text:
        return None
    try:
        value = ast.literal_eval(text)
    except (ValueError, SyntaxError):
        return None
    if isinstance(value, int):
        return value
    if isinstance(value, list | tuple) and value and all(isinstance(v, int) for v in value):
        return int(value[0]) if len(set(value)) == 1 else None
    return None
