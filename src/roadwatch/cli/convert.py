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
    frame_rate: float | None = typer.Option(
        None, "--frame-rate", help="OpenLABEL without frame times: time frames by index, Hz."
    ),
    z_is_bottom: bool = typer.Option(
        False, "--z-is-bottom", help="OpenLABEL cuboid z is the box bottom (A9 highway labels)."
    ),
) -> None:
    """Convert a recording to a trajectory table or OpenLABEL."""
    from roadwatch.io.inputs import sniff_format

    suffix = output.suffix.lower()
    data = None
    if sniff_format(input) == "openlabel":
        from roadwatch.io.openlabel import read_openlabel

        data = read_openlabel(input, frame_rate_hz=frame_rate, z_is_bottom=z_is_bottom)
        rec = data.recording
    else:
        rec = read_recording(input)
    if suffix in (".csv", ".parquet", ".pq"):
        from roadwatch.io.table import write_table

        write_table(rec, output)
    else:
        from roadwatch.io.openlabel import write_openlabel

        extra: dict = {}
        if data is not None:  # OpenLABEL -> OpenLABEL keeps calibrations and events
            extra = {
                "coordinate_systems": data.coordinate_systems,
                "streams": data.streams,
                "frame_properties": data.frame_properties,
                "events": data.events,
            }
        write_openlabel(rec, output, per_frame=suffix != ".json", z_is_bottom=z_is_bottom, **extra)
    console.print(f"wrote {output} ({rec.n_rows:,} detections, {rec.n_tracks} tracks)")
