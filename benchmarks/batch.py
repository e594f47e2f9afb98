"""Batch throughput: recording-hours per wall-clock hour, 1 and 2 workers, local pool and Dask.

Writes ``--recordings`` ROS1 bags of ``--minutes`` each (25 Hz, 40 objects per message, the
traffic of ``_traffic.py``) with a lane map beside them, then runs the whole batch (read bag →
detect → per-recording events → merged Parquet dataset → summary) into a fresh output folder
with 1 and 2 local worker processes and on a ``dask.distributed.LocalCluster`` with 1 and 2
workers (loopback only). Prints throughput, the 2-vs-1 scaling ratio, a resume run (everything
skipped), and an extrapolation to the paper's field run (12,290 fifteen-minute recordings).
The machine's core count and load bound the scaling: the figures are for this machine.

Run: .venv/bin/python benchmarks/batch.py [--recordings 8] [--minutes 5]
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _traffic import traffic

from roadwatch.io.bags import write_bag
from roadwatch.io.lanes import write_lanes
from roadwatch.road.lanes import straight_road
from roadwatch.runners.batch import run_batch

PAPER_RECORDINGS = 12_290
PAPER_RECORDING_H = 0.25
PAPER_GPU_S_PER_RECORDING = 234.25  # rule-based analysis of one 15-minute bag (RTX 3090 machine)


def _run(label: str, inputs: Path, out: Path, **kw: object) -> float:
    shutil.rmtree(out, ignore_errors=True)
    t0 = time.perf_counter()
    s = run_batch([inputs], out, **kw)
    wall = time.perf_counter() - t0
    assert s.failed == 0, s.failures
    rate = s.hours * 3600 / wall
    print(
        f"{label:24s} {wall:8.2f} s  {rate:10,.0f} rec-h/h  "
        f"({s.recordings} recordings, {s.hours:.2f} h, {s.events} events)"
    )
    return rate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--recordings", type=int, default=8)
    ap.add_argument("--minutes", type=float, default=5.0)
    ap.add_argument("--no-dask", action="store_true")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="rw-bench-batch-"))
    try:
        inputs = tmp / "in"
        for i in range(args.recordings):
            rec = traffic(args.minutes, 25.0, 40, t0=1.7e9 + i * 900.0)
            write_bag(rec, inputs / f"seg{i:03d}.bag")
        write_lanes(straight_road(), inputs / "lanes.geojson")
        print(
            f"{args.recordings} bags of {args.minutes:g} min (25 Hz, 40 objects/message); "
            f"{os.cpu_count()} CPU cores visible"
        )
        rates: dict[str, float] = {}
        rates["local 1"] = _run("local, 1 worker", inputs, tmp / "o", workers=1)
        rates["local 2"] = _run("local, 2 workers", inputs, tmp / "o", workers=2)
        t0 = time.perf_counter()
        run_batch([inputs], tmp / "o", workers=2)
        print(f"{'resume (all done)':24s} {time.perf_counter() - t0:8.2f} s")
        if not args.no_dask:
            import dask
            from dask.distributed import LocalCluster

            from roadwatch.runners.batch import DASK_CONFIG

            for n in (1, 2):
                with (
                    dask.config.set(DASK_CONFIG),
                    LocalCluster(
                        n_workers=n,
                        threads_per_worker=1,
                        processes=True,
                        host="127.0.0.1",
                        dashboard_address=None,
                    ) as cluster,
                ):
                    rates[f"dask {n}"] = _run(
                        f"dask LocalCluster, {n}",
                        inputs,
                        tmp / "o",
                        scheduler=cluster.scheduler_address,
                    )
        print(f"scaling 2 vs 1 worker: local {rates['local 2'] / rates['local 1']:.2f}x", end="")
        if "dask 1" in rates:
            print(f", dask {rates['dask 2'] / rates['dask 1']:.2f}x", end="")
        print()
        hours = PAPER_RECORDINGS * PAPER_RECORDING_H
        print(f"paper field run: {PAPER_RECORDINGS:,} x 15 min = {hours:,.1f} recording-hours")
        for key, rate in rates.items():
            print(f"  at the {key} rate: {hours / rate:8.2f} wall-clock hours")
        per_worker = rates["local 1"]
        print(
            f"  16 workers at the 1-worker rate, perfect scaling: {hours / (16 * per_worker):.2f} h; "
            f"paper's rule-based analysis (one process): "
            f"{PAPER_RECORDINGS * PAPER_GPU_S_PER_RECORDING / 3600:,.0f} h"
        )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
