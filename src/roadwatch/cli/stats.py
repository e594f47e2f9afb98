"""``roadwatch stats``: traffic statistics at cross-sections and the conflicts (surrogate safety
measures) of one recording, as ``DIR/traffic.csv`` and ``DIR/conflicts.csv`` (contract section 4),
each with a Parquet twin."""

from __future__ import annotations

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
    from roadwatch.traffic.detectors import default_detector
    from roadwatch.traffic.tables import (
        CONFLICT_COLUMNS,
        TRAFFIC_COLUMNS,
        conflict_rows,
        traffic_rows,
    )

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

    traffic = traffic_rows(rec, lane_map, sections, interval, cfg)
    found = conflict_rows(rec, lane_map, cfg)
    for suffix in (".csv", ".parquet"):
        write_rows(traffic, TRAFFIC_COLUMNS, out / f"traffic{suffix}")
        write_rows(found, CONFLICT_COLUMNS, out / f"conflicts{suffix}")

    by_type = {t: sum(c["type"] == t for c in found) for t in sorted({c["type"] for c in found})}
    summary = {
        "input": str(rec_path),
        "out": str(out),
        "sections": [s.name for s in sections],
        "interval_s": interval,
        "vehicles": sum(r["vehicles"] for r in traffic),
        "traffic_rows": len(traffic),
        "conflicts": len(found),
        "conflicts_by_type": by_type,
        "ttc_max_s": cfg.safety.ttc_max_s,
        "pet_max_s": cfg.safety.pet_max_s,
    }
    if json:
        print_json(summary)
        return
    for sec in sections:
        n = sum(r["vehicles"] for r in traffic if r["section"] == sec.name)
        console.print(f"section {sec.name}: {n} vehicles", highlight=False)
    kinds = ", ".join(f"{n} {t}" for t, n in by_type.items()) or "none"
    console.print(
        f"{len(found)} conflicts (TTC <= {cfg.safety.ttc_max_s:g} s or PET <= "
        f"{cfg.safety.pet_max_s:g} s): {kinds}",
        highlight=False,
    )
    console.print(f"wrote {out / 'traffic.csv'} and {out / 'conflicts.csv'}", highlight=False)
