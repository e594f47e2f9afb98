"""Training of the YOLOv8 accident detector (optional extra ``train``: ultralytics, torch, onnx).

ultralytics is imported only inside these functions, so the rest of roadwatch runs without it.
Training never reaches the network: ``YOLO_OFFLINE=1`` is set, ultralytics' settings live in a
private config folder holding a local TrueType font under the name it would otherwise download
(``Ultralytics/Arial.ttf``), models are built from a model *definition* (``yolov8n.yaml``, or the
reduced :func:`reduced_model_yaml`) or from weights the user gives (a bare ``*.pt`` name such as
``yolov8n.pt`` would be downloaded, so it is refused unless the file exists), and plots are off.
The result is the trained weights and their ONNX export (``(batch, 3, height, width)`` in, all
three dynamic, ``(batch, 4 + nc, anchors)`` out), which
:class:`~roadwatch.vision.onnx_detector.OnnxDetector` runs without torch, at the image's aspect.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

from roadwatch.errors import InputError

#: The paper's best input size, px (1920 / 1280 / 960 were tried).
PAPER_IMGSZ = 1280
#: Width and depth multipliers and channel cap of the reduced demo model (YOLOv8n: 0.25, 0.33,
#: 1024). ultralytics caps a layer's channels at ``min(c, max_channels) * width``, so 0.25 and 256
#: give at most 64 channels: about 0.9 M parameters (YOLOv8n: 3.0 M, 256 channels).
REDUCED_WIDTH, REDUCED_DEPTH, REDUCED_MAX_CHANNELS = 0.25, 0.33, 256
#: Batch-norm scale of the channels :func:`widen_weights` adds (ultralytics' own is 1): small, so
#: that the new channels add little to the source model's output at the start, yet learn.
WIDENED_BN_SCALE = 0.05
#: Fonts tried for ultralytics' Arial.ttf when ``fc-list`` finds none.
FALLBACK_FONTS: tuple[str, ...] = (
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
)


#: Provenance written into every exported model (see docs/models.md): the weights are
#: roadwatch's, trained on CC BY 4.0 frames and synthetic renders, released under Apache-2.0.
MODEL_METADATA: dict[str, str] = {
    "author": "roadwatch developers",
    "license": "Apache-2.0",
    "description": "roadwatch accident verifier (YOLOv8 architecture, one class: accident)",
    "docs": "docs/models.md",
    "data": "Roboflow Universe 'Accident detection model' v1 (CC BY 4.0) + roadwatch synthetic renders",
}

#: ultralytics overrides shared by the demo and the real-frame training scripts: geometric and
#: HSV augmentation for fixed roadside cameras (``scale`` 0.6 for the spread of object sizes,
#: ``degrees`` 3 for camera roll, ``hsv_v`` 0.5 for day to night), mosaic closed for the last
#: epochs, images cached in RAM. The photometric CCTV degradations (blur, JPEG, fog, rain) are
#: :mod:`roadwatch.vision.augment`'s, applied to copies of the frames before training.
RECIPE: dict[str, float | int | str] = {
    "cache": "ram",
    "close_mosaic": 3,
    "scale": 0.6,
    "degrees": 3.0,
    "hsv_h": 0.02,
    "hsv_s": 0.7,
    "hsv_v": 0.5,
    "mixup": 0.05,
}


def recipe(*, fine_tune: bool, hours: float | None = None) -> dict[str, float | int | str]:
    """:data:`RECIPE` plus the warm-up (1 epoch when ``fine_tune`` starts from trained weights,
    else 3) and, with ``hours``, ultralytics' wall-time budget (h) in place of the epoch count."""
    out = {**RECIPE, "warmup_epochs": 1 if fine_tune else 3}
    if hours:
        out["time"] = float(hours)
    return out


@dataclass(frozen=True)
class TrainResult:
    """Paths written by :func:`train`: ``weights`` (.pt), ``onnx`` (the export), ``run_dir``."""

    weights: Path
    onnx: Path
    run_dir: Path


def _find_font() -> Path | None:
    try:
        out = subprocess.run(
            ["fc-list", ":fontformat=TrueType", "file"], capture_output=True, text=True, timeout=10
        ).stdout
        for line in out.splitlines():
            p = Path(line.split(":")[0].strip())
            if p.suffix.lower() == ".ttf" and p.is_file():
                return p
    except (OSError, subprocess.SubprocessError):
        pass
    for cand in FALLBACK_FONTS:
        if Path(cand).is_file():
            return Path(cand)
    try:
        import PIL

        for p in Path(PIL.__file__).parent.rglob("*.ttf"):
            return p
    except ImportError:
        pass
    return None


