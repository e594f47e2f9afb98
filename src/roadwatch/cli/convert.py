"""``roadwatch convert``: between trajectory tables and OpenLABEL."""

from __future__ import annotations

from pathlib import Path

import typer

from roadwatch.cli.common import console
from roadwatch.io.inputs import read_recording


def convert(
    input: Path = typer.Argument(..., help="Recording: table, OpenLABEL file or folder, or bag."),
    output: Path = typer.Argument(
        ...,
        help="Output: .csv or .parquet table, .json (one multi-frame OpenLABEL file) "
        "or a folder ending in / (one OpenLABEL file per frame).",
    ),
) -> None:
    """Convert a recording to a trajectory table or OpenLABEL."""
    suffix = output.suffix.lower()
    if suffix in (".csv", ".parquet", ".pq"):
        from roadwatch.io.table import write_table

        rec = read_recording(input)
        write_table(rec, output)
    else:
        from roadwatch.io.inputs import sniff_format
        from roadwatch.io.openlabel import read_openlabel, write_openlabel

        extra: dict = {}
        if sniff_format(input) == "openlabel":  # OpenLABEL -> OpenLABEL keeps calibrations
            data = read_openlabel(input)
            rec = data.recording
            extra = {
                "coordinate_systems": data.coordinate_systems,
                "streams": data.streams,
                "frame_properties": data.frame_properties,
                "events": data.events,
            }
        else:
            rec = read_recording(input)
        write_openlabel(rec, output, per_frame=suffix != ".json", **extra)
    console.print(f"wrote {output} ({rec.n_rows:,} detections, {rec.n_tracks} tracks)")
