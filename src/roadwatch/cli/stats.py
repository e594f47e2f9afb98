"""``roadwatch stats``: traffic statistics at cross-sections and the conflicts (surrogate safety
measures) of one recording, as ``DIR/traffic.csv`` and ``DIR/conflicts.csv`` (contract section 4),
each with a Parquet twin."""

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
from roadwatch.traffic.detectors import DEFAULT_HALF_LENGTH_M, DEFAULT_INTERVAL_S

#: ``traffic.csv``: the contract's columns first, then roadwatch's own.
TRAFFIC_COLUMNS: tuple[str, ...] = (
    "section",
    "lane_id",
    "interval_start",
    "interval_s",
    "vehicles",
    "flow_vph",
    "mean_speed_kmh",
    "heavy_vehicles",
    "space_mean_speed_kmh",
    "density_veh_km",
    "mean_headway_s",
    "v85_kmh",
)
#: ``conflicts.csv``: the contract's columns first, then roadwatch's own.
CONFLICT_COLUMNS: tuple[str, ...] = (
    "type",
    "follower",
    "leader",
    "time",
    "x",
    "y",
    "lane_id",
    "min_ttc_s",
    "pet_s",
    "max_drac_mps2",
    "severity",
    "mttc_s",
    "tet_s",
    "tit_s2",
    "gap_m",
    "closing_mps",
    "start_s",
    "end_s",
)


def stats(
    input: Path = typer.Argument(..., help="Recording or scenario folder with tracks.parquet."),
    more: list[str] | None = typer.Argument(
        None, hidden=True, help="More X,Y cross-sections after --section."
    ),
    lanes: Path | None = typer.Option(
        None, "--lanes", help="GeoJSON lane map (default: INPUT/lanes.geojson for a scenario)."
    ),
    section: list[str] = typer.Option(
        [],
        "--section",
        help="A cross-section through X,Y (m, map frame; repeatable; default: mid-FOV, 'mid').",
    ),
    interval: float = typer.Option(
        DEFAULT_INTERVAL_S, "--interval", help="Interval of the traffic figures, s (900: 15 min)."
    ),
    config: Path | None = typer.Option(
        None, "--config", help="TOML config (its [safety] section sets the conflict thresholds)."
    ),
    out: Path = typer.Option(..., "--out", help="Folder for traffic.csv and conflicts.csv."),
    topic: str | None = topic_option(),
    mapping: str | None = mapping_option(),
    strict: bool = strict_option(),
    json: bool = typer.Option(False, "--json", help="Print a summary as one JSON document."),
) -> None:
    """Traffic statistics per cross-section, lane and interval, and the conflicts (TTC, PET,
    DRAC) of one recording."""
    from roadwatch.config import load_config
    from roadwatch.io.lanes import read_lanes
    from roadwatch.io.rows import write_rows
    from roadwatch.traffic.conflicts import recording_conflicts
    from roadwatch.traffic.detectors import default_detector, detector_crossings, lane_statistics

    if not (math.isfinite(interval) and interval > 0):
        raise InputError(
            f"must be a positive number of seconds, got {interval}", field="--interval"
        )
    if more and not section:
        raise InputError(f"unexpected argument {more[0]!r}", field="INPUT")
    texts = [*section, *(more or [])]
    cfg = load_config(config if config is not None else "default")
    rec_path, lanes_path = scenario_inputs(input, lanes)
    lane_map = read_lanes(lanes_path)
    sections = [
        parse_detector(s, DEFAULT_HALF_LENGTH_M, option="--section", named=False) for s in texts
    ] or [default_detector(lane_map)]
    rec = read_input(rec_path, topic, mapping, strict=strict).recording

    traffic_rows = []
    for sec in sections:
        for r in lane_statistics(
            detector_crossings(rec, lane_map, sec), lane_map, interval_s=interval
        ):
            traffic_rows.append(
                {
                    "section": sec.name,
                    "lane_id": r.lane_id,
                    "interval_start": r.start_s,
                    "interval_s": interval,
                    "vehicles": r.vehicles,
                    "flow_vph": r.flow_veh_h,
                    "mean_speed_kmh": r.time_mean_speed_kmh,
                    "heavy_vehicles": r.heavy_vehicles,
                    "space_mean_speed_kmh": r.space_mean_speed_kmh,
                    "density_veh_km": r.density_veh_km,
                    "mean_headway_s": r.mean_headway_s,
                    "v85_kmh": r.v85_kmh,
                }
            )
    found = recording_conflicts(rec, lane_map, cfg)
    conflict_rows = [dataclasses.asdict(c) for c in found]
    for suffix in (".csv", ".parquet"):
        write_rows(traffic_rows, TRAFFIC_COLUMNS, out / f"traffic{suffix}")
        write_rows(conflict_rows, CONFLICT_COLUMNS, out / f"conflicts{suffix}")

    by_type = {t: sum(c.type == t for c in found) for t in sorted({c.type for c in found})}
    summary = {
        "input": str(rec_path),
        "out": str(out),
        "sections": [s.name for s in sections],
        "interval_s": interval,
        "vehicles": sum(r["vehicles"] for r in traffic_rows),
        "traffic_rows": len(traffic_rows),
        "conflicts": len(found),
        "conflicts_by_type": by_type,
        "ttc_max_s": cfg.safety.ttc_max_s,
        "pet_max_s": cfg.safety.pet_max_s,
    }
    if json:
        print_json(summary)
        return
    for sec in sections:
        n = sum(r["vehicles"] for r in traffic_rows if r["section"] == sec.name)
        console.print(f"section {sec.name}: {n} vehicles", highlight=False)
    kinds = ", ".join(f"{n} {t}" for t, n in by_type.items()) or "none"
    console.print(
        f"{len(found)} conflicts (TTC <= {cfg.safety.ttc_max_s:g} s or PET <= "
        f"{cfg.safety.pet_max_s:g} s): {kinds}",
        highlight=False,
    )
    console.print(f"wrote {out / 'traffic.csv'} and {out / 'conflicts.csv'}", highlight=False)
