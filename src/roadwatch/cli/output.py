"""What the commands print: the event summary shared by ``detect`` and ``demo``, JSON for scripts."""

from __future__ import annotations

import sys
from collections import Counter
from pathlib import Path
from typing import Any

import orjson
from rich.table import Table

from roadwatch.cli.common import console
from roadwatch.events import STATUSES, Event

#: Events listed in the summary table at most.
TABLE_MAX_ROWS = 40


def print_json(document: Any) -> None:
    """One JSON document on stdout (indented, keys in the order given): ``--json`` output."""
    sys.stdout.write(
        orjson.dumps(document, option=orjson.OPT_INDENT_2 | orjson.OPT_SERIALIZE_NUMPY).decode()
        + "\n"
    )


def event_counts(events: list[Event]) -> dict[str, dict[str, int]]:
    """Events by type (sorted) and status: ``{type: {confirmed, candidate, withdrawn}}``."""
    by_type: dict[str, Counter] = {}
    for e in events:
        by_type.setdefault(e.type, Counter())[e.status] += 1
    return {t: {s: by_type[t][s] for s in STATUSES} for t in sorted(by_type)}


def print_event_summary(events: list[Event], source: Path, preset: str, driver: str) -> None:
    """Counts of ``events`` by type and status, then a table of the first counted events."""
    head = Table()
    head.add_column("type")
    for col in STATUSES:
        head.add_column(col, justify="right")
    for typ, c in event_counts(events).items():
        head.add_row(typ, *(str(c[s]) for s in STATUSES))
    if not events:
        console.print(f"no events in {source}")
        return
    # the title as its own line: a table title longer than the table would wrap
    console.print(f"events in {source} (config {preset}, {driver})", highlight=False)
    console.print(head)
    shown = [e for e in events if e.counts][:TABLE_MAX_ROWS]
    if not shown:
        return
    tab = Table(title=f"events (first {len(shown)})" if len(shown) == TABLE_MAX_ROWS else "events")
    for col in ("type", "status", "start s", "detected s", "end s", "tracks", "lane", "x m", "y m"):
        numeric = col.endswith((" s", " m"))
        tab.add_column(col, justify="right" if numeric else "left", no_wrap=col != "tracks")
    for e in shown:
        tracks = ",".join(e.track_ids[:3]) + (
            f" +{len(e.track_ids) - 3}" if len(e.track_ids) > 3 else ""
        )
        tab.add_row(
            e.type,
            e.status,
            f"{e.start_time:.2f}",
            f"{e.detected_time:.2f}" if e.detected_time is not None else "",
            f"{e.end_time:.2f}",
            tracks,
            e.lane_id or "",
            f"{e.x:.1f}",
            f"{e.y:.1f}",
        )
    console.print(tab)
