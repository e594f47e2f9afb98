"""Image stage figures: ONNX inference ms/frame at 640 and 1280 (YOLOv8n size, 1920 x 1200
images) -- roadwatch with the rectangular letterbox, roadwatch with the square one (a static
export), ultralytics' predict on torch and on the same (dynamic) ONNX model -- plus where
roadwatch's time goes and what onnxruntime's session settings do; and the demo model's size,
speed and image-level AP@0.5 / P / R on held-out SYNTHETIC frames (seeds the training never saw),
rect and square.

Timings are medians over repetitions in which the methods alternate (the order rotates each
repetition), so other load on a shared machine hits every method alike.

Run with the train environment (ultralytics is needed for the comparison and the export):

    .venv-train/bin/python benchmarks/vision.py [--frames 200] [--repeats 10]

Without ultralytics (``.venv/bin/python``) only the demo-model part runs.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from roadwatch.evaluate.images import image_ap, precision_recall_at
from roadwatch.vision import demo_model_path
from roadwatch.vision.onnx_detector import OnnxDetector
from roadwatch.vision.synth import random_frame

DEMO_MODEL = demo_model_path()
#: First seed of the held-out frames (training used seeds from 1000 up, a few thousand at most).
HELD_OUT_SEED = 500_000
CONFIDENCE = 0.8
#: The default preset's confidence (tuned to the demo model's scores).
DEFAULT_CONFIDENCE = 0.4


def demo_model(frames: int, repeats: int) -> None:
    if not DEMO_MODEL.is_file():
        print(f"no demo model at {DEMO_MODEL}")
        return
    dets = {
        "rect": OnnxDetector(DEMO_MODEL, score_threshold=0.001),
        "square": OnnxDetector(DEMO_MODEL, score_threshold=0.001, rect=False),
    }
    rendered = [random_frame(HELD_OUT_SEED + k) for k in range(frames)]
    images = [np.asarray(r.image) for r, _ in rendered]
    n_acc = sum(spec.accident for _, spec in rendered)
    gb = [r.boxes for r, _ in rendered]
    gi = [np.full(len(r.boxes), k) for k, (r, _) in enumerate(rendered)]
    size_mb = DEMO_MODEL.stat().st_size / 1e6
    det = dets["rect"]
    h, w = images[0].shape[:2]
    print(
        f"demo model {DEMO_MODEL.name}: {size_mb:.2f} MB, input {det.imgsz} px "
        f"({'dynamic' if det.rect else 'fixed'} height/width), providers {det.providers}"
    )
    print(
        f"  held-out synthetic frames: {frames} ({n_acc} with an accident, "
        f"{sum(len(b) for b in gb)} boxes), {w}x{h}:"
    )
    for name, d in dets.items():
        pb, ps, pi = [], [], []
        for k, im in enumerate(images):
            (res,) = d.detect([im])
            pb.append(res.boxes)
            ps.append(res.scores)
            pi.append(np.full(len(res), k))
        args = tuple(np.concatenate(x) for x in (pb, ps, pi, gb, gi))
        ap50 = image_ap(*args, iou=0.5)
        p, r = precision_recall_at(*args, threshold=CONFIDENCE, iou=0.5)
        p4, r4 = precision_recall_at(*args, threshold=DEFAULT_CONFIDENCE, iou=0.5)
        lb = d.letterbox_for(w, h)
        print(
            f"  {name:6s} ({lb.width}x{lb.height} input): AP@0.5 {ap50:.3f}, precision {p:.3f}, "
            f"recall {r:.3f} at confidence {CONFIDENCE} (paper), {p4:.3f} / {r4:.3f} at "
            f"{DEFAULT_CONFIDENCE} (default preset)"
        )
    few = images[: min(10, len(images))]
    ms = _interleaved(
        {name: lambda d=d: [d.detect([im]) for im in few] for name, d in dets.items()},
        repeats,
        len(few),
    )
    print(
        "  ms/frame (letterbox + forward + decode + NMS, CPU, interleaved): "
        + ", ".join(f"{k} {v:.1f}" for k, v in ms.items())
    )


def _runs(
    methods: dict[str, Callable[[], None]], repeats: int, frames: int
) -> dict[str, np.ndarray]:
    """ms/frame of each method in each repetition; every repetition runs each method once, in an
    order that rotates from one repetition to the next, so load from other processes hits all
    alike."""
    names = list(methods)
    for name in names:
        methods[name]()  # warm-up
    times: dict[str, list[float]] = {n: [] for n in names}
    for r in range(repeats):
        for name in names[r % len(names) :] + names[: r % len(names)]:
            t0 = time.perf_counter()
            methods[name]()
            times[name].append((time.perf_counter() - t0) / frames * 1000.0)
    return {n: np.asarray(v) for n, v in times.items()}


def _interleaved(methods: dict[str, Callable[[], None]], repeats: int, frames: int) -> dict:
    """Median ms/frame of each method over interleaved repetitions (see :func:`_runs`)."""
    return {n: float(np.median(v)) for n, v in _runs(methods, repeats, frames).items()}


#: onnxruntime settings compared by :func:`ort_options`: (threads or None for all cores, spin).
ORT_SETTINGS: dict[str, tuple[int | None, bool] | None] = {
    "ort defaults (spinning)": None,
    "roadwatch (no spinning)": (None, False),
    "1 thread, spinning": (1, True),
    "1 thread, no spinning": (1, False),
}


def _ort_options(setting: tuple[int | None, bool] | None):
    import onnxruntime as ort

    from roadwatch.vision.onnx_detector import session_options

    if setting is None:
        return ort.SessionOptions()
    return session_options(setting[0], spin=setting[1])


def yolov8n_comparison(repeats: int) -> None:
    try:
        from roadwatch.vision.train import offline_environment

        offline_environment()
        import onnxruntime as ort
        import torch
        from ultralytics import YOLO
    except ImportError:
        print("ultralytics not installed: skipping the YOLOv8n comparison (use .venv-train)")
        return
    from roadwatch.vision.onnx_detector import cpu_cores
    from roadwatch.vision.train import export_onnx

    cores = cpu_cores()
    torch.set_num_threads(cores)
    images = [
        np.asarray(random_frame(HELD_OUT_SEED + 10_000 + k, scale=1.0)[0].image) for k in range(4)
    ]
    bgr = [np.ascontiguousarray(im[:, :, ::-1]) for im in images]  # what ultralytics reads
    n = len(images)
    with tempfile.TemporaryDirectory() as tmp:
        model = YOLO("yolov8n.yaml", task="detect")  # YOLOv8n size, untrained: timing only
        pt = Path(tmp) / "yolov8n.pt"
        model.save(str(pt))
        dynamic = export_onnx(pt, imgsz=640).rename(Path(tmp) / "yolov8n-dynamic.onnx")
        print(
            f"YOLOv8n (3.2 M parameters, 80 classes), {n} images 1920x1200, CPU, {cores} threads "
            f"(torch and onnxruntime); median of {repeats} interleaved repetitions (methods "
            "alternate within each repetition, so other load on the machine hits all alike)"
        )
        head = (
            f"{'imgsz':>5} {'input':>9} {'rw rect':>9} {'rw square':>10} {'ul torch':>9} "
            f"{'ul onnx':>8}   {'torch/rect':>10} {'square/rect':>11} {'ul onnx/rect':>12}"
        )
        print(head)
        for imgsz in (640, 1280):
            static = YOLO(str(pt)).export(
                format="onnx", imgsz=imgsz, dynamic=False, simplify=True, device="cpu"
            )
            rect = OnnxDetector(dynamic, imgsz=imgsz, score_threshold=0.25)
            square = OnnxDetector(static, score_threshold=0.25)
            assert rect.rect and not square.rect
            yp = YOLO(str(pt), task="detect")
            yo = YOLO(str(dynamic), task="detect")
            runs = _runs(
                {
                    "rw rect": lambda d=rect: [d.detect([im]) for im in images],
                    "rw square": lambda d=square: [d.detect([im]) for im in images],
                    "ul torch": lambda y=yp, s=imgsz: [
                        y.predict(im, imgsz=s, device="cpu", verbose=False) for im in bgr
                    ],
                    "ul onnx": lambda y=yo, s=imgsz: [
                        y.predict(im, imgsz=s, device="cpu", verbose=False) for im in bgr
                    ],
                },
                repeats,
                n,
            )
            lb = rect.letterbox_for(1920, 1200)
            ms = {k: float(np.median(v)) for k, v in runs.items()}
            ratio = {k: float(np.median(runs[k] / runs["rw rect"])) for k in runs}
            print(
                f"{imgsz:5d} {lb.width:4d}x{lb.height:<4d} {ms['rw rect']:6.1f} ms "
                f"{ms['rw square']:7.1f} ms {ms['ul torch']:6.1f} ms {ms['ul onnx']:5.1f} ms   "
                f"{ratio['ul torch']:9.2f}x {ratio['rw square']:10.2f}x {ratio['ul onnx']:11.2f}x"
            )
        print(
            "(one image per call for all four; ratios are medians of the per-repetition ratios, "
            "above 1: roadwatch rect is faster)"
        )
        stages(rect_model=dynamic, images=images, repeats=repeats)
        ort_options(dynamic, images, repeats, cores, ort)


def stages(rect_model: Path, images: list[np.ndarray], repeats: int) -> None:
    """Where roadwatch's rect time goes: pre-processing, forward, decode + NMS (ms/frame)."""
    from roadwatch.vision.decode import decode_yolov8

    print("roadwatch rect per stage (ms/frame, one image per call):")
    for imgsz in (640, 1280):
        det = OnnxDetector(rect_model, imgsz=imgsz, score_threshold=0.25)
        (batch,) = det.preprocess(images[:1])
        raw = det.forward(batch.inputs)
        ms = _interleaved(
            {
                "pre": lambda d=det: [d.preprocess([im]) for im in images],
                "forward": lambda d=det, b=batch: [d.forward(b.inputs) for _ in images],
                "decode": lambda r=raw: [decode_yolov8(r) for _ in images],
            },
            repeats,
            len(images),
        )
        print(
            f"  {imgsz}: letterbox + CHW/255 {ms['pre']:.1f}, forward {ms['forward']:.1f}, "
            f"decode + NMS {ms['decode']:.2f}"
        )


