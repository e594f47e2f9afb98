"""``roadwatch info``: what a recording holds."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import typer
from rich.table import Table

from roadwatch.classes import CLASS_NAMES
from roadwatch.cli.common import console
from roadwatch.io.inputs import read_recording


def info(
    input: Path = typer.Argument(..., help="Recording: table, OpenLABEL file or folder, or bag."),
    lanes: Path | None = typer.Option(None, "--lanes", help="GeoJSON lane map."),
) -> None:
    """Frames, duration, measured frame rate and jitter, tracks, classes, share on lanes."""
    rec = read_recording(input)
    rate = rec.frame_rate()
    table = Table(title=str(input), show_header=False)
    table.add_row("detections", f"{rec.n_rows:,}")
    table.add_row("frames", f"{rec.n_frames:,}")
    table.add_row("duration", f"{rec.duration_s:.2f} s")
    table.add_row(
        "frame rate",
        f"{rate.rate_hz:.3f} Hz (median interval {rate.median_dt_s * 1e3:.2f} ms, "
        f"jitter {rate.jitter_s * 1e3:.2f} ms, {rate.dropped} dropped)",
    )
    table.add_row("tracks", f"{rec.n_tracks:,}")
    counts = np.bincount(rec.cls, minlength=len(CLASS_NAMES))
    per_track = np.bincount(rec.cls[rec.track_offsets[:-1]], minlength=len(CLASS_NAMES))
    table.add_row(
        "classes",
        ", ".join(
            f"{CLASS_NAMES[i]} {per_track[i]} tracks / {counts[i]} det."
            for i in np.flatnonzero(counts)
        ),
    )
    if lanes is not None:
        from roadwatch.config import load_config
        from roadwatch.io.lanes import read_lanes
        from roadwatch.road.checks import check_map

        check = check_map(read_lanes(lanes), rec, load_config())
        table.add_row("on lanes", f"{check.share_on_lane:.1%} of detections ({check.on_lane:,})")
        table.add_row(
            "against lanes",
            ", ".join(f"{c.lane_id} {c.against}/{c.vehicles}" for c in check.lanes)
            + " moving vehicles",
        )
    console.print(table)
    for line in () if lanes is None else check.warnings:
        console.print(f"[yellow]warning:[/] {line}")
