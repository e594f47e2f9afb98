"""What the commands print: the event summary shared by ``detect`` and ``demo``."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

from rich.table import Table

from roadwatch.cli.common import console
from roadwatch.events import Event

#: Events listed in the summary table at most.
TABLE_MAX_ROWS = 40


def print_event_summary(events: list[Event], source: Path, preset: str, driver: str) -> None:
    """Counts of ``events`` by type and status, then a table of the first counted events."""
    by_type: dict[str, Counter] = {}
    for e in events:
        by_type.setdefault(e.type, Counter())[e.status] += 1
    head = Table(title=f"events in {source} (config {preset}, {driver})")
    head.add_column("type")
    for col in ("confirmed", "candidate", "withdrawn"):
        head.add_column(col, justify="right")
    for typ in sorted(by_type):
        c = by_type[typ]
        head.add_row(typ, str(c["confirmed"]), str(c["candidate"]), str(c["withdrawn"]))
    if not events:
        console.print(f"no events in {source}")
        return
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
