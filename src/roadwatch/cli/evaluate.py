"""``roadwatch evaluate``: score predicted events against ground truth, per event type."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import orjson
import typer
from rich import box
from rich.table import Table

from roadwatch.cli.common import console
from roadwatch.errors import InputError
from roadwatch.evaluate.matching import DEFAULT_RADIUS_M, DEFAULT_SLACK_S, MatchConfig
from roadwatch.evaluate.metrics import EvaluationReport, TypeMetrics
from roadwatch.evaluate.metrics import evaluate as score
from roadwatch.events import Event
from roadwatch.io.events import read_events

_NONE = "—"


def evaluate(
    pred: Path = typer.Option(..., "--pred", help="Predicted events (JSON Lines)."),
    truth: Path = typer.Option(..., "--truth", help="True events (JSON Lines)."),
    json: bool = typer.Option(False, "--json", help="Print the report as JSON only."),
    meta: Path | None = typer.Option(
        None, "--meta", help="Scenario meta.json: duration_s and absent_types."
    ),
    duration: float | None = typer.Option(
        None,
        "--duration",
        help="Recording length in s for false alarms per hour "
        "(default: meta.json's duration_s, else the span of the events' times).",
    ),
    slack: float = typer.Option(DEFAULT_SLACK_S, "--slack", help="Time slack in s."),
    radius: float = typer.Option(DEFAULT_RADIUS_M, "--radius", help="Match radius in m."),
) -> None:
    """Precision, recall, F1, AP, detection delay and false alarms per hour per event type."""
    for name, value in (("--slack", slack), ("--radius", radius)):
        if not math.isfinite(value) or value < 0:
            raise InputError(f"expected a finite number >= 0, got {value}", source=name)
    if duration is not None and (not math.isfinite(duration) or duration <= 0):
        raise InputError(
            f"expected a finite number of seconds > 0, got {duration}", source="--duration"
        )
    pred_events = read_events(pred)
    truth_events = read_events(truth)
    absent: tuple[str, ...] = ()
    if meta is not None:
        from roadwatch.io.meta import read_meta

        scenario = read_meta(meta)
        absent = scenario.absent_types
        if duration is None:
            duration = scenario.duration_s
    if duration is None:
        duration = events_span(pred_events + truth_events)
    try:
        report = score(
            pred_events,
            truth_events,
            duration_s=duration,
            absent_types=absent,
            config=MatchConfig(slack_s=slack, radius_m=radius),
        )
    except InputError as err:
        raise err.with_source(meta if meta is not None else truth) from None
    if json:
        sys.stdout.write(orjson.dumps(report.to_dict(), option=orjson.OPT_INDENT_2).decode() + "\n")
        return
    console.print(_table(report, pred, truth))


def events_span(events: list[Event]) -> float | None:
    """Seconds from the earliest ``start_time`` to the latest ``end_time`` or ``detected_time``."""
    if not events:
        return None
    first = min(e.start_time for e in events)
    last = max(
        e.end_time if e.detected_time is None else max(e.end_time, e.detected_time) for e in events
    )
    return last - first


def _fmt(value: float | None, digits: int) -> str:
    return _NONE if value is None else f"{value:.{digits}f}"


def _cells(m: TypeMetrics) -> list[str]:
    return [
        m.type + ("*" if m.absent else ""),
        str(m.tp),
        str(m.fp),
        str(m.fn),
        _fmt(m.precision, 3),
        _fmt(m.recall, 3),
        _fmt(m.f1, 3),
        _fmt(m.ap, 3),
        _fmt(m.mean_delay_s, 2),
        _fmt(m.max_delay_s, 2),
        _fmt(m.false_alarms_per_hour, 2),
    ]


def _table(report: EvaluationReport, pred: Path, truth: Path) -> Table:
    duration = _NONE if report.duration_s is None else f"{report.duration_s:.1f} s"
    ignored = report.ignored.get("withdrawn_pred", 0)
    notes = [
        "Δt: detection delay in s",
        "FA/h: false alarms per hour",
        f"duration {duration}",
        f"slack {report.config.slack_s:g} s",
        f"radius {report.config.radius_m:g} m",
        f"{ignored} withdrawn predictions ignored",
        f"{report.ignored.get('dont_care_pred', 0)} predictions on "
        f"{report.ignored.get('dont_care_truth', 0)} don't-care truths ignored",
    ]
    jam = report.jam
    if jam.with_cause:
        notes.append(f"jam cause links {jam.cause_linked}/{jam.with_cause}")
    if jam.tail_errors_m:
        notes.append(f"jam tail error mean {jam.to_dict()['tail_error_mean_m']:.1f} m")
    if any(m.absent for m in report.per_type):
        notes.insert(0, "*: declared absent")
    table = Table(
        title=f"{pred.name} vs {truth.name}",
        caption="; ".join(notes),
        box=box.SIMPLE_HEAD,
        pad_edge=False,
        padding=(0, 0),
    )
    table.add_column("type", no_wrap=True)
    for name in ("TP", "FP", "FN", "P", "R", "F1", "AP", "mean Δt", "max Δt", "FA/h"):
        table.add_column(name, justify="right", no_wrap=True)
    for m in report.per_type:
        table.add_row(*_cells(m))
    table.add_section()
    table.add_row(*_cells(report.overall), style="bold")
    return table
