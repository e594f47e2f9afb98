"""``roadwatch traffic``: loop-detector figures per lane and interval at virtual detectors
(:mod:`roadwatch.traffic.detectors`), as a CSV or Parquet table."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import typer

from roadwatch.cli.common import console
from roadwatch.cli.output import print_json
from roadwatch.cli.reading import (
    mapping_option,
    parse_detector,
    read_input,
    scenario_inputs,
    strict_option,
    topic_option,
)
from roadwatch.errors import InputError
from roadwatch.io.rows import ROW_SUFFIXES, write_rows
from roadwatch.traffic.detectors import (
    DEFAULT_HALF_LENGTH_M,
    DEFAULT_INTERVAL_S,
    LaneInterval,
    default_detector,
    detector_crossings,
    lane_statistics,
)


def traffic(
    input: Path = typer.Argument(..., help="Recording or scenario folder with tracks.parquet."),
    lanes: Path | None = typer.Option(
        None, "--lanes", help="GeoJSON lane map (default: INPUT/lanes.geojson for a scenario)."
    ),
    at: list[str] = typer.Option(
        [], "--at", help="A detector X,Y[,NAME] (m, map frame; repeatable; default: mid-FOV)."
    ),
    interval: float = typer.Option(
        DEFAULT_INTERVAL_S, "--interval", help="Interval of the figures, s (60; 900 for 15 min)."
    ),
    half_length: float = typer.Option(
        DEFAULT_HALF_LENGTH_M, "--half-length", help="Half length of each detector's line, m."
    ),
    out: Path | None = typer.Option(None, "--out", help="Write the table here (.csv or .parquet)."),
    topic: str | None = topic_option(),
    mapping: str | None = mapping_option(),
    strict: bool = strict_option(),
    json: bool = typer.Option(False, "--json", help="Print the rows as one JSON document."),
) -> None:
    """Flow, speeds, density, headway, heavy vehicles and V85 per lane and interval."""
    from roadwatch.io.lanes import read_lanes

    if out is not None and out.suffix.lower() not in ROW_SUFFIXES:
        raise InputError("expected a .csv or .parquet file", source=out, field="--out")
    if not (math.isfinite(half_length) and half_length > 0):
        raise InputError(f"must be a positive length (m), got {half_length}", field="--half-length")
    rec_path, lanes_path = scenario_inputs(input, lanes)
    lane_map = read_lanes(lanes_path)
    rec = read_input(rec_path, topic, mapping, strict=strict).recording
    dets = [parse_detector(a, half_length) for a in at] or [default_detector(lane_map)]
    rows = []
    for det in dets:
        rows += lane_statistics(
            detector_crossings(rec, lane_map, det), lane_map, interval_s=interval
        )
    table = [dataclasses.asdict(r) for r in rows]
    if out is not None:
        write_rows(table, [f.name for f in dataclasses.fields(LaneInterval)], out)
    if json:
        print_json({"input": str(rec_path), "interval_s": interval, "rows": table})
        return
    for det in dets:
        mine = [r for r in rows if r.detector == det.name]
        total = sum(r.vehicles for r in mine)
        console.print(
            f"detector {det.name} at ({det.x:g}, {det.y:g}): {total} vehicles in "
            f"{len({r.start_s for r in mine})} intervals of {interval:g} s on "
            f"{len({r.lane_id for r in mine})} lanes",
            highlight=False,
        )
    if out is not None:
        console.print(f"wrote {out}", highlight=False)
