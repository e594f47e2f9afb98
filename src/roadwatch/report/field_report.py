"""The field-run report from a ``roadwatch batch`` output folder: the paper's field-run table
(recordings, hours, unique vehicles, standing vehicles in lanes, on the shoulder, breakdowns,
accidents) beside the paper's own, events per day and per hour of day (UTC; only where the
recordings run on Unix time), a map of event places along the road (hot spots) and the worst
recordings (most accidents and breakdowns, then most events per hour).

It reads ``summary.json``, ``recordings/*/done.json`` and ``events.parquet`` as the batch wrote
them (:mod:`roadwatch.runners.batch`); it runs no detection.
"""

from __future__ import annotations

import datetime as dt
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from roadwatch.errors import InputError
from roadwatch.io.events_dataset import UNIX_TIME_MIN_S, read_events_dataset
from roadwatch.io.jsonfile import load_json
from roadwatch.report.html import Card, FigureItem, Section, Table, write_report
from roadwatch.report.style import event_colour, new_figure
from roadwatch.runners.batch import (
    DATASET_NAME,
    DONE_NAME,
    RECORDINGS_DIR,
    SUMMARY_NAME,
)

#: The paper's field run (reference-method.md): 128 days, 12,290 fifteen-minute segments.
PAPER_FIELD_RUN: dict[str, float] = {
    "recordings": 12_290,
    "hours": 12_290 * 0.25,
    "unique vehicles": 831_969,
    "standing in lanes": 3_748,
    "standing on the shoulder": 138,
    "breakdowns": 120,
    "accidents": 1,
}
#: Row of the field-run table -> event type counted for it.
FIELD_TYPES: dict[str, str] = {
    "standing in lanes": "standing_vehicle",
    "standing on the shoulder": "standing_shoulder",
    "breakdowns": "breakdown",
    "accidents": "accident",
}
#: Recordings listed as the worst, at most.
WORST_LIMIT = 10
#: m: bin width of the hot-spot histogram along x.
HOTSPOT_BIN_M = 50.0
HEIGHT_IN = 3.5


def _outcomes(folder: Path) -> list[dict[str, Any]]:
    out = []
    for p in sorted((folder / RECORDINGS_DIR).glob(f"*/{DONE_NAME}")):
        doc = load_json(p, "batch manifest")
        outcome = doc.get("outcome") if isinstance(doc, dict) else None
        if not isinstance(outcome, dict):
            raise InputError("manifest without an 'outcome' object", source=p, field="outcome")
        out.append(outcome)
    return out


def field_table(summary: dict[str, Any]) -> Table:
    """The field-run table: this run beside the paper's."""
    by_type = summary.get("events_by_type") or {}
    ours = {
        "recordings": summary.get("recordings", 0) - summary.get("failed", 0),
        "hours": summary.get("hours", 0.0),
        "unique vehicles": summary.get("unique_vehicles", 0),
        **{row: by_type.get(typ, 0) for row, typ in FIELD_TYPES.items()},
    }
    rows = tuple(
        (
            name,
            f"{ours[name]:,.2f}" if name == "hours" else f"{int(ours[name]):,}",
            f"{PAPER_FIELD_RUN[name]:,.1f}"
            if name == "hours"
            else f"{int(PAPER_FIELD_RUN[name]):,}",
        )
        for name in PAPER_FIELD_RUN
    )
    return Table(("", "this run", "paper (A9, 128 days)"), rows, "field run")


def _calendar(table: pa.Table) -> tuple[list[str], np.ndarray] | None:
    """UTC day and hour of each event's start (``None`` on a relative clock)."""
    start = table.column("start_time").to_numpy(zero_copy_only=False)
    if not start.size or start.min() < UNIX_TIME_MIN_S:
        return None
    days = table.column("date").to_pylist()
    hours = np.array([dt.datetime.fromtimestamp(t, tz=dt.UTC).hour for t in start])
    return days, hours


def counts_figure(table: pa.Table) -> Figure | None:
    """Events per UTC day and per hour of day, stacked by type (``None`` on a relative clock)."""
    cal = _calendar(table)
    if cal is None:
        return None
    days, hours = cal
    types = table.column("type").to_pylist()
    fig = new_figure(HEIGHT_IN)
    ax_d, ax_h = fig.subplots(1, 2)
    day_list = sorted(set(days))
    bottom_d = np.zeros(len(day_list))
    bottom_h = np.zeros(24)
    for typ in sorted(set(types)):
        mask = np.array([t == typ for t in types])
        per_day = np.array(
            [sum(1 for d, m in zip(days, mask, strict=True) if m and d == x) for x in day_list]
        )
        per_hour = np.bincount(hours[mask], minlength=24)
        ax_d.bar(day_list, per_day, bottom=bottom_d, color=event_colour(typ), label=typ)
        ax_h.bar(np.arange(24), per_hour, bottom=bottom_h, color=event_colour(typ))
        bottom_d += per_day
        bottom_h += per_hour
    for ax in (ax_d, ax_h):
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax_d.set_title("events per day (UTC)", fontsize=9)
    ax_d.tick_params(axis="x", labelrotation=45, labelsize=7)
    ax_h.set_title("events per hour of day (UTC)", fontsize=9)
    ax_h.set_xlabel("hour")
    ax_d.legend(fontsize=7)
    return fig


