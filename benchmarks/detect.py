"""Detector speed: batch throughput, live per-frame latency, memory over a long stream.

Usage: ``.venv/bin/python benchmarks/detect.py [--minutes 15] [--hz 25] [--vehicles 40]
[--stream-seconds 120] [--memory-minutes 60]``. Inputs are synthetic free-flowing traffic
(:func:`roadwatch.pipeline.synthetic.free_flow`) with 0.15 m position noise and no given
velocities (the estimator runs on every row). Targets (issue 4): batch 15 min at 25 Hz with ~40
vehicles (900k detections) <= 2.5 s; live p50 <= 0.3 ms and p99 <= 1 ms at 40 vehicles, p99 <=
3 ms at 200; memory bounded over a 1-hour stream.
"""

from __future__ import annotations

import argparse
import gc
import time
import tracemalloc

import numpy as np

from roadwatch.config import load_config
from roadwatch.pipeline.detect import StreamDetector, detect, iter_frames
from roadwatch.pipeline.synthetic import free_flow
from roadwatch.road.lanes import straight_road

NOISE_M = 0.15


def bench_batch(minutes: float, hz: float, vehicles: int) -> None:
    rec = free_flow(minutes * 60, hz, vehicles, noise_m=NOISE_M, seed=1)
    lanes = straight_road()
    cfg = load_config()
    detect(rec.take(np.arange(min(rec.n_rows, 20000))), lanes, cfg)  # warm up
    best = best_cpu = np.inf
    for _ in range(2):
        gc.collect()
        t0, c0 = time.perf_counter(), time.process_time()
        ev = detect(rec, lanes, cfg)
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.process_time() - c0)
    print(
        f"batch: {rec.n_rows:,} detections, {rec.n_frames:,} frames ({minutes:g} min at "
        f"{hz:g} Hz, {vehicles} vehicles): wall {best:.2f} s, CPU {best_cpu:.2f} s "
        f"({rec.n_rows / best_cpu / 1e6:.2f} M detections per CPU s; target 2.5 s -> ratio "
        f"wall {best / 2.5:.2f}, CPU {best_cpu / 2.5:.2f}); {len(ev)} events"
    )


def bench_stream(seconds: float, hz: float, vehicles: int) -> None:
    rec = free_flow(seconds, hz, vehicles, noise_m=NOISE_M, seed=2, length_m=1000 * vehicles / 40)
    lanes = straight_road(length=1000 * vehicles / 40)
    det = StreamDetector(lanes, load_config())
    lat = []
    cpu = []
    for t, cols in iter_frames(rec):
        ids = cols.pop("track_id")
        t0, c0 = time.perf_counter(), time.thread_time()
        det.push(t, ids, cols.pop("x"), cols.pop("y"), **cols)
        lat.append(time.perf_counter() - t0)
        cpu.append(time.thread_time() - c0)
    det.finish()
    skip = int(hz * 2)  # the first 2 s warm up
    lat = np.array(lat[skip:]) * 1e3
    cpu = np.array(cpu[skip:]) * 1e3
    print(
        f"stream: {vehicles} vehicles/frame, {len(lat):,} frames: wall p50 "
        f"{np.percentile(lat, 50):.3f} ms, p99 {np.percentile(lat, 99):.3f} ms; CPU p50 "
        f"{np.percentile(cpu, 50):.3f} ms, p99 {np.percentile(cpu, 99):.3f} ms"
    )


def bench_memory(minutes: float, hz: float, vehicles: int) -> None:
    """Feed a long stream in chunks (new track ids every lap) and watch traced memory."""
    lanes = straight_road()
    det = StreamDetector(lanes, load_config())
    tracemalloc.start()
    chunk_s = 120.0
    n_chunks = max(1, int(minutes * 60 / chunk_s))
    marks = []
    for c in range(n_chunks):
        rec = free_flow(chunk_s, hz, vehicles, noise_m=NOISE_M, seed=3, t0=c * chunk_s)
        # new ids per chunk, as if new vehicles kept arriving
        for t, cols in iter_frames(rec):
            ids = np.char.add(f"c{c}_", cols.pop("track_id").astype(str))
            det.push(t, ids, cols.pop("x"), cols.pop("y"), **cols)
        del rec
        gc.collect()
        cur, _ = tracemalloc.get_traced_memory()
        marks.append(cur / 2**20)
        print(f"  memory after {(c + 1) * chunk_s / 60:5.1f} min: {marks[-1]:6.2f} MiB, "
              f"{det.n_live_tracks} live tracks")  # fmt: skip
    tracemalloc.stop()
    det.finish()
    half = marks[len(marks) // 2 :]
    print(f"memory: {minutes:g} min stream at {hz:g} Hz: traced {min(half):.2f}..{max(half):.2f} "
          f"MiB over the second half (bounded if flat)")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes", type=float, default=15.0)
    ap.add_argument("--hz", type=float, default=25.0)
    ap.add_argument("--vehicles", type=int, default=40)
    ap.add_argument("--stream-seconds", type=float, default=120.0)
    ap.add_argument("--memory-minutes", type=float, default=60.0)
    ap.add_argument("--memory-hz", type=float, default=10.0)
    ap.add_argument("--skip", default="", help="comma-separated: batch,stream,memory")
    args = ap.parse_args()
    skip = set(args.skip.split(","))
    if "batch" not in skip:
        bench_batch(args.minutes, args.hz, args.vehicles)
    if "stream" not in skip:
        bench_stream(args.stream_seconds, args.hz, args.vehicles)
        bench_stream(args.stream_seconds / 4, args.hz, 200)
    if "memory" not in skip:
        bench_memory(args.memory_minutes, args.memory_hz, args.vehicles)


if __name__ == "__main__":
    main()
