"""``roadwatch suite``: the accuracy suite — simulated scenarios across kinds, seeds, noise levels
and 10/25 Hz, detected with one or more presets, scored and printed beside the paper's results.

The tables are also what ``benchmarks/accuracy.py`` prints (:func:`render_suite`).
"""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import orjson
import typer
from rich.console import Console
from rich.table import Table

from roadwatch.cli.common import console as default_console
from roadwatch.cli.common import err_console, sigterm_as_interrupt
from roadwatch.errors import InputError
from roadwatch.evaluate.metrics import EvaluationReport, TypeMetrics
from roadwatch.evaluate.suite import (
    ACCIDENT,
    PAPER_RESULTS,
    QUIET_KINDS,
    TARGET_NOISE,
    SuiteReport,
    check_targets,
    get_spec,
    override_spec,
)
from roadwatch.io.atomic import atomic_path
from roadwatch.runners.suite import ScenarioRun, SuiteRun, default_cache_dir, run_suite

#: Quiet-kind alarms listed one by one per preset (the rest are counted only).
QUIET_DETAIL_LIMIT = 12
#: Scenarios with accident errors listed by name per preset.
ERROR_LIST_LIMIT = 40
DEFAULT_PRESETS: tuple[str, ...] = ("default", "paper")
#: Exit code when ``--check-live`` finds a scenario whose live and batch events differ.
EXIT_LIVE_MISMATCH = 1
#: Exit code and message after Ctrl-C (the scenarios cached so far are kept).
EXIT_INTERRUPTED = 130
INTERRUPTED = "interrupted: the scenarios cached so far are kept; a rerun reuses them"


def fmt(v: float | None, digits: int = 3) -> str:
    return "-" if v is None else f"{v:.{digits}f}"


def git_head() -> str:
    """Short commit of the roadwatch source tree, ``+dirty`` when the package has uncommitted
    changes (``"unknown"`` outside a git checkout)."""
    import roadwatch

    pkg = Path(roadwatch.__file__).parent
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=pkg, capture_output=True, text=True
        )
        if out.returncode != 0:
            return "unknown"
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--", "."], cwd=pkg, capture_output=True, text=True
        )
        return out.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    except OSError:
        return "unknown"


def prf_cells(m: TypeMetrics | None) -> list[str]:
    if m is None:
        return ["-"] * 8
    return [
        str(m.tp),
        str(m.fp),
        str(m.fn),
        fmt(m.precision),
        fmt(m.recall),
        fmt(m.f1),
        fmt(m.ap),
        fmt(m.mean_delay_s, 2),
    ]


def headline(run: SuiteRun) -> Table:
    t = Table(title=f"Accident detection — suite '{run.spec.name}' vs the paper")
    for col in ("method", "TP", "FP", "FN", "P", "R", "F1", "AP", "delay s", "max s", "FA/h"):
        t.add_column(col, justify="left" if col == "method" else "right")
    for label, rep in run.reports.items():
        a = rep.accident()
        cells = prf_cells(a)
        extra = (
            ["-", "-"] if a is None else [fmt(a.max_delay_s, 2), fmt(a.false_alarms_per_hour, 2)]
        )
        t.add_row(f"roadwatch '{label}' (suite, all noise)", *cells, *extra)
    for label, rep in run.reports.items():
        a = rep.accident(TARGET_NOISE)
        if a is None:
            continue
        extra = [fmt(a.max_delay_s, 2), fmt(a.false_alarms_per_hour, 2)]
        t.add_row(f"roadwatch '{label}' (suite, {TARGET_NOISE})", *prf_cells(a), *extra)
    for p in PAPER_RESULTS:
        t.add_row(
            f"paper {p.method} (its test set)",
            "-",
            "-",
            "-",
            fmt(p.precision),
            fmt(p.recall),
            fmt(p.f1),
            fmt(p.ap, 2),
            "-",
            "-",
            "-",
        )
    return t


