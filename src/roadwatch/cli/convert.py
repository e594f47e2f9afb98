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
    rec = read_recording(input)
    suffix = output.suffix.lower()
    if suffix in (".csv", ".parquet", ".pq"):
        from roadwatch.io.table import write_table

        write_table(rec, output)
    else:
        from roadwatch.io.openlabel import write_openlabel

        write_openlabel(rec, output, per_frame=suffix != ".json")
    console.print(f"wrote {output} ({rec.n_rows:,} detections, {rec.n_tracks} tracks)")
