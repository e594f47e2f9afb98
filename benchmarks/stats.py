"""``roadwatch stats`` against ``roadwatch detect`` on the same recording, whole process, side
by side (issue 23 target: stats and conflicts in <= 1.5x the time of detect).

The recording is synthetic free-flowing traffic (``roadwatch.pipeline.synthetic.free_flow``,
0.15 m position noise, no given velocities) of ``--minutes`` at ``--hz`` with ``--vehicles`` on
``straight_road()``, written once to a temporary scenario folder; each command runs
``--repeat`` times in a fresh process and the fastest wall and CPU (user + sys of the child)
are kept.

    .venv/bin/python benchmarks/stats.py                     # 15 min at 25 Hz, 40 vehicles
    .venv/bin/python benchmarks/stats.py --minutes 5 --repeat 1
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from roadwatch.io.lanes import write_lanes
from roadwatch.io.table import write_table
from roadwatch.pipeline.synthetic import free_flow
from roadwatch.road.lanes import straight_road

TARGET_RATIO = 1.5


def timed(cmd: list[str]) -> tuple[float, float]:
    """Wall and CPU seconds of one child process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=15.0)
    ap.add_argument("--hz", type=float, default=25.0)
    ap.add_argument("--vehicles", type=int, default=40)
    ap.add_argument("--repeat", type=int, default=2)
    a = ap.parse_args()
    exe = str(Path(sys.executable).with_name("roadwatch"))
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "scene"
        folder.mkdir()
        rec = free_flow(a.minutes * 60, a.hz, a.vehicles, noise_m=0.15, seed=1)
        write_table(rec, folder / "tracks.parquet")
        write_lanes(straight_road(), folder / "lanes.geojson")
        print(f"{rec.n_rows:,} detections, {rec.n_frames:,} frames ({a.minutes:g} min at "
              f"{a.hz:g} Hz, {a.vehicles} vehicles); {os.cpu_count()} CPUs")  # fmt: skip
        runs = {
            "detect": [exe, "detect", str(folder), "--out", str(Path(tmp) / "d")],
            "stats": [exe, "stats", str(folder), "--out", str(Path(tmp) / "s")],
        }
        best: dict[str, tuple[float, float]] = {}
        for _ in range(a.repeat):
            for name, cmd in runs.items():  # interleaved: drift hits both alike
                w, c = timed(cmd)
                bw, bc = best.get(name, (float("inf"), float("inf")))
                best[name] = (min(bw, w), min(bc, c))
    for name, (w, c) in best.items():
        print(f"  {name:>6}: wall {w:6.2f} s, CPU {c:6.2f} s")
    ratio_w = best["stats"][0] / best["detect"][0]
    ratio_c = best["stats"][1] / best["detect"][1]
    print(f"stats / detect: wall {ratio_w:.2f}x, CPU {ratio_c:.2f}x (target <= {TARGET_RATIO}x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
