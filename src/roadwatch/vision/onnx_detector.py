"""YOLOv8 inference through onnxruntime: letterbox, one batched forward, decode, NMS.

No torch is needed. The model is a YOLOv8 detection model exported to ONNX (as ``roadwatch train``
and ultralytics' ``export(format="onnx")`` write it): one input ``(batch, 3, size, size)`` float32
RGB in 0..1, one output ``(batch, 4 + nc, anchors)``. A model exported with a fixed batch of 1 is
run image by image; a dynamic-batch model gets all images (e.g. one per camera) in one call.
CPU by default; CUDA / TensorRT providers are used when onnxruntime offers them.
"""

from __future__ import annotations

import ast
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from PIL import Image

from roadwatch.errors import InputError
from roadwatch.vision.decode import (
    DEFAULT_IOU_THRESHOLD,
    DEFAULT_SCORE_THRESHOLD,
    Detections,
    decode_yolov8,
)
from roadwatch.vision.letterbox import Letterbox, letterbox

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


class OnnxDetector:
    """A YOLOv8 ONNX model ready to run on RGB images.

    ``imgsz`` (pixels) overrides the model's own input size, which is read from a static input
    shape or from ultralytics' ``imgsz`` metadata. ``score_threshold`` is the decoding threshold
    (keep it below the verifier's confidence so the verifier sees near misses); ``iou_threshold``
    the NMS overlap. ``names`` maps class index to name (from the model's ``names`` metadata).
    """

    def __init__(
        self,
        model_path: str | Path,
        *,
        imgsz: int | None = None,
        score_threshold: float = DEFAULT_SCORE_THRESHOLD,
        iou_threshold: float = DEFAULT_IOU_THRESHOLD,
        providers: Sequence[str] | None = None,
        threads: int | None = None,
    ) -> None:
        import onnxruntime as ort

        path = Path(model_path)
        if not path.is_file():
            raise InputError("model file not found", source=path, field="model")
        opts = ort.SessionOptions()
        if threads is not None:
            opts.intra_op_num_threads = int(threads)
        try:
            self.session = ort.InferenceSession(
                str(path), sess_options=opts, providers=list(providers or available_providers())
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
        shape = inputs[0].shape
        meta = self.session.get_modelmeta().custom_metadata_map
        self.names = _parse_names(meta.get("names"))
        static = [d if isinstance(d, int) else None for d in shape]
        self.fixed_batch = static[0]
        model_size = static[2] if static[2] is not None and static[2] == static[3] else None
        if model_size is None:
            model_size = _parse_imgsz(meta.get("imgsz"))
        if (
            imgsz is not None
            and model_size is not None
            and static[2] is not None
            and imgsz != model_size
        ):
            raise InputError(
                f"the model's input is fixed at {model_size} px; imgsz {imgsz} does not fit",
                source=path,
                field="imgsz",
            )
        self.imgsz = int(imgsz or model_size or DEFAULT_IMGSZ)
        self.score_threshold = float(score_threshold)
        self.iou_threshold = float(iou_threshold)

    @property
    def providers(self) -> list[str]:
        return list(self.session.get_providers())

    def preprocess(
        self, images: Sequence[np.ndarray | Image.Image]
    ) -> tuple[np.ndarray, list[Letterbox]]:
        """Letterbox the images into one ``(n, 3, imgsz, imgsz)`` float32 batch in 0..1."""
        batch = np.empty((len(images), 3, self.imgsz, self.imgsz), dtype=np.float32)
        boxes: list[Letterbox] = []
        for i, img in enumerate(images):
            arr, lb = letterbox(img, self.imgsz)
            batch[i] = arr.transpose(2, 0, 1)
            boxes.append(lb)
        batch *= np.float32(1.0 / 255.0)
        return batch, boxes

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
        if len(images) == 0:
            return []
        batch, lbs = self.preprocess(images)
        raw = self.forward(batch)
        decoded = decode_yolov8(
            raw, score_threshold=self.score_threshold, iou_threshold=self.iou_threshold
        )
        return [
            Detections(lb.to_source(d.boxes), d.scores, d.classes)
            for d, lb in zip(decoded, lbs, strict=True)
        ]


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