def ort_options(model: Path, images: list[np.ndarray], repeats: int, cores: int, ort) -> None:
    """onnxruntime session settings, forward only (same rect input), interleaved."""
    print(
        "onnxruntime settings, forward only, rect input (ms/frame; onnxruntime's defaults are "
        f"all graph optimisations, sequential execution, {cores} threads, spinning):"
    )
    for imgsz in (640, 1280):
        det = OnnxDetector(model, imgsz=imgsz)
        (batch,) = det.preprocess(images[:1])
        x = {det.input_name: batch.inputs}
        sessions = {
            name: ort.InferenceSession(
                str(model), _ort_options(setting), providers=["CPUExecutionProvider"]
            )
            for name, setting in ORT_SETTINGS.items()
        }
        ms = _interleaved(
            {
                name: lambda s=s, x=x: [s.run(None, x) for _ in range(4)]
                for name, s in sessions.items()
            },
            repeats,
            4,
        )
        print(f"  {imgsz}: " + ", ".join(f"{k} {v:.1f}" for k, v in ms.items()))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=200, help="held-out synthetic frames for AP")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--skip-yolov8n", action="store_true")
    ap.add_argument("--skip-demo", action="store_true")
    a = ap.parse_args()
    if not a.skip_demo:
        demo_model(a.frames, a.repeats)
    if not a.skip_yolov8n:
        yolov8n_comparison(a.repeats)
    return 0


if __name__ == "__main__":
    sys.exit(main())
