"""The detector as users run it, this tree against a pinned older commit, side by side (issue 21,
item 5).

Usage: ``.venv/bin/python benchmarks/engine.py [--base feb0d37] [--runs 3] [--minutes 15]
[--hz 25] [--vehicles 28] [--live-seconds 60]``. Checks the base commit out into a temporary
git worktree and runs, alternately for each tree as fresh processes on the same inputs:

* ``roadwatch detect`` on a synthetic recording (:func:`roadwatch.pipeline.synthetic.free_flow`,
  15 min at 25 Hz, 28 vehicles: ~630,000 detections, Parquet, straight road): median wall and CPU
  seconds and the peak resident memory (``ru_maxrss`` of that process alone, ``os.wait4``);
* ``roadwatch --help``: median wall seconds;
* the live driver at 40 vehicles (the same script in each tree): per-frame p50 / p99 wall ms.

Prints each figure for both trees and the ratio this / base, and the targets: detect <= 0.55x
the base's time, peak memory <= 400 MiB, live p99 <= 1 ms, ``--help`` <= 0.3 s. Each tree runs
once before the timed runs (numba compiles and caches its kernels there). Run it on an idle
machine: absolute times on these machines drift by 1.5x from day to day, the ratios much less.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from roadwatch.io.lanes import write_lanes
from roadwatch.io.table import write_table
from roadwatch.pipeline.synthetic import free_flow
from roadwatch.road.lanes import straight_road

ROOT = Path(__file__).resolve().parents[1]
#: Targets (issue 21).
DETECT_RATIO_TARGET = 0.55
PEAK_MIB_TARGET = 400.0
LIVE_P99_MS_TARGET = 1.0
HELP_TARGET_S = 0.3
NOISE_M = 0.15

#: The live timing, run as a script in each tree (only public names both trees have).
LIVE_SCRIPT = """
import sys, time
import numpy as np
from roadwatch.config import load_config
from roadwatch.pipeline.detect import StreamDetector, iter_frames
from roadwatch.pipeline.synthetic import free_flow
from roadwatch.road.lanes import straight_road
seconds, hz = float(sys.argv[1]), 25.0
rec = free_flow(seconds, hz, 40, noise_m=float(sys.argv[2]), seed=2)
det = StreamDetector(straight_road(), load_config())
lat = []
for t, cols in iter_frames(rec):
    ids = cols.pop("track_id")
    t0 = time.perf_counter()
    det.push(t, ids, cols.pop("x"), cols.pop("y"), **cols)
    lat.append(time.perf_counter() - t0)
lat = np.array(lat[int(2 * hz):]) * 1e3
print(np.percentile(lat, 50), np.percentile(lat, 99))
"""


def run(cmd: list[str], src: Path) -> tuple[float, float, float, str]:
    """Wall s, CPU s (user + system) and peak RSS (MiB) of one process with ``src`` first on
    its path; its stdout."""
    env = {k: v for k, v in os.environ.items() if k != "COLUMNS"}
    env["PYTHONPATH"] = str(src)
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    out = proc.stdout.read() if proc.stdout else b""
    err = proc.stderr.read() if proc.stderr else b""
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({proc.returncode}): {err.decode()[-500:]}")
    return wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024.0, out.decode()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default="feb0d37", help="the pinned older commit")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--minutes", type=float, default=15.0)
    ap.add_argument("--hz", type=float, default=25.0)
    ap.add_argument("--vehicles", type=int, default=28)
    ap.add_argument("--live-seconds", type=float, default=60.0)
    a = ap.parse_args()
    py = sys.executable
    with tempfile.TemporaryDirectory() as tmp:
        tmp_p = Path(tmp)
        base = tmp_p / "base"
        subprocess.run(
            ["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(base), a.base],
            check=True,
        )
        try:
            rec = free_flow(a.minutes * 60, a.hz, a.vehicles, noise_m=NOISE_M, seed=1)
            table = write_table(rec, tmp_p / "tracks.parquet")
            lanes = write_lanes(straight_road(), tmp_p / "lanes.geojson")
            print(f"recording: {rec.n_rows:,} detections, {a.minutes:g} min at {a.hz:g} Hz")
            trees = {"this": ROOT / "src", a.base: base / "src"}
            detect = [py, "-m", "roadwatch", "detect", str(table), "--lanes", str(lanes)]
            figures: dict[str, dict[str, list[float]]] = {k: {} for k in trees}
            for name, src in trees.items():  # warm-up: numba's kernel caches
                run([*detect, "--out", str(tmp_p / f"warm-{len(name)}")], src)
            for r in range(a.runs):
                for name, src in trees.items():
                    out = tmp_p / f"out-{r}-{len(name)}"
                    wall, cpu, peak, _ = run([*detect, "--out", str(out)], src)
                    f = figures[name]
                    f.setdefault("detect wall s", []).append(wall)
                    f.setdefault("detect CPU s", []).append(cpu)
                    f.setdefault("peak MiB", []).append(peak)
                    f.setdefault("--help s", []).append(
                        run([py, "-m", "roadwatch", "--help"], src)[0]
                    )
                    p50, p99 = map(
                        float,
                        run([py, "-c", LIVE_SCRIPT, str(a.live_seconds), str(NOISE_M)], src)[
                            3
                        ].split(),
                    )
                    f.setdefault("live p50 ms", []).append(p50)
                    f.setdefault("live p99 ms", []).append(p99)
        finally:
            subprocess.run(
                ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(base)], check=False
            )
    med = {k: {m: statistics.median(v) for m, v in f.items()} for k, f in figures.items()}
    this, old = med["this"], med[a.base]
    print(f"{'median of ' + str(a.runs):<16} {'this':>10} {a.base:>10} {'this/base':>10}")
    for m in this:
        print(f"{m:<16} {this[m]:>10.3f} {old[m]:>10.3f} {this[m] / old[m]:>10.2f}")
    ratio = this["detect wall s"] / old["detect wall s"]
    cpu_ratio = this["detect CPU s"] / old["detect CPU s"]
    print(
        f"targets: detect <= {DETECT_RATIO_TARGET}x base: wall {ratio:.2f}x, CPU {cpu_ratio:.2f}x;"
        f" peak <= {PEAK_MIB_TARGET:g} MiB: {this['peak MiB']:.0f} MiB;"
        f" live p99 <= {LIVE_P99_MS_TARGET:g} ms: {this['live p99 ms']:.3f} ms;"
        f" --help <= {HELP_TARGET_S} s: {this['--help s']:.3f} s"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