def targets_table(run: SuiteRun) -> Table:
    t = Table(title=f"Detector targets at {TARGET_NOISE} noise")
    t.add_column("target")
    for label in run.reports:
        t.add_column(label, justify="right")
    checks = {label: check_targets(rep) for label, rep in run.reports.items()}
    first = next(iter(checks.values()))
    for i, c in enumerate(first):
        cells = []
        for label in run.reports:
            ck = checks[label][i]
            mark = {True: "ok", False: "MISS", None: "n/a"}[ck.passed]
            cells.append(f"{fmt(ck.measured)} {mark}")
        t.add_row(f"{c.target.name} {c.target.op} {c.target.value:g}", *cells)
    return t


def per_type_table(label: str, report: EvaluationReport) -> Table:
    jam = report.jam.to_dict()
    notes = [
        "ign: predictions on don't-care truth (queued vehicles, the speeding band), ignored",
        f"jam cause links {jam['cause_linked']}/{jam['with_cause']} "
        f"({jam['cause_wrong']} wrong, {jam['cause_unlinked']} unlinked)",
    ]
    if jam["tail_n"]:
        notes.append(
            f"jam tail at detection: median {jam['tail_error_median_m']:.1f} m, "
            f"max {jam['tail_error_max_m']:.1f} m (n={jam['tail_n']})"
        )
    t = Table(title=f"Per event type — '{label}', all scenarios pooled", caption="; ".join(notes))
    cols = ("type", "TP", "FP", "FN", "P", "R", "F1", "AP", "delay s", "max s", "FA/h", "ign")
    for col in cols:
        t.add_column(col, justify="left" if col == "type" else "right")
    for m in (*report.per_type, report.overall):
        t.add_row(
            m.type + (" (absent)" if m.absent else ""),
            *prf_cells(m),
            fmt(m.max_delay_s, 2),
            fmt(m.false_alarms_per_hour, 2),
            str(m.dont_care_pred),
        )
    return t


def breakdown_table(run: SuiteRun, title: str, attr: str) -> Table:
    t = Table(title=f"Accident P / R / F1 {title}")
    t.add_column(title.removeprefix("per "))
    for label in run.reports:
        t.add_column(f"{label}: TP/FP/FN", justify="right")
        t.add_column(f"{label}: P / R / F1", justify="right")
        t.add_column(f"{label}: delay s", justify="right")
    groups = list(getattr(next(iter(run.reports.values())), attr))
    for g in groups:
        cells: list[str] = []
        for rep in run.reports.values():
            sub = getattr(rep, attr).get(g)
            a = None
            if sub is not None and ACCIDENT in sub.types:
                a = sub.row(ACCIDENT)
            if a is None:
                cells += ["-", "-", "-"]
            else:
                cells += [
                    f"{a.tp}/{a.fp}/{a.fn}",
                    f"{fmt(a.precision)} / {fmt(a.recall)} / {fmt(a.f1)}",
                    fmt(a.mean_delay_s, 2),
                ]
        t.add_row(str(g), *cells)
    return t


def quiet_table(run: SuiteRun) -> Table:
    t = Table(title=f"Accident / breakdown alarms in {' + '.join(QUIET_KINDS)} scenarios")
    t.add_column("preset")
    t.add_column("scenarios", justify="right")
    noises = run.spec.noises
    for n in (*noises, "all"):
        t.add_column(f"{n}: acc / brk", justify="right")
    for label, rep in run.reports.items():
        cells = []
        for n in (*noises, None):
            c = rep.quiet_alarm_counts(n)
            cells.append(f"{c['accident']} / {c['breakdown']}")
        t.add_row(label, str(rep.quiet_scenarios), *cells)
    return t


def print_quiet_detail(console: Console, rep: SuiteReport, limit: int = QUIET_DETAIL_LIMIT) -> None:
    if not rep.quiet_alarms:
        return
    console.print(f"  '{rep.label}' quiet-kind alarms (first {limit}):")
    for a in rep.quiet_alarms[:limit]:
        console.print(
            f"    {a.scenario}: {a.type} ({a.status}) at {a.start_time:.1f} s, "
            f"tracks {list(a.track_ids[:4])}",
            markup=False,
        )


