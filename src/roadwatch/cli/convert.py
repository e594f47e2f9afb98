"""``roadwatch convert``: between trajectory tables, OpenLABEL and bags."""

from __future__ import annotations

from pathlib import Path

import typer

from roadwatch.cli.common import console
from roadwatch.cli.reading import mapping_option, read_input, topic_option

#: Bag format written for an output suffix when ``--bag-format`` is not given.
BAG_SUFFIXES: dict[str, str] = {".bag": "ros1", ".mcap": "mcap"}


def convert(
    input: Path = typer.Argument(..., help="Recording: table, OpenLABEL file or folder, or bag."),
    output: Path = typer.Argument(
        ...,
        help="Output: .csv or .parquet table, .json (one multi-frame OpenLABEL file), "
        ".bag (ROS1) or .mcap bag, or a folder (one OpenLABEL file per frame, or a ROS2 bag "
        "with --bag-format).",
    ),
    topic: str | None = topic_option(),
    mapping: str | None = mapping_option(),
    bag_format: str | None = typer.Option(
        None,
        "--bag-format",
        help="Bag output: ros1, ros2-sqlite3, ros2-mcap or mcap (default from the suffix).",
    ),
    frame_rate: float | None = typer.Option(
        None, "--frame-rate", help="OpenLABEL without frame times: time frames by index, Hz."
    ),
    z_is_bottom: bool = typer.Option(
        False, "--z-is-bottom", help="OpenLABEL cuboid z is the box bottom (A9 highway labels)."
    ),
) -> None:
    """Convert a recording to a trajectory table, OpenLABEL or a bag."""
    from roadwatch.io.bags import BAG_FORMATS

    suffix = output.suffix.lower()
    if bag_format is None and suffix in BAG_SUFFIXES:
        bag_format = BAG_SUFFIXES[suffix]
    if bag_format is not None and bag_format not in BAG_FORMATS:
        raise typer.BadParameter(
            f"unknown bag format {bag_format!r} (expected {', '.join(BAG_FORMATS)})",
            param_hint="--bag-format",
        )
    opened = read_input(input, topic, mapping, frame_rate_hz=frame_rate, z_is_bottom=z_is_bottom)
    rec, data = opened.recording, opened.openlabel
    if bag_format is not None:
        from roadwatch.io.bags import write_bag

        write_bag(rec, output, format=bag_format)
    elif suffix in (".csv", ".parquet", ".pq"):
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
