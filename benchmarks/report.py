"""Report speed: ``roadwatch report`` work (read nothing, detect nothing: figures + HTML) on a long
recording.

Usage: ``.venv/bin/python benchmarks/report.py [--minutes 15] [--hz 25] [--vehicles 40]
[--cards 5]``. The input is synthetic free-flowing traffic
(:func:`roadwatch.pipeline.synthetic.free_flow`, 0.15 m position noise, as in
``benchmarks/detect.py``) with no incident, so ``--cards`` events are placed on tracks at mid
recording (one per track, type ``speeding``) to time the per-event cards too. Target (issue 13):
the report of a 15-minute 25 Hz recording, time-space diagram included, in <= 10 s.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from roadwatch.config import load_config
from roadwatch.events import Event
from roadwatch.pipeline.synthetic import free_flow
from roadwatch.report.data import lane_positions
from roadwatch.report.event_report import write_event_report
from roadwatch.report.timespace import time_space_diagram
from roadwatch.road.lanes import straight_road

NOISE_M = 0.15
TARGET_S = 10.0


def placed_events(rec, n: int) -> list[Event]:
    """``n`` events on the tracks seen at mid recording, at their place then."""
    mid = float(np.median(rec.frame_times))
    k = int(np.argmin(np.abs(rec.frame_times - mid)))
    rows = rec.frame_rows(k)[:n]
    t = float(rec.frame_times[k])
    return [
        Event(
            type="speeding",
            track_ids=(str(rec.track_id[r]),),
            start_time=t - 2.0,
            end_time=t,
            x=float(rec.x[r]),
            y=float(rec.y[r]),
            detected_time=t,
        )
        for r in rows
    ]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=15.0)
    ap.add_argument("--hz", type=float, default=25.0)
    ap.add_argument("--vehicles", type=int, default=40)
    ap.add_argument("--cards", type=int, default=5)
    args = ap.parse_args()
    rec = free_flow(args.minutes * 60, args.hz, args.vehicles, noise_m=NOISE_M, seed=1)
    lanes = straight_road()
    cfg = load_config()
    events = placed_events(rec, args.cards)
    time_space_diagram(rec.take(np.arange(min(rec.n_rows, 20000))), lanes, [], cfg)  # warm up
    t0 = time.perf_counter()
    pos = lane_positions(rec, lanes, cfg)
    t_pos = time.perf_counter() - t0
    t0 = time.perf_counter()
    time_space_diagram(rec, lanes, events, cfg, pos=pos)
    t_ts = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        for cards in (0, len(events)):
            t0, c0 = time.perf_counter(), time.process_time()
            written = write_event_report(
                Path(tmp) / f"r{cards}.html", rec, lanes, events[:cards], cfg
            )
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            size = written[0].stat().st_size / 1e6
            print(
                f"report, {cards} event cards: {rec.n_rows:,} detections ({args.minutes:g} min at "
                f"{args.hz:g} Hz, {args.vehicles} vehicles): wall {wall:.2f} s, CPU {cpu:.2f} s "
                f"(target {TARGET_S:g} s -> ratio {wall / TARGET_S:.2f}); HTML {size:.2f} MB, "
                f"{len(written) - 1} figure files"
            )
    print(
        f"  of which: lane positions + speeds {t_pos:.2f} s, time-space figure (no file) "
        f"{t_ts:.2f} s"
    )


if __name__ == "__main__":
    main()