def print_accident_errors(
    console: Console, rep: SuiteReport, limit: int = ERROR_LIST_LIMIT
) -> None:
    """The scenarios where the preset missed an accident or claimed a false one."""
    errors = rep.accident_errors()
    if not errors:
        return
    shown = list(errors.items())[:limit]
    console.print(
        f"  '{rep.label}' accident errors in {len(errors)} scenario(s) (TP/FP/FN"
        + (f", first {limit}" if len(errors) > limit else "")
        + "): "
        + ", ".join(f"{k} {tp}/{fp}/{fn}" for k, (tp, fp, fn) in shown),
        markup=False,
    )


def render_suite(run: SuiteRun, console: Console, commit: str = "") -> None:
    """Print every table of a suite run."""
    s = run.spec
    console.print(
        f"suite '{s.name}': {len(s)} scenarios = {len(s.kinds)} kinds x seeds {list(s.seeds)} x "
        f"noise {list(s.noises)} x {list(s.rates_hz)} Hz x roads {list(s.roads)}, "
        f"{s.duration_s:g} s each "
        f"({s.recorded_s / 3600:.2f} h recorded); commit {commit or 'unknown'}",
        markup=False,
    )
    console.print(headline(run))
    console.print(targets_table(run))
    for label, rep in run.reports.items():
        console.print(per_type_table(label, rep.overall))
    console.print(breakdown_table(run, "per noise", "by_noise"))
    console.print(breakdown_table(run, "per rate_hz", "by_rate"))
    console.print(breakdown_table(run, "per kind", "by_kind"))
    console.print(quiet_table(run))
    for rep in run.reports.values():
        print_quiet_detail(console, rep)
        print_accident_errors(console, rep)
    for f in run.failures:
        last = (f.error or "").strip().splitlines()[-1:] or ["?"]
        console.print(f"FAILED {f.key.name}: {last[0]}", markup=False)
    print_live_check(console, run)
    det = ", ".join(f"'{k}' {v.detect_s:.1f} s" for k, v in run.reports.items())
    n_det = next(iter(run.reports.values())).n_detections
    console.print(
        f"wall {run.wall_s:.1f} s on {run.workers} worker(s): {run.n_generated} simulated, "
        f"{run.n_cached} from cache ({run.gen_s:.1f} s generating/loading, summed over "
        f"scenarios), {len(run.failures)} failed; detector {det} for {n_det:,} detections per "
        f"preset; cache {run.cache_dir or '-'}",
        markup=False,
    )


def live_mismatches(run: SuiteRun) -> dict[str, dict[str, str]]:
    """Per preset, the scenarios whose live (stream) and batch final events differ (only for a
    run with the live check)."""
    return {k: dict(v.live_mismatches) for k, v in run.reports.items() if v.live_mismatches}


def print_live_check(console: Console, run: SuiteRun) -> None:
    """One line per preset with the live check's result, and each scenario that failed it."""
    for label, rep in run.reports.items():
        if not rep.live_checked:
            continue
        bad = rep.live_mismatches
        console.print(
            f"live = batch '{label}': {rep.live_checked - len(bad)} of {rep.live_checked} "
            f"scenarios identical" + ("" if not bad else f", {len(bad)} DIFFER"),
            markup=False,
        )
        for name, diff in bad.items():
            console.print(f"  live != batch {name}: {diff}", markup=False)


def suite_json(run: SuiteRun, commit: str = "") -> dict[str, Any]:
    """The whole run as a JSON-ready dict: spec, timings, failures, the paper's rows, one report
    and the target checks per preset."""
    return {
        "commit": commit,
        "spec": run.spec.to_dict(),
        "wall_s": run.wall_s,
        "workers": run.workers,
        "n_generated": run.n_generated,
        "n_cached": run.n_cached,
        "gen_s": run.gen_s,
        "fingerprint": run.fingerprint,
        "failures": [{"scenario": f.key.name, "error": f.error} for f in run.failures],
        "paper": [p.__dict__ for p in PAPER_RESULTS],
        "reports": {k: v.to_dict() for k, v in run.reports.items()},
        "targets": {
            k: [
                {**c.target.__dict__, "measured": c.measured, "passed": c.passed}
                for c in check_targets(v)
            ]
            for k, v in run.reports.items()
        },
    }


