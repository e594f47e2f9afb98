"""Accuracy of the detector on a folder of simulated scenarios (``roadwatch simulate`` outputs).

Usage: ``.venv/bin/python benchmarks/detect_accuracy.py SUITE_DIR [--preset default] [--stream]``
where SUITE_DIR holds one folder per scenario (tracks.parquet, lanes.geojson, truth.jsonl,
meta.json). Prints per-type precision/recall/F1/delay pooled over all scenarios, the accident
false alarms in ``jam`` and ``normal`` scenarios, and per-scenario accident outcomes.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from roadwatch.config import load_config
from roadwatch.evaluate import ScenarioCase, evaluate, evaluate_many
from roadwatch.io.events import read_events
from roadwatch.io.lanes import read_lanes
from roadwatch.io.table import read_table
from roadwatch.pipeline.detect import detect, run_stream

INCIDENTS = ("accident", "breakdown", "wrong_way")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("suite", type=Path)
    ap.add_argument("--preset", default="default")
    ap.add_argument("--stream", action="store_true")
    ap.add_argument("--verbose", action="store_true")
    ap.add_argument("--only", default="", help="scenario name prefix")
    ap.add_argument("--types", default="", help="comma-separated types to print")
    args = ap.parse_args()
    cfg = load_config(args.preset)
    cases = []
    false_alarms: list[str] = []
    t_total = 0.0
    rows = 0
    show = set(args.types.split(",")) if args.types else None
    for d in sorted(p for p in args.suite.iterdir() if (p / "tracks.parquet").is_file()):
        if not d.name.startswith(args.only):
            continue
        meta = json.loads((d / "meta.json").read_text())
        rec = read_table(d / "tracks.parquet")
        lanes = read_lanes(d / "lanes.geojson")
        truth = read_events(d / "truth.jsonl")
        t0 = time.perf_counter()
        pred = (run_stream if args.stream else detect)(rec, lanes, cfg)
        t_total += time.perf_counter() - t0
        rows += rec.n_rows
        case = ScenarioCase(pred, truth, meta["duration_s"], tuple(meta.get("absent_types", ())))
        cases.append(case)
        kind = meta["kind"]
        rep = evaluate(case.pred, case.truth, duration_s=case.duration_s,
                       absent_types=case.absent_types)  # fmt: skip
        acc = rep.row("accident") if "accident" in rep.types else None
        acc = None if acc is None else (acc.tp, acc.fp, acc.fn, acc.mean_delay_s)
        claims = [e for e in pred if e.counts]
        n_acc = sum(e.type == "accident" for e in claims)
        t_acc = sum(e.type == "accident" for e in truth)
        line = f"{d.name:24s} truth acc {t_acc} pred acc {n_acc}"
        if kind in ("jam", "normal"):
            bad = [e for e in claims if e.type in ("accident", "breakdown")]
            if bad:
                false_alarms.append(f"{d.name}: {[(e.type, e.start_time) for e in bad]}")
        if args.verbose:
            print(line, acc if acc is not None else "")
            for e in claims:
                if show and e.type not in show:
                    continue
                print("   pred", e.type, e.status, e.track_ids[:5], round(e.start_time, 2),
                      round(e.detected_time, 2), round(e.x, 1), round(e.y, 1), e.details.get("kinds"))  # fmt: skip
            for e in truth:
                print("   true", e.type, e.track_ids[:5], e.start_time, e.end_time, round(e.x, 1),
                      round(e.y, 1))  # fmt: skip
    report = evaluate_many(cases)
    print(f"{'type':20s} {'tp':>4s} {'fp':>4s} {'fn':>4s} {'prec':>6s} {'rec':>6s} {'delay':>6s}")
    for m in report.per_type:
        f = lambda v: "  -   " if v is None else f"{v:6.3f}"  # noqa: E731
        print(f"{m.type:20s} {m.tp:4d} {m.fp:4d} {m.fn:4d} {f(m.precision)} {f(m.recall)} "
              f"{f(m.mean_delay_s)}")  # fmt: skip
    print(f"accident/breakdown alarms in jam/normal: {len(false_alarms)}")
    for f in false_alarms:
        print("  ", f)
    print(f"detector time {t_total:.2f} s for {rows:,} detections ({len(cases)} scenarios)")


if __name__ == "__main__":
    main()