def hotspot_figure(table: pa.Table) -> Figure:
    """Event places: ``(x, y)`` per type above, counts per :data:`HOTSPOT_BIN_M` along x below."""
    x = table.column("x").to_numpy(zero_copy_only=False)
    y = table.column("y").to_numpy(zero_copy_only=False)
    types = np.array(table.column("type").to_pylist(), dtype=object)
    fig = new_figure(HEIGHT_IN * 1.6)
    ax_map, ax_hist = fig.subplots(2, 1, sharex=True)
    if x.size:
        lo = np.floor(x.min() / HOTSPOT_BIN_M) * HOTSPOT_BIN_M
        edges = np.arange(lo, x.max() + HOTSPOT_BIN_M, HOTSPOT_BIN_M)
        if edges.size < 2:
            edges = np.array([lo, lo + HOTSPOT_BIN_M])
        names = sorted(set(types))
        for typ in names:
            m = types == typ
            ax_map.plot(x[m], y[m], "o", ms=4, alpha=0.7, color=event_colour(typ), label=typ)
        ax_hist.hist(
            [x[types == t] for t in names],
            bins=edges,
            stacked=True,
            color=[event_colour(t) for t in names],
        )
        ax_map.legend(fontsize=7)
    ax_map.set_ylabel("y (m)")
    ax_map.set_title("event places (hot spots)", fontsize=9)
    ax_hist.set_ylabel(f"events per {HOTSPOT_BIN_M:g} m")
    ax_hist.set_xlabel("x (m)")
    return fig


def worst_table(outcomes: list[dict[str, Any]]) -> Table:
    """The recordings with the most accidents + breakdowns, then most events per hour."""

    def score(o: dict[str, Any]) -> tuple[int, float]:
        ev = o.get("events_by_type") or {}
        hours = max(float(o.get("duration_s") or 0.0) / 3600.0, 1e-9)
        return ev.get("accident", 0) + ev.get("breakdown", 0), sum(ev.values()) / hours

    ok = [o for o in outcomes if o.get("status") != "failed"]
    ranked = sorted(ok, key=score, reverse=True)[:WORST_LIMIT]
    rows = tuple(
        (
            str(o.get("input", o.get("key"))),
            f"{float(o.get('duration_s') or 0.0) / 60:.1f}",
            str((o.get("events_by_type") or {}).get("accident", 0)),
            str((o.get("events_by_type") or {}).get("breakdown", 0)),
            str(sum((o.get("events_by_type") or {}).values())),
            f"{score(o)[1]:.1f}",
        )
        for o in ranked
    )
    return Table(
        ("recording", "minutes", "accidents", "breakdowns", "events", "events per hour"),
        rows,
        f"worst recordings (first {WORST_LIMIT})",
    )


def write_field_report(out: str | Path, folder: str | Path) -> list[Path]:
    """Write the field-run report of a batch output folder; returns the paths written."""
    folder = Path(folder)
    if not (folder / SUMMARY_NAME).is_file():
        raise InputError(
            f"not a batch output folder (no {SUMMARY_NAME}); run roadwatch batch first",
            source=folder,
        )
    summary = load_json(folder / SUMMARY_NAME, "batch summary")
    if not isinstance(summary, dict):
        raise InputError("expected a JSON object", source=folder / SUMMARY_NAME)
    outcomes = _outcomes(folder)
    table = read_events_dataset(folder / DATASET_NAME)
    table = table.filter(pa.compute.not_equal(table.column("status"), "withdrawn"))
    figs = [FigureItem("hotspots", hotspot_figure(table), "event places along the road")]
    counts = counts_figure(table)
    if counts is not None:
        figs.insert(0, FigureItem("events-per-day-hour", counts, "events per day and per hour"))
    facts = (
        ("batch folder", str(folder)),
        ("recordings failed", str(summary.get("failed", 0))),
        ("detections", f"{summary.get('detections', 0):,}"),
        ("tracks", f"{summary.get('tracks', 0):,}"),
        ("events (not withdrawn)", f"{table.num_rows:,}"),
        ("calendar", "UTC" if counts is not None else "relative clock: no days or hours"),
    )
    card = Card("field run", facts, (field_table(summary), worst_table(outcomes)), tuple(figs))
    return write_report(out, f"roadwatch field run: {folder.name}", [Section("field run", (card,))])
