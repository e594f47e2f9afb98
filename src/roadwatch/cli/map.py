"""``roadwatch map``: convert an HD map to the lane map of contract section 2."""

from __future__ import annotations

import math
from pathlib import Path

import typer

from roadwatch.cli.common import console
from roadwatch.errors import InputError


def _origin(text: str | None) -> tuple[float, float] | None:
    if text is None:
        return None
    parts = text.split(",")
    try:
        lat, lon = (float(p) for p in parts)
    except ValueError:
        lat = lon = math.nan
    if len(parts) != 2 or not (math.isfinite(lat) and math.isfinite(lon)):
        raise InputError(f"--origin must be LAT,LON in degrees, got {text!r}", field="--origin")
    return lat, lon


def map_command(
    input: Path = typer.Argument(..., help="HD map: OpenDRIVE, Lanelet2, CommonRoad or GeoJSON."),
    out: Path = typer.Option(..., "--out", help="Lane map to write (GeoJSON, metric)."),
    origin: str | None = typer.Option(
        None,
        "--origin",
        help="LAT,LON degrees: Lanelet2 UTM projector origin; WGS84 GeoJSON: tangent-plane "
        "origin (default its centre), or the false origin with --crs.",
    ),
    crs: str | None = typer.Option(
        None, "--crs", help="WGS84 GeoJSON only: project to this metric CRS (e.g. EPSG:25832)."
    ),
) -> None:
    """Convert an HD map to a roadwatch lane map (GeoJSON, metres).

    The format is told from the content:

    - OpenDRIVE .xodr (through SUMO netconvert, extra 'sim'): driving, ramp and shoulder lanes with their road, widths and speed limits;

    - Lanelet2 .osm: needs a projector, --origin LAT,LON (UTM) or local_x/local_y node tags;

    - CommonRoad scenario .xml: the lanelet network;

    - GeoJSON: metric (contract section 2) as it is, WGS84 degrees projected (--crs, --origin).

    Lanelets and lane sections are chained into lanes; successors, adjacent lanes and the georeference are kept where the map has them (docs/lanes.md).
    """
    from roadwatch.io.lanes import write_lanes
    from roadwatch.io.maps import read_map, sniff_map

    fmt = sniff_map(input)
    lane_map = read_map(input, origin=_origin(origin), crs=crs)
    write_lanes(lane_map, out)
    kinds = ", ".join(f"{lane_map.kinds.count(k)} {k}" for k in dict.fromkeys(lane_map.kinds))
    where = "no georeference" if lane_map.georef is None else f"georeference {lane_map.georef.crs}"
    console.print(
        f"{input} ({fmt}): {len(lane_map)} lanes ({kinds}) on {len(lane_map.road_names)} "
        f"road(s), {where}; wrote {out}"
    )
