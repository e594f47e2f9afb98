"""``roadwatch report``: a self-contained HTML report with figures (extra ``report``: matplotlib).

What INPUT is decides the report:

- an events file (JSON Lines) with ``--recording``: the detect run's report (contract section 4;
  with ``--images DIR`` also the camera views, verifier detections drawn);
- an events file with ``--truth``: the evaluation report (precision-recall per type, delays,
  confusion of types) of those predictions against that truth;
- a ``roadwatch batch`` output folder (holding ``summary.json``): the field-run report;
- a ``roadwatch suite --json`` or ``roadwatch evaluate --json`` file: the evaluation figures
  beside the paper's Table 2.

Figures are also written as PNG and SVG in ``REPORT_files/`` beside ``--out``.
"""

from __future__ import annotations

from pathlib import Path

import typer

from roadwatch.cli.common import console
from roadwatch.cli.reading import mapping_option, read_input, topic_option
from roadwatch.errors import InputError
from roadwatch.io.scenario_dir import LANES_FILE, TRACKS_FILE


def _need_matplotlib() -> None:
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        raise InputError(
            "needs matplotlib: pip install 'roadwatch[report]'", source="roadwatch report"
        ) from None


def report(
    input: Path = typer.Argument(
        ...,
        help="Events (JSON Lines), a batch output folder, or a suite/evaluate JSON file.",
    ),
    out: Path = typer.Option(..., "--out", help="The HTML file to write."),
    recording: Path | None = typer.Option(
        None, "--recording", help="The recording the events came from (detect-run report)."
    ),
    lanes: Path | None = typer.Option(
        None, "--lanes", help="GeoJSON lane map (default: lanes.geojson beside the recording)."
    ),
    truth: Path | None = typer.Option(
        None, "--truth", help="True events: make the evaluation report of INPUT against them."
    ),
    images: Path | None = typer.Option(
        None,
        "--images",
        help="Camera images + cameras.json (as for detect): camera views of each event.",
    ),
    model: Path | None = typer.Option(
        None, "--model", help="Verifier ONNX model for the camera views (default: the demo one)."
    ),
    preset: str = typer.Option("default", "--preset", help="Detector preset the figures show."),
    config: Path | None = typer.Option(None, "--config", help="Detector config TOML."),
    topic: str | None = topic_option(),
    mapping: str | None = mapping_option(),
) -> None:
    """Write one self-contained HTML report (figures embedded) and its figures beside it."""
    _need_matplotlib()
    from roadwatch.config import load_config

    if not input.exists():
        raise InputError("no such file or folder", source=input)
    if out.suffix.lower() not in (".html", ".htm"):
        raise InputError("expected a file name ending in .html", source=out, field="--out")
    cfg = load_config(str(config) if config is not None else preset)
    if input.is_dir():
        from roadwatch.report.field_report import write_field_report

        written = write_field_report(out, input)
    elif recording is not None:
        written = _event_report(input, recording, lanes, out, cfg, images, model, (topic, mapping))
    elif truth is not None:
        from roadwatch.io.events import read_events
        from roadwatch.report.eval_report import write_match_report

        written = write_match_report(out, read_events(input), read_events(truth), source=input)
    elif input.suffix.lower() == ".json":
        from roadwatch.report.eval_report import write_json_report

        written = write_json_report(out, input)
    else:
        raise InputError(
            "an events file needs --recording (detect-run report) or --truth (evaluation report)",
            source=input,
        )
    figures = len(written) - 1
    console.print(f"wrote {written[0]} and {figures} figure files beside it", highlight=False)


def _event_report(
    events_path: Path,
    recording: Path,
    lanes: Path | None,
    out: Path,
    cfg: object,
    images: Path | None,
    model: Path | None,
    bag: tuple[str | None, str | None],
) -> list[Path]:
    from roadwatch.io.events import read_events
    from roadwatch.io.lanes import read_lanes
    from roadwatch.report.event_report import write_event_report

    if not recording.exists():
        raise InputError("no such file or folder", source=recording, field="--recording")
    folder = recording if recording.is_dir() else recording.parent
    rec_path = (
        folder / TRACKS_FILE
        if (folder / TRACKS_FILE).is_file() and recording.is_dir()
        else recording
    )
    if lanes is None and (folder / LANES_FILE).is_file():
        lanes = folder / LANES_FILE
    if lanes is None:
        raise InputError(
            f"no lane map: pass --lanes MAP.geojson (none found beside it as {LANES_FILE})",
            source=recording,
            field="--lanes",
        )
    events = read_events(events_path)
    lane_map = read_lanes(lanes)
    rec = read_input(rec_path, *bag).recording
    source = detector = None
    if images is not None:
        from roadwatch.io.images import FolderImages

        source = FolderImages.from_folder(images, rec.frame_ids, rec.frame_times)
        detector = _detector(model, cfg)
    elif model is not None:
        raise InputError("--model needs --images DIR", source="--model")
    return write_event_report(
        out,
        rec,
        lane_map,
        events,
        cfg,
        events_source=str(events_path),
        images=source,
        detector=detector,
    )


def _detector(model: Path | None, cfg: object):
    """The verifier's detector (``images -> [Detections]``); ``None`` without onnxruntime."""
    try:
        from roadwatch.vision.onnx_detector import OnnxDetector
    except ImportError:
        return None
    from roadwatch.vision import demo_model_path

    det = OnnxDetector.for_verifier(model or demo_model_path(), cfg.vision)  # type: ignore[attr-defined]
    return det.detect
