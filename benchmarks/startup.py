"""Start-up time of the command line, as whole processes (issue 14, item 4).

Usage: ``.venv/bin/python benchmarks/startup.py [--runs 5] [--minutes 15] [--hz 25]
[--vehicles 28]``. Times ``roadwatch --help``, ``import roadwatch.cli.main`` and ``roadwatch
detect`` on a synthetic recording (:func:`roadwatch.pipeline.synthetic.free_flow`, 15 min at
25 Hz, 28 vehicles: 630,000 detections, written as Parquet with a straight-road lane map), each
as a fresh process, and the detection alone in this process for comparison. Prints the median
of ``--runs`` wall times and of the child's CPU time (user + system; less disturbed by other
load on the machine), and their ratios to the targets: ``--help`` <= 0.3 s, ``detect`` <= 1.6 s.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from roadwatch.config import load_config
from roadwatch.io.lanes import read_lanes, write_lanes
from roadwatch.io.table import read_table, write_table
from roadwatch.pipeline.detect import detect
from roadwatch.pipeline.synthetic import free_flow
from roadwatch.road.lanes import straight_road

#: Targets, s (issue 14).
HELP_TARGET_S = 0.3
DETECT_TARGET_S = 1.6
NOISE_M = 0.15
#: Rows of the slice that loads numba's kernels before the in-process timing.
WARM_ROWS = 20_000
BIN = Path(sys.executable).with_name("roadwatch")


def timed(cmd: list[str], runs: int) -> tuple[float, float]:
    """Median wall and median CPU (user + system) seconds of ``runs`` fresh processes."""
    walls, cpus = [], []
    env = {k: v for k, v in os.environ.items() if k != "COLUMNS"}
    for _ in range(runs):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env=env)
        walls.append(time.perf_counter() - t0)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    return statistics.median(walls), statistics.median(cpus)


def report(name: str, wall: float, cpu: float, target: float | None) -> None:
    line = f"{name}: wall {wall:.3f} s, CPU {cpu:.3f} s"
    if target is not None:
        line += f"; target {target:g} s -> ratio wall {wall / target:.2f}, CPU {cpu / target:.2f}"
    print(line)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--minutes", type=float, default=15.0)
    ap.add_argument("--hz", type=float, default=25.0)
    ap.add_argument("--vehicles", type=int, default=28)
    args = ap.parse_args()

    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; {args.runs} runs each")
    report("roadwatch --help", *timed([str(BIN), "--help"], args.runs), HELP_TARGET_S)
    imp = [sys.executable, "-c", "import roadwatch.cli.main"]
    report("import roadwatch.cli.main", *timed(imp, args.runs), None)
    report(
        "python -c pass (interpreter alone)",
        *timed([sys.executable, "-c", "pass"], args.runs),
        None,
    )

    with tempfile.TemporaryDirectory() as tmp:
        rec_path, lanes_path = Path(tmp) / "rec.parquet", Path(tmp) / "lanes.geojson"
        rec = free_flow(args.minutes * 60, args.hz, args.vehicles, noise_m=NOISE_M, seed=1)
        write_table(rec, rec_path)
        write_lanes(straight_road(), lanes_path)
        cmd = [str(BIN), "detect", str(rec_path), "--lanes", str(lanes_path), "--out", tmp]
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)  # numba's cache, page cache
        wall, cpu = timed(cmd, args.runs)
        print(f"recording: {rec.n_rows:,} detections, {rec.n_frames:,} frames")
        report("roadwatch detect (whole process)", wall, cpu, DETECT_TARGET_S)
        lanes, cfg = read_lanes(lanes_path), load_config("default")
        # numba's cached kernels loaded on a slice, then a fresh recording as the command has it
        detect(read_table(rec_path).take(np.arange(WARM_ROWS)), lanes, cfg)
        t0, c0 = time.perf_counter(), time.process_time()
        got = read_table(rec_path)
        t1, c1 = time.perf_counter(), time.process_time()
        detect(got, lanes, cfg)
        t2, c2 = time.perf_counter(), time.process_time()
        report("reading the table (in process)", t1 - t0, c1 - c0, None)
        report("detection alone (in process, kernels loaded)", t2 - t1, c2 - c1, None)
        print(
            f"start-up beyond reading and detection: wall {wall - (t2 - t0):.2f} s, "
            f"CPU {cpu - (c2 - c0):.2f} s"
        )


if __name__ == "__main__":
    main()
