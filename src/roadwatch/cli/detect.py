"""``roadwatch detect``: run the rule-based detector on one recording.

INPUT is any supported recording (table, OpenLABEL, bag) or a simulated scenario folder holding
``tracks.parquet`` and ``lanes.geojson``; for such a folder ``--lanes`` defaults to its
``lanes.geojson``. Without a lane map the lane rules cannot run: that is an error (exit 2).
Writes ``OUT/events.jsonl`` (atomically) and, with ``--openlabel``, ``OUT/events.openlabel.json``
(the recording with the events as OpenLABEL actions/events over their frame intervals).
"""

from __future__ import annotations

from pathlib import Path

import typer
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from roadwatch.cli.common import console, err_console
from roadwatch.cli.output import event_counts, print_event_summary, print_json
from roadwatch.cli.reading import (
    mapping_option,
    read_input,
    scenario_inputs,
    strict_option,
    topic_option,
)

#: Inputs with more detections than this get a progress bar.
PROGRESS_MIN_ROWS = 200_000


def detect(
    input: Path = typer.Argument(
        ..., help="Recording (table, OpenLABEL, bag) or a scenario folder with tracks.parquet."
    ),
    lanes: Path | None = typer.Option(
        None, "--lanes", help="GeoJSON lane map (default: INPUT/lanes.geojson for a scenario)."
    ),
    config: Path | None = typer.Option(None, "--config", help="TOML config file."),
    preset: str | None = typer.Option(None, "--preset", help="Preset: default or paper."),
    out: Path = typer.Option(Path("."), "--out", help="Output folder for events.jsonl."),
    openlabel: bool = typer.Option(
        False, "--openlabel", help="Also write the events as OpenLABEL (events.openlabel.json)."
    ),
    stream: bool = typer.Option(
        False, "--stream", help="Use the live (frame-by-frame) driver instead of the batch one."
    ),
    images: Path | None = typer.Option(
        None,
        "--images",
        help="Camera images: DIR/<camera>/<frame or timestamp>.jpg (docs/vision.md).",
    ),
    model: Path | None = typer.Option(
        None, "--model", help="YOLOv8 ONNX model (default: the synthetic-trained demo model)."
    ),
    mode: str | None = typer.Option(
        None, "--mode", help="rules, hybrid (default with --images) or vision (images only)."
    ),
    topic: str | None = topic_option(),
    mapping: str | None = mapping_option(),
    strict: bool = strict_option(),
    json: bool = typer.Option(
        False, "--json", help="Print the summary and the events as one JSON document instead."
    ),
) -> None:
    """Detect accidents and incidents in one recording; write OUT/events.jsonl.

    Accidents, standing vehicles, breakdowns, jams, speeding, wrong-way drivers, near misses
    and pedestrians on the road; prints a summary of what was found.
    """
    from roadwatch.config import load_config
    from roadwatch.io.events import write_events
    from roadwatch.io.lanes import read_lanes
    from roadwatch.pipeline.batch import detect_and_check
    from roadwatch.pipeline.detect import run_stream

    if config is not None and preset is not None:
        raise typer.BadParameter("give --config or --preset, not both")
    cfg = load_config(str(config) if config is not None else (preset or "default"))
    rec_path, lanes_path = scenario_inputs(input, lanes)
    lane_map = read_lanes(lanes_path)
    opened = read_input(rec_path, topic, mapping, strict=strict)
    rec = opened.recording
    salvage = None if opened.bag is None else opened.bag.salvage
    show = rec.n_rows > PROGRESS_MIN_ROWS and console.is_terminal
    progress = Progress(
        TextColumn("[bold]detect[/]"),
        BarColumn(),
        TextColumn("{task.percentage:>3.0f}%"),
        TimeElapsedColumn(),
        console=console,
        disable=not show,
        transient=True,
    )
    with progress:
        task = progress.add_task("detect", total=1.0)
        if stream:
            from roadwatch.road.checks import check_map

            check = check_map(lane_map, rec, cfg)
            events = run_stream(
                rec, lane_map, cfg, progress=lambda f: progress.update(task, completed=f)
            )
        else:
            events, check = detect_and_check(
                rec, lane_map, cfg, progress=lambda f: progress.update(task, completed=f)
            )
    for line in check.warnings:
        err_console.print(f"warning: {lanes_path}: {line}")
    from roadwatch.cli.vision_stage import apply_vision

    events = apply_vision(
        rec,
        (opened.openlabel.cameras or None) if opened.openlabel is not None else None,
        lane_map,
        cfg,
        events,
        images=images,
        model=model,
        mode=mode,
        report_to=err_console if json else console,
    )
    out_path = write_events(out / "events.jsonl", events, georef=lane_map.georef)
    if openlabel:
        from roadwatch.io.openlabel import write_openlabel

        write_openlabel(
            rec,
            out / "events.openlabel.json",
            per_frame=False,
            events=[e for e in events if e.counts],
        )
    driver = "stream" if stream else "batch"
    written = [out_path, *([out / "events.openlabel.json"] if openlabel else [])]
    if json:
        print_json(
            {
                "input": str(rec_path),
                "config": cfg.name,
                "driver": driver,
                "events_by_type": event_counts(events),
                "written": [str(p) for p in written],
                **({} if salvage is None else {"salvaged": salvage.to_dict()}),
                "events": [e.to_dict() for e in events],
            }
        )
        return
    print_event_summary(events, rec_path, cfg.name, driver)
    console.print("wrote " + " and ".join(map(str, written)))
