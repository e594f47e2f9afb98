"""The image stage of ``roadwatch detect`` (``--images DIR [--model M] [--mode M]``).

Images map to frames as :mod:`roadwatch.io.images` documents (``DIR/<camera>/<frame or
timestamp>.jpg`` or TUMTraf names, calibration in ``DIR/cameras.json`` or, for OpenLABEL input,
from its streams and coordinate systems). Without ``--model`` the shipped demo model is used: it
was trained on SYNTHETIC renderings only and is meant for the demo, not for real cameras.
"""

from __future__ import annotations

from pathlib import Path

from rich.console import Console

from roadwatch.cli.common import console, err_console
from roadwatch.config import Config
from roadwatch.errors import InputError
from roadwatch.events import Event
from roadwatch.recording import Recording
from roadwatch.vision import demo_model_path
from roadwatch.vision.camera import Camera

MODES = ("rules", "hybrid", "vision")


def apply_vision(
    rec: Recording,
    cameras: dict[str, Camera] | None,
    lane_map: object,
    cfg: Config,
    rule_events: list[Event],
    *,
    images: Path | None,
    model: Path | None,
    mode: str | None,
    report_to: Console = console,
) -> list[Event]:
    """The events after the image stage of ``mode`` (default: ``hybrid`` with ``--images``,
    else ``rules``); prints what the stage cost on ``report_to`` (stderr under ``--json``).
    ``cameras``: the calibrations the input carries (OpenLABEL, as read already), else None
    (then ``DIR/cameras.json``)."""
    mode = mode or ("hybrid" if images is not None else "rules")
    if mode not in MODES:
        raise InputError(f"unknown mode {mode!r} (expected {', '.join(MODES)})", source="--mode")
    if mode == "rules":
        if images is not None or model is not None:
            raise InputError("--images/--model need --mode hybrid or vision", source="--mode")
        return rule_events
    if images is None:
        raise InputError(f"mode {mode} needs --images DIR", source="--images")
    from roadwatch.io.images import FolderImages
    from roadwatch.vision.hybrid import run_hybrid
    from roadwatch.vision.onnx_detector import OnnxDetector

    source = FolderImages.from_folder(images, rec.frame_ids, rec.frame_times, cameras)
    if model is None:
        model = demo_model_path()
        err_console.print(
            f"note: using the demo model {model.name} (trained on synthetic images only)"
        )
    det = OnnxDetector.for_verifier(model, cfg.vision)
    res = run_hybrid(
        rec, lane_map, cfg, detector=det.detect, images=source, mode=mode, rule_events=rule_events
    )
    report_to.print(
        f"image stage ({mode}): {res.candidates} candidates, detector on {res.frames_verified} of "
        f"{res.frames_total} frames ({res.verified_share:.1%}), {res.images_run} images, "
        f"{len(source.cameras)} cameras"
    )
    return res.events
