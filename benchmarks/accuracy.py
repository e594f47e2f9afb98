"""Accuracy suite: simulated scenarios across kinds, seeds, noise levels and 10/25 Hz, scored
against their ground truth and printed beside the paper's reported results.

Run: ``.venv/bin/python benchmarks/accuracy.py [--spec quick|default] [--preset default|paper]...
[--cache DIR | --no-cache] [--workers N] [--json OUT]`` (needs ``roadwatch[sim]`` for scenarios
not yet in the cache). Without ``--preset`` both the ``default`` and the ``paper`` presets run.
Scenarios are cached (default ``~/.cache/roadwatch/suite``), so a rerun only runs the detector.

Prints: the headline accident table (roadwatch presets and the paper's rows), the detector's
accuracy targets at moderate noise, a per-type table, accident P/R/F1 per noise level, per rate
and per kind, false alarms in ``jam``/``normal`` scenarios, and the wall time.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

import orjson
from rich.console import Console
from rich.table import Table

from roadwatch.errors import InputError
from roadwatch.evaluate.metrics import EvaluationReport, TypeMetrics
from roadwatch.evaluate.suite import (
    ACCIDENT,
    PAPER_RESULTS,
    QUIET_KINDS,
    SPECS,
    TARGET_NOISE,
    SuiteReport,
    check_targets,
    get_spec,
)
from roadwatch.io.atomic import atomic_path
from roadwatch.pipeline.suite_runner import ScenarioRun, SuiteRun, default_cache_dir, run_suite

ROOT = Path(__file__).resolve().parents[1]


def fmt(v: float | None, digits: int = 3) -> str:
    return "-" if v is None else f"{v:.{digits}f}"


def git_head() -> str:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True
        )
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--", "src"], cwd=ROOT, capture_output=True, text=True
        )
        return out.stdout.strip() + ("+dirty-src" if dirty.stdout.strip() else "")
    except OSError:
        return "?"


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
    t = Table(title=f"Per event type — '{label}', all scenarios pooled")
    for col in ("type", "TP", "FP", "FN", "P", "R", "F1", "AP", "delay s", "max s", "FA/h"):
        t.add_column(col, justify="left" if col == "type" else "right")
    for m in (*report.per_type, report.overall):
        t.add_row(
            m.type + (" (absent)" if m.absent else ""),
            *prf_cells(m),
            fmt(m.max_delay_s, 2),
            fmt(m.false_alarms_per_hour, 2),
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


def print_quiet_detail(console: Console, rep: SuiteReport, limit: int = 12) -> None:
    if not rep.quiet_alarms:
        return
    console.print(f"  '{rep.label}' quiet-kind alarms (first {limit}):")
    for a in rep.quiet_alarms[:limit]:
        console.print(
            f"    {a.scenario}: {a.type} at {a.start_time:.1f} s, tracks {list(a.track_ids[:4])}",
            markup=False,
        )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--spec", default="quick", choices=sorted(SPECS))
    ap.add_argument(
        "--preset",
        action="append",
        help="preset name or TOML path; repeat for several (default: default and paper)",
    )
    ap.add_argument("--cache", type=Path, default=None, help="scenario cache folder")
    ap.add_argument("--no-cache", action="store_true", help="generate in memory, store nothing")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", type=Path, default=None, help="write the full report as JSON")
    ap.add_argument("--quiet", action="store_true", help="no per-scenario progress lines")
    args = ap.parse_args(argv)
    console = Console(width=160)
    err = Console(stderr=True)
    presets = args.preset or ["default", "paper"]
    cache = None if args.no_cache else (args.cache or default_cache_dir())
    try:
        spec = get_spec(args.spec)
    except InputError as e:
        err.print(f"error: {e}", markup=False)
        return 2
    t0 = time.perf_counter()

    def progress(r: ScenarioRun, done: int, total: int) -> None:
        if args.quiet:
            return
        state = "error" if r.error else ("cached" if r.cached else "simulated")
        err.print(
            f"[{time.perf_counter() - t0:6.1f} s] {done:3d}/{total} {r.key.name}: {state} "
            f"({r.gen_s:.1f} s)",
            markup=False,
        )

    try:
        run = run_suite(spec, presets, cache_dir=cache, workers=args.workers, progress=progress)
    except InputError as e:
        err.print(f"error: {e}", markup=False)
        return 2
    head = git_head()
    s = spec
    console.print(
        f"suite '{s.name}': {len(s)} scenarios = {len(s.kinds)} kinds x seeds {list(s.seeds)} x "
        f"noise {list(s.noises)} x {list(s.rates_hz)} Hz, {s.duration_s:g} s each "
        f"({s.recorded_s / 3600:.2f} h recorded); commit {head}",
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
    for f in run.failures:
        console.print(f"FAILED {f.key.name}: {f.error.strip().splitlines()[-1]}", markup=False)
    det = {label: rep.detect_s for label, rep in run.reports.items()}
    n_det = next(iter(run.reports.values())).n_detections
    console.print(
        f"wall {run.wall_s:.1f} s on {run.workers} worker(s): {run.n_generated} simulated, "
        f"{run.n_cached} from cache ({run.gen_s:.1f} s generating/loading, summed), "
        f"{len(run.failures)} failed; detector "
        + ", ".join(f"'{k}' {v:.1f} s" for k, v in det.items())
        + f" for {n_det:,} detections per preset; cache {run.cache_dir or '-'}",
        markup=False,
    )
    if args.json is not None:
        doc = {
            "commit": head,
            "spec": spec.to_dict(),
            "wall_s": run.wall_s,
            "workers": run.workers,
            "n_generated": run.n_generated,
            "n_cached": run.n_cached,
            "failures": [{"scenario": f.key.name, "error": f.error} for f in run.failures],
            "fingerprint": run.fingerprint,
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
        with atomic_path(args.json) as tmp:
            tmp.write_bytes(orjson.dumps(doc, option=orjson.OPT_INDENT_2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
