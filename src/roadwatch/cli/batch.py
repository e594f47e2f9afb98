"""``roadwatch batch``: the detector over many recordings, in parallel, resumable."""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from pathlib import Path

import typer
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    SpinnerColumn,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.table import Table

from roadwatch.cli.common import console, err_console, sigterm_as_interrupt
from roadwatch.cli.output import print_json
from roadwatch.cli.reading import bag_options, mapping_option, strict_option, topic_option
from roadwatch.errors import InputError
from roadwatch.runners.batch import STATS_INTERVAL_S, BatchSummary, Outcome, Task, run_batch

#: Exit code when some recordings failed (the others' outputs are written).
EXIT_SOME_FAILED = 1
#: Exit code after Ctrl-C (128 + SIGINT).
EXIT_INTERRUPTED = 130


def batch(
    inputs: list[str] = typer.Argument(
        ...,
        help="Recordings: files, folders (searched recursively), globs, or @list.txt "
        "(one input per line).",
    ),
    out: Path = typer.Option(..., "--out", "-o", help="Output folder (resumable)."),
    lanes: Path | None = typer.Option(
        None,
        "--lanes",
        help="GeoJSON lane map for all recordings (default: lanes.geojson beside each).",
    ),
    preset: str = typer.Option("default", "--preset", help="Detector preset: default or paper."),
    config: Path | None = typer.Option(
        None, "--config", help="Detector config TOML (overrides --preset)."
    ),
    workers: int | None = typer.Option(
        None, "--workers", "-j", min=1, help="Local worker processes (default: all cores)."
    ),
    scheduler: str | None = typer.Option(
        None, "--scheduler", help="Dask scheduler address, e.g. tcp://10.0.0.5:8786 (runs there)."
    ),
    topic: str | None = topic_option(),
    mapping: str | None = mapping_option(),
    strict: bool = strict_option(),
    stats: bool = typer.Option(
        False,
        "--stats",
        help="Also traffic statistics (mid-view section) and conflicts per recording, merged "
        "into OUT/traffic.parquet and OUT/conflicts.parquet with the recording and UTC day.",
    ),
    stats_interval: float = typer.Option(
        STATS_INTERVAL_S,
        "--stats-interval",
        help="Interval of the --stats traffic figures, s (15 min).",
    ),
    json: bool = typer.Option(
        False, "--json", help="Print the summary as one JSON document (as in summary.json)."
    ),
) -> None:
    """Run the detector over many recordings; skip the ones already done; merge the events.

    Writes OUT/recordings/<name>/events.jsonl per recording, OUT/events.parquet (all events,
    partitioned by type) and OUT/summary.json. Exit code 1 if some recordings failed.
    """
    if stats and not (math.isfinite(stats_interval) and stats_interval > 0):
        raise InputError(
            f"must be a positive number of seconds, got {stats_interval}", field="--stats-interval"
        )
    if scheduler is not None:
        from roadwatch.cli.extras import require_extra

        require_extra("dask", "roadwatch batch --scheduler", ("distributed",))
    progress = _BatchProgress()
    try:
        with sigterm_as_interrupt(), progress:
            summary = run_batch(
                inputs,
                out,
                lanes=lanes,
                config=str(config) if config is not None else preset,
                workers=workers,
                scheduler=scheduler,
                read_options={
                    **bag_options(topic, mapping),
                    **({"strict": True} if strict else {}),
                },
                on_plan=progress.plan,
                on_result=progress.result,
                stats_interval_s=stats_interval if stats else 0.0,
            )
    except KeyboardInterrupt:
        err_console.print(
            f"interrupted: {progress.finished} recordings finished this run (those in progress "
            "finish before exit); run the same command again to resume",
            markup=False,
        )
        raise typer.Exit(EXIT_INTERRUPTED) from None
    if json:
        print_json(summary.to_dict())
    else:
        _print_summary(summary)
    if summary.failed:
        raise typer.Exit(EXIT_SOME_FAILED)


class _BatchProgress:
    """A rich progress bar: recordings done, throughput (recording-hours per hour), ETA."""

    def __init__(self) -> None:
        self.bar = Progress(
            SpinnerColumn(),
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[rate]}"),
            TimeElapsedColumn(),
            TextColumn("ETA"),
            TimeRemainingColumn(),
            console=err_console,
            transient=False,
        )
        self.task: int | None = None
        self.finished = 0
        self.hours = 0.0
        self.t0 = time.perf_counter()

    def __enter__(self) -> _BatchProgress:
        self.bar.__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        self.bar.__exit__(*exc)  # type: ignore[arg-type]

    def plan(self, tasks: Sequence[Task], skipped: Sequence[Outcome]) -> None:
        todo = len(tasks) - len(skipped)
        note = f" ({len(skipped)} already done)" if skipped else ""
        self.task = self.bar.add_task(f"recordings{note}", total=todo, rate="")
        self.t0 = time.perf_counter()

    def result(self, outcome: Outcome) -> None:
        self.finished += outcome.ok
        self.hours += outcome.duration_s / 3600.0
        if not outcome.ok:
            reason = outcome.error or ""
            where = "" if outcome.input in reason else f"{outcome.input}: "
            self.bar.console.print(f"failed: {where}{reason}", markup=False, highlight=False)
        elapsed_h = max(time.perf_counter() - self.t0, 1e-9) / 3600.0
        if self.task is not None:
            self.bar.update(
                self.task,
                advance=1,
                rate=f"{self.hours / elapsed_h:,.0f} rec-h/h",
            )


def _print_summary(s: BatchSummary) -> None:
    table = Table(title=f"batch summary ({s.out_dir})", show_header=False)
    table.add_row(
        "recordings",
        f"{s.recordings:,} ({s.processed:,} processed, {s.skipped:,} already done, {s.failed:,} failed)",
    )
    table.add_row(
        "hours",
        f"{s.hours:,.2f}" + (f" over {s.days} day{'s' if s.days != 1 else ''}" if s.days else ""),
    )
    table.add_row("unique vehicles", f"{s.unique_vehicles:,} ({s.tracks:,} tracks)")
    table.add_row("detections", f"{s.detections:,}")
    table.add_row(
        "events",
        f"{s.events:,}"
        + (": " + ", ".join(f"{k} {v:,}" for k, v in s.events_by_type.items()) if s.events else ""),
    )
    if s.salvaged:
        table.add_row(
            "salvaged", f"{len(s.salvaged):,} damaged file(s) read up to the damage (below)"
        )
    rate = s.hours * 3600.0 / s.wall_s if s.wall_s else 0.0
    table.add_row("wall time", f"{s.wall_s:,.1f} s ({rate:,.0f} recording-hours per hour)")
    console.print(table)
    for name, line in s.salvaged:
        err_console.print(f"salvaged: {name}: {line}", markup=False, highlight=False)
    if s.failed:
        err_console.print(f"{s.failed} recording(s) failed; see summary.json", markup=False)