def offline_environment(config_dir: str | Path | None = None) -> Path:
    """Set ``YOLO_OFFLINE=1`` and ``YOLO_CONFIG_DIR`` (with ``Ultralytics/Arial.ttf``) before
    ultralytics is imported; returns the config folder."""
    cfg = Path(config_dir) if config_dir else Path(tempfile.gettempdir()) / "roadwatch-yolo-config"
    font_dir = cfg / "Ultralytics"
    font_dir.mkdir(parents=True, exist_ok=True)
    for name in ("Arial.ttf", "Arial.Unicode.ttf"):
        target = font_dir / name
        if not target.exists():
            font = _find_font()
            if font is not None:
                shutil.copyfile(font, target)
    os.environ["YOLO_OFFLINE"] = "1"
    os.environ["YOLO_CONFIG_DIR"] = str(cfg)
    os.environ.setdefault("YOLO_VERBOSE", "False")
    return cfg


def _ultralytics():
    try:
        import ultralytics
    except ImportError:
        raise InputError(
            "training needs the 'train' extra (pip install 'roadwatch[train]': ultralytics, onnx, onnxslim)",
            field="ultralytics",
        ) from None
    return ultralytics


def reduced_model_yaml(
    out_path: str | Path,
    *,
    nc: int = 1,
    width: float = REDUCED_WIDTH,
    depth: float = REDUCED_DEPTH,
    max_channels: int = REDUCED_MAX_CHANNELS,
) -> Path:
    """Write a reduced YOLOv8 definition: ultralytics' own ``yolov8.yaml`` architecture with one
    scale ``n`` of the given multipliers (file named ``*yolov8n*`` so ultralytics picks it)."""
    _ultralytics()
    import yaml
    from ultralytics.utils import ROOT

    src = ROOT / "cfg" / "models" / "v8" / "yolov8.yaml"
    spec = yaml.safe_load(src.read_text())
    spec["nc"] = int(nc)
    spec["scales"] = {"n": [float(depth), float(width), int(max_channels)]}
    out = Path(out_path)
    if "yolov8n" not in out.stem:
        raise InputError("the model definition's file name must contain 'yolov8n'", source=out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(yaml.safe_dump(spec, sort_keys=False))
    return out


def train(
    data_yaml: str | Path,
    out_dir: str | Path,
    *,
    model: str | Path = "yolov8n.yaml",
    imgsz: int = PAPER_IMGSZ,
    epochs: int = 50,
    batch: int = 16,
    device: str = "cpu",
    workers: int = 0,
    seed: int = 0,
    patience: int = 100,
    extra: dict | None = None,
) -> TrainResult:
    """Train a YOLOv8 detector on a YOLO dataset (``data.yaml``) and export it to ONNX.

    ``model``: a definition (``yolov8n.yaml`` or a path to a ``.yaml``) or existing weights
    (``.pt`` file). ``imgsz`` px; ``device`` ``cpu`` or a CUDA index. Writes the run under
    ``out_dir`` and returns the paths of the best weights and the ONNX export.
    """
    data_yaml = Path(data_yaml)
    if not data_yaml.is_file():
        raise InputError("dataset description not found", source=data_yaml, field="data")
    model_s = str(model)
    if model_s.endswith(".pt") and not Path(model_s).is_file():
        raise InputError(
            "weights file not found (bare *.pt names would be downloaded; give a .yaml definition "
            "such as yolov8n.yaml to train from scratch)",
            source=model_s,
            field="model",
        )
    if model_s.endswith((".yaml", ".yml")) and os.sep in model_s and not Path(model_s).is_file():
        raise InputError("model definition not found", source=model_s, field="model")
    if int(imgsz) % 32:
        raise InputError(f"imgsz must be a multiple of 32, got {imgsz}", field="imgsz")
    offline_environment()
    _ultralytics()
    from ultralytics import YOLO

    out_dir = Path(out_dir).resolve()
    yolo = YOLO(model_s, task="detect")
    args = dict(
        data=str(data_yaml.resolve()),
        imgsz=int(imgsz),
        epochs=int(epochs),
        batch=int(batch),
        device=device,
        workers=int(workers),
        seed=int(seed),
        project=str(out_dir),
        name="train",
        exist_ok=True,
        plots=False,
        amp=False,
        patience=int(patience),
        verbose=False,
    )
    args.update(extra or {})
    yolo.train(**args)
    run_dir = out_dir / "train"
    best = run_dir / "weights" / "best.pt"
    if not best.is_file():
        best = run_dir / "weights" / "last.pt"
    onnx = export_onnx(best, imgsz=int(imgsz))
    return TrainResult(weights=best, onnx=onnx, run_dir=run_dir)


def resume(last_weights: str | Path, *, imgsz: int | None = None) -> TrainResult:
    """Continue an interrupted :func:`train` run from its ``weights/last.pt`` (saved after every
    epoch): same data, arguments, optimiser state and epoch count as the run it belongs to. The
    result's ONNX export is traced at ``imgsz`` px (default: the run's own)."""
    last = Path(last_weights)
    if not last.is_file():
        raise InputError("checkpoint not found", source=last, field="resume")
    offline_environment()
    _ultralytics()
    from ultralytics import YOLO

    yolo = YOLO(str(last), task="detect")
    yolo.train(resume=True)
    run_dir = last.parent.parent
    best = run_dir / "weights" / "best.pt"
    if not best.is_file():
        best = last
    size = imgsz or int(yolo.ckpt.get("train_args", {}).get("imgsz", PAPER_IMGSZ))
    return TrainResult(weights=best, onnx=export_onnx(best, imgsz=size), run_dir=run_dir)


def export_onnx(weights: str | Path, *, imgsz: int, dynamic: bool = True) -> Path:
    """Export trained weights to ONNX, simplified with onnxslim; returns its path (the weights'
    path with ``.onnx``).

    ``dynamic`` (default): batch, height and width are dynamic axes, so
    :class:`~roadwatch.vision.onnx_detector.OnnxDetector` runs all cameras in one call and at a
    rectangular input (the image's aspect padded to the stride: 640 x 416 for a 1920 x 1200 image
    at 640, a third fewer pixels than the square). ``imgsz`` (px) is the size traced and stored
    as the model's default input size. ``dynamic=False`` fixes the input at 1 x 3 x ``imgsz`` x
    ``imgsz`` (run square, image by image).
    """
    weights = Path(weights)
    if not weights.is_file():
        raise InputError("weights file not found", source=weights, field="model")
    offline_environment()
    _ultralytics()
    from ultralytics import YOLO

    path = YOLO(str(weights), task="detect").export(
        format="onnx", imgsz=int(imgsz), dynamic=dynamic, simplify=True, device="cpu"
    )
    return set_model_metadata(Path(path))


def set_model_metadata(onnx_path: Path, meta: dict[str, str] | None = None) -> Path:
    """Replace the export's provenance metadata with :data:`MODEL_METADATA` (and ``meta``):
    ultralytics stamps every export ``license: AGPL-3.0`` and its own author and docs, which
    are the tool's, not the model's. Keeps ``imgsz``, ``names``, ``stride`` and the rest."""
    import onnx

    model = onnx.load(str(onnx_path))
    props = {p.key: p.value for p in model.metadata_props}
    props.update(MODEL_METADATA)
    props.update(meta or {})
    del model.metadata_props[:]
    for key, value in props.items():
        entry = model.metadata_props.add()
        entry.key, entry.value = key, value
    onnx.save(model, str(onnx_path))
    return onnx_path


def predict_ms(weights: str | Path, images: list, *, imgsz: int, repeats: int = 1) -> float:
    """Mean ultralytics ``predict`` time per image, ms (inference + NMS, CPU), for comparisons."""
    import time

    offline_environment()
    _ultralytics()
    from ultralytics import YOLO

    yolo = YOLO(str(weights), task="detect")
    yolo.predict(images[0], imgsz=imgsz, device="cpu", verbose=False)  # warm-up
    t0 = time.perf_counter()
    for _ in range(repeats):
        for im in images:
            yolo.predict(im, imgsz=imgsz, device="cpu", verbose=False)
    return (time.perf_counter() - t0) / (repeats * len(images)) * 1000.0


def weights_from_onnx(onnx_path: str | Path, model_yaml: str | Path, out_pt: str | Path) -> Path:
    """Start weights (.pt) for :func:`train` from an ONNX export of the same architecture.

    An ultralytics export fuses each convolution with its batch norm and keeps the layer names
    (``model.4.m.0.cv1.conv.weight`` / ``.bias``). The fused weight goes back into the
    convolution and the fused bias into a batch norm that is otherwise the identity (scale 1,
    running mean 0, running variance ``1 - eps``), so the rebuilt model computes what the export
    does; plain convolutions (the head's last layers) take weight and bias as they are. Every
    tensor of the model except the fixed DFL kernel must be found with its shape, else
    :class:`InputError`. Used to fine-tune from the shipped demo model, whose ``.pt`` was not kept.
    """
    import onnx
    import torch
    from onnx import numpy_helper

    offline_environment()
    _ultralytics()
    from ultralytics import YOLO

    onnx_path = Path(onnx_path)
    try:
        graph = onnx.load(str(onnx_path)).graph
    except Exception as err:  # onnx raises its own decode errors
        raise InputError(f"not a loadable ONNX model ({err})", source=onnx_path) from None
    tensors = {t.name: torch.from_numpy(numpy_helper.to_array(t).copy()) for t in graph.initializer}
    yolo = YOLO(str(model_yaml), task="detect")
    state = yolo.model.state_dict()
    new = {}
    for key, value in state.items():
        if ".bn." in key:
            conv = key.split(".bn.")[0] + ".conv."
            eps = float(yolo.model.get_submodule(key.rsplit(".", 1)[0]).eps)
            fill = {
                "weight": torch.ones_like(value),
                "bias": tensors.get(conv + "bias"),
                "running_mean": torch.zeros_like(value),
                "running_var": torch.full_like(value, 1.0 - eps),
            }.get(key.rsplit(".", 1)[1], value)
        elif "dfl" in key:
            fill = value
        else:
            fill = tensors.get(key)
        if fill is None or tuple(fill.shape) != tuple(value.shape):
            got = None if fill is None else tuple(fill.shape)
            raise InputError(
                f"{key} {tuple(value.shape)} not in the ONNX model (found {got}): not the same "
                "architecture",
                source=onnx_path,
                field="model",
            )
        new[key] = fill.to(value.dtype)
    yolo.model.load_state_dict(new)
    out = Path(out_pt)
    out.parent.mkdir(parents=True, exist_ok=True)
    yolo.save(str(out))
    return out


def widen_weights(
    src_pt: str | Path, model_yaml: str | Path, out_pt: str | Path
) -> tuple[Path, int]:
    """Start weights (.pt) for a model *wider* than ``src_pt``'s (e.g. YOLOv8n, 256 channels,
    from the reduced demo model, 64): every tensor of ``model_yaml``'s model whose name is in
    ``src_pt`` and whose every dimension is at least the source's takes the source's values in
    its leading block (``dst[:a, :b, ...] = src``); the rest keeps ultralytics' initialisation,
    except that the batch-norm scale of the new channels is :data:`WIDENED_BN_SCALE`, so they
    start faint and the widened model first computes nearly what the source does. Layers of the
    same width are copied whole, so a model whose first stages are as wide as the source's
    starts with the source's early features. Returns the file and the number of tensors given
    values; :class:`InputError` when none fits.
    """
    import torch

    offline_environment()
    _ultralytics()
    from ultralytics import YOLO

    src_pt = Path(src_pt)
    if not src_pt.is_file():
        raise InputError("weights file not found", source=src_pt, field="init")
    source = YOLO(str(src_pt), task="detect").model.state_dict()
    yolo = YOLO(str(model_yaml), task="detect")
    state = yolo.model.state_dict()
    copied = 0
    with torch.no_grad():
        for key, value in state.items():
            src = source.get(key)
            if src is None or src.dim() != value.dim() or not value.dim() or "dfl" in key:
                continue  # 0-d: batch-norm counters
            if all(a <= b for a, b in zip(src.shape, value.shape, strict=True)):
                if key.endswith(".bn.weight") and len(value) > len(src):
                    value[len(src) :] = WIDENED_BN_SCALE  # new channels start faint
                value[tuple(slice(0, n) for n in src.shape)] = src.to(value.dtype)
                copied += 1
    if not copied:
        raise InputError("no tensor of the source fits the model", source=src_pt, field="init")
    yolo.model.load_state_dict(state)
    out = Path(out_pt)
    out.parent.mkdir(parents=True, exist_ok=True)
    yolo.save(str(out))
    return out, copied


def limit_torch_threads(threads: int) -> None:
    """Train with ``threads`` CPU threads: torch's, and ultralytics' ``NUM_THREADS``, to which it
    resets torch's threads on the CPU."""
    _ultralytics()
    import torch
    import ultralytics.utils.torch_utils as tu

    torch.set_num_threads(int(threads))
    tu.NUM_THREADS = int(threads)
