"""``roadwatch info``: what a recording holds."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import typer
from rich.table import Table

from roadwatch.classes import CLASS_NAMES
from roadwatch.cli.common import console
from roadwatch.cli.reading import mapping_option, read_input, topic_option


def info(
    input: Path = typer.Argument(..., help="Recording: table, OpenLABEL file or folder, or bag."),
    lanes: Path | None = typer.Option(None, "--lanes", help="GeoJSON lane map."),
    topic: str | None = topic_option(),
    mapping: str | None = mapping_option(),
) -> None:
    """Frames, duration, measured frame rate and jitter, tracks, classes, share on lanes.

    Also the clock the frame times are on (a bag's message stamps or its receive time) and, for
    a bag, the topic, message type and mapping read.
    """
    opened = read_input(input, topic, mapping)
    rec = opened.recording
    rate = rec.frame_rate()
    table = Table(title=str(input), show_header=False)
    if opened.bag is not None:
        bag = opened.bag
        table.add_row("topic", f"{bag.topic} ({bag.msgtype}, mapping {bag.mapping})")
    table.add_row("clock", opened.clock)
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
        from roadwatch.io.lanes import read_lanes

        where = read_lanes(lanes).locate(rec.x, rec.y)
        on = where.on_lane
        table.add_row("on lanes", f"{on.mean():.1%} of detections ({int(on.sum()):,})")
    console.print(table)