def run_and_report(
    spec_name: str,
    presets: list[str] | None,
    cache: Path | None,
    no_cache: bool,
    workers: int,
    json_out: Path | None,
    quiet: bool,
    console: Console,
    overrides: Mapping[str, str | None] | None = None,
    check_live: bool = False,
) -> SuiteRun:
    """Run the named suite and print it (progress lines on stderr unless ``quiet``); ``json_out``
    gets the JSON report (atomically); ``overrides`` replace grid fields
    (:func:`~roadwatch.evaluate.suite.override_spec`); ``check_live`` also runs the stream
    driver on every scenario (see :func:`live_mismatches`). Bad input raises
    :class:`InputError`."""
    spec = override_spec(get_spec(spec_name), overrides or {})
    if workers < 1:
        raise InputError(f"expected at least 1 worker, got {workers}", source="--workers")
    if json_out is not None and json_out.is_dir():
        raise InputError("is a folder, expected a file to write", source=json_out)
    t0 = time.perf_counter()

    def progress(r: ScenarioRun, done: int, total: int) -> None:
        if quiet:
            return
        state = "error" if r.error else ("cached" if r.cached else "simulated")
        err_console.print(
            f"[{time.perf_counter() - t0:6.1f} s] {done:3d}/{total} {r.key.name}: {state} "
            f"({r.gen_s:.1f} s)",
            markup=False,
        )

    cache_dir = None if no_cache else (cache or default_cache_dir())
    commit = git_head()  # before the run: others may commit while it runs
    run = run_suite(
        spec,
        presets or list(DEFAULT_PRESETS),
        cache_dir=cache_dir,
        workers=workers,
        progress=progress,
        check_live=check_live,
    )
    render_suite(run, console, commit)
    if json_out is not None:
        try:
            with atomic_path(json_out) as tmp:
                tmp.write_bytes(orjson.dumps(suite_json(run, commit), option=orjson.OPT_INDENT_2))
        except OSError as err:
            raise InputError(f"cannot write ({err.strerror})", source=json_out) from None
    return run


def suite(
    spec: str = typer.Option(
        "quick", "--spec", help="Suite: quick, default, scenes, long or merge."
    ),
    preset: list[str] | None = typer.Option(
        None,
        "--preset",
        help="Detector preset or TOML file; repeat for several (default: default and paper).",
    ),
    cache: Path | None = typer.Option(
        None, "--cache", help="Scenario cache folder (default ~/.cache/roadwatch/suite)."
    ),
    no_cache: bool = typer.Option(False, "--no-cache", help="Simulate in memory, store nothing."),
    workers: int = typer.Option(2, "--workers", help="Processes."),
    json: Path | None = typer.Option(None, "--json", help="Also write the report as JSON here."),
    quiet: bool = typer.Option(False, "--quiet", help="No per-scenario progress lines."),
    kinds: str | None = typer.Option(None, "--kinds", help="Replace the spec's kinds (a,b,...)."),
    seeds: str | None = typer.Option(
        None, "--seeds", help="Replace the spec's seeds (tuning: 2..7, not the held-out 11..13)."
    ),
    noises: str | None = typer.Option(None, "--noises", help="Replace the noise levels."),
    rates: str | None = typer.Option(None, "--rates", help="Replace the frame rates, Hz."),
    duration: str | None = typer.Option(None, "--duration", help="Replace the length, s."),
    roads: str | None = typer.Option(
        None, "--roads", help="Replace the road variants (straight, curved)."
    ),
    check_live: bool = typer.Option(
        False,
        "--check-live",
        help="Also run the live (stream) driver on every scenario; exit 1 where its final "
        "events differ from the batch's.",
    ),
) -> None:
    """Accuracy suite: simulate (or load cached) scenarios, detect, score, print beside the paper."""
    grid = {
        "kinds": kinds,
        "seeds": seeds,
        "noises": noises,
        "rates_hz": rates,
        "duration_s": duration,
        "roads": roads,
    }
    try:
        with sigterm_as_interrupt():
            run = run_and_report(
                spec, preset, cache, no_cache, workers, json, quiet, default_console, grid,
                check_live,
            )  # fmt: skip
    except KeyboardInterrupt:
        err_console.print(INTERRUPTED, markup=False)
        raise typer.Exit(EXIT_INTERRUPTED) from None
    sys.stdout.flush()
    if live_mismatches(run):
        raise typer.Exit(EXIT_LIVE_MISMATCH)
