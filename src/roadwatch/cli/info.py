"""``roadwatch info``: what a recording holds."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import typer
from rich.table import Table

from roadwatch.classes import CLASS_NAMES
from roadwatch.cli.common import console
from roadwatch.cli.output import print_json
from roadwatch.cli.reading import mapping_option, read_input, strict_option, topic_option
from roadwatch.io.inputs import OpenedRecording
from roadwatch.io.salvage import Salvage


def info(
    input: Path = typer.Argument(..., help="Recording: table, OpenLABEL file or folder, or bag."),
    lanes: Path | None = typer.Option(None, "--lanes", help="GeoJSON lane map."),
    topic: str | None = topic_option(),
    mapping: str | None = mapping_option(),
    json: bool = typer.Option(False, "--json", help="Print the facts as one JSON document."),
    strict: bool = strict_option(),
) -> None:
    """Frames, duration, measured frame rate and jitter, tracks, classes, share on lanes.

    Also the clock the frame times are on (a bag's message stamps or its receive time) and, for
    a bag, the topic, message type and mapping read.
    """
    facts = recording_facts(read_input(input, topic, mapping, strict=strict), lanes)
    if json:
        print_json(facts)
        return
    table = Table(title=str(input), show_header=False)
    if "topic" in facts:
        table.add_row("topic", f"{facts['topic']} ({facts['msgtype']}, mapping {facts['mapping']})")
    if "salvaged" in facts:
        table.add_row("salvaged", Salvage(**facts["salvaged"]).line())
    table.add_row("clock", facts["clock"])
    table.add_row("detections", f"{facts['detections']:,}")
    table.add_row("frames", f"{facts['frames']:,}")
    table.add_row("duration", f"{facts['duration_s']:.2f} s")
    rate = facts["frame_rate"]
    table.add_row(
        "frame rate",
        f"{rate['rate_hz']:.3f} Hz (median interval {rate['median_dt_s'] * 1e3:.2f} ms, "
        f"jitter {rate['jitter_s'] * 1e3:.2f} ms, {rate['dropped']} dropped)",
    )
    table.add_row("tracks", f"{facts['tracks']:,}")
    table.add_row(
        "classes",
        ", ".join(
            f"{name} {c['tracks']} tracks / {c['detections']} det."
            for name, c in facts["classes"].items()
        ),
    )
    if "on_lanes" in facts:
        on = facts["on_lanes"]
        table.add_row("on lanes", f"{on['share']:.1%} of detections ({on['detections']:,})")
        table.add_row(
            "against lanes",
            ", ".join(
                f"{c['lane_id']} {c['against']}/{c['vehicles']}" for c in facts["against_lanes"]
            )
            + " moving vehicles",
        )
    console.print(table)
    for line in facts.get("warnings", ()):
        console.print(f"[yellow]warning:[/] {line}")


def recording_facts(opened: OpenedRecording, lanes: Path | None) -> dict[str, Any]:
    """What ``info`` shows, as plain values (``duration_s`` s, ``rate_hz`` Hz, intervals s)."""
    rec = opened.recording
    rate = rec.frame_rate()
    facts: dict[str, Any] = {"input": rec.source, "format": opened.format}
    if opened.bag is not None:
        bag = opened.bag
        facts.update(topic=bag.topic, msgtype=bag.msgtype, mapping=bag.mapping)
        facts["time_source"] = bag.clock
        if bag.salvage is not None:
            facts["salvaged"] = bag.salvage.to_dict()
    facts["clock"] = opened.clock
    facts.update(
        detections=rec.n_rows,
        frames=rec.n_frames,
        duration_s=rec.duration_s,
        frame_rate={
            "rate_hz": rate.rate_hz,
            "median_dt_s": rate.median_dt_s,
            "jitter_s": rate.jitter_s,
            "dropped": rate.dropped,
        },
        tracks=rec.n_tracks,
    )
    counts = np.bincount(rec.cls, minlength=len(CLASS_NAMES))
    per_track = np.bincount(rec.cls[rec.track_offsets[:-1]], minlength=len(CLASS_NAMES))
    facts["classes"] = {
        CLASS_NAMES[i]: {"tracks": int(per_track[i]), "detections": int(counts[i])}
        for i in np.flatnonzero(counts)
    }
    if lanes is not None:
        from roadwatch.config import load_config
        from roadwatch.io.lanes import read_lanes
        from roadwatch.road.checks import check_map

        check = check_map(read_lanes(lanes), rec, load_config())
        facts["on_lanes"] = {"share": check.share_on_lane, "detections": check.on_lane}
        facts["against_lanes"] = [
            {"lane_id": c.lane_id, "against": c.against, "vehicles": c.vehicles}
            for c in check.lanes
        ]
        facts["warnings"] = list(check.warnings)
    return facts
