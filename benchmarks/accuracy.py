"""Accuracy suite: simulated scenarios across kinds, seeds, noise levels and 10/25 Hz, scored
against their ground truth and printed beside the paper's reported results.

Run: ``.venv/bin/python benchmarks/accuracy.py [--spec quick|default] [--preset NAME]...
[--cache DIR | --no-cache] [--workers N] [--json OUT] [--quiet] [--check-live]`` (needs ``roadwatch[sim]`` for
scenarios not yet in the cache). Without ``--preset`` both the ``default`` and the ``paper``
presets run. Scenarios are cached (default ``~/.cache/roadwatch/suite``), so a rerun only runs
the detector. The same as ``roadwatch suite`` (this script calls the same code).

Prints: the headline accident table (roadwatch presets and the paper's rows), the detector's
accuracy targets at moderate noise, a per-type table per preset, accident P/R/F1 per noise level,
per rate and per kind, accident/breakdown alarms in ``jam``/``normal`` scenarios, and the wall
time.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rich.console import Console

from roadwatch.cli.suite import (
    EXIT_INTERRUPTED,
    EXIT_LIVE_MISMATCH,
    INTERRUPTED,
    live_mismatches,
    run_and_report,
)
from roadwatch.errors import InputError
from roadwatch.evaluate.suite import SPECS

#: Characters per line of the printed tables (wide enough for two presets side by side).
WIDTH = 160


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--spec", default="quick", choices=sorted(SPECS))
    ap.add_argument(
        "--preset",
        action="append",
        help="preset name or TOML path; repeat for several (default: default and paper)",
    )
    ap.add_argument("--cache", type=Path, default=None, help="scenario cache folder")
    ap.add_argument("--no-cache", action="store_true", help="simulate in memory, store nothing")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", type=Path, default=None, help="also write the report as JSON")
    ap.add_argument("--quiet", action="store_true", help="no per-scenario progress lines")
    for flag, help_ in (
        ("--kinds", "replace the spec's kinds (a,b,...)"),
        ("--seeds", "replace the seeds (tuning: 2..7, not the held-out 11..13)"),
        ("--noises", "replace the noise levels"),
        ("--rates", "replace the frame rates, Hz"),
        ("--duration", "replace the recording length, s"),
        ("--roads", "replace the road variants (straight, curved)"),
    ):
        ap.add_argument(flag, default=None, help=help_)
    ap.add_argument(
        "--check-live",
        action="store_true",
        help="also run the stream driver on every scenario; exit 1 where live != batch",
    )
    args = ap.parse_args(argv)
    grid = {
        "kinds": args.kinds,
        "seeds": args.seeds,
        "noises": args.noises,
        "rates_hz": args.rates,
        "duration_s": args.duration,
        "roads": args.roads,
    }
    try:
        run = run_and_report(
            args.spec,
            args.preset,
            args.cache,
            args.no_cache,
            args.workers,
            args.json,
            args.quiet,
            Console(width=WIDTH),
            grid,
            args.check_live,
        )
    except InputError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(INTERRUPTED, file=sys.stderr)
        return EXIT_INTERRUPTED
    return EXIT_LIVE_MISMATCH if live_mismatches(run) else 0


if __name__ == "__main__":
    sys.exit(main())
