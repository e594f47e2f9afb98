"""Bag reading throughput per format, against raw rosbags deserialisation of the same file.

A 15-minute 25 Hz recording with 40 objects per message (22,500 messages, 900,000 objects) is
written once per format; then, per format:
* roadwatch ``read_bag`` (chunked, vectorised decoding into a Recording): messages/s, objects/s;
* raw rosbags: the same messages read and deserialised one by one into Python objects (no
  extraction into columns at all), messages/s;
* read + analysed: ``read_bag`` + ``detect`` on the lane map (target ≤ 6 s).

Run: .venv/bin/python benchmarks/bags.py [--minutes 15] [--formats ros1,mcap]
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _traffic import traffic

from roadwatch.io import rosmsg
from roadwatch.io.bags import BAG_FORMATS, read_bag, write_bag
from roadwatch.road.lanes import straight_road

TARGET_S = 6.0
SUFFIX = {"ros1": ".bag", "ros2-sqlite3": "", "ros2-mcap": "", "mcap": ".mcap"}


def raw_rosbags(path: Path, fmt: str) -> tuple[float, int]:
    """Seconds and messages for reading and deserialising every message with rosbags."""
    from rosbags.rosbag1 import Reader as Reader1
    from rosbags.rosbag2 import Reader as Reader2

    store = rosmsg.typestore(1 if fmt == "ros1" else 2)
    t0 = time.perf_counter()
    n = 0
    reader = Reader1(path) if fmt == "ros1" else Reader2(path)
    with reader:
        for conn, _, raw in reader.messages():
            if fmt == "ros1":
                store.deserialize_ros1(raw, conn.msgtype)
            else:
                store.deserialize_cdr(raw, conn.msgtype)
            n += 1
    return time.perf_counter() - t0, n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=15.0)
    ap.add_argument("--objects", type=int, default=40)
    ap.add_argument("--formats", default=",".join(BAG_FORMATS))
    args = ap.parse_args()
    from roadwatch.pipeline.detect import detect

    rec = traffic(args.minutes, 25.0, args.objects)
    lanes = straight_road()
    print(
        f"recording: {args.minutes:g} min at 25 Hz, {args.objects} objects/message, "
        f"{rec.n_frames:,} messages, {rec.n_rows:,} objects"
    )
    tmp = Path(tempfile.mkdtemp(prefix="rw-bench-bags-"))
    try:
        print(
            f"{'format':13s} {'write s':>8s} {'read s':>7s} {'msg/s':>9s} {'obj/s':>11s} "
            f"{'rosbags s':>9s} {'rb msg/s':>9s} {'speed-up':>8s} {'detect s':>8s} "
            f"{'read+det s':>10s} {'target':>6s}"
        )
        for fmt in args.formats.split(","):
            path = tmp / f"bench_{fmt}{SUFFIX[fmt]}"
            t0 = time.perf_counter()
            write_bag(rec, path, format=fmt)
            t_write = time.perf_counter() - t0
            t0 = time.perf_counter()
            back = read_bag(path)
            t_read = time.perf_counter() - t0
            assert back.n_rows == rec.n_rows
            t_raw, n_raw = raw_rosbags(path, fmt)
            t0 = time.perf_counter()
            events = detect(back, lanes, "default")
            t_det = time.perf_counter() - t0
            total = t_read + t_det
            print(
                f"{fmt:13s} {t_write:8.2f} {t_read:7.2f} {rec.n_frames / t_read:9,.0f} "
                f"{rec.n_rows / t_read:11,.0f} {t_raw:9.2f} {n_raw / t_raw:9,.0f} "
                f"{t_raw / t_read:7.1f}x {t_det:8.2f} {total:10.2f} "
                f"{'ok' if total <= TARGET_S else 'MISS':>6s}   ({len(events)} events)"
            )
            shutil.rmtree(path, ignore_errors=True) if path.is_dir() else path.unlink()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"target: read + analyse a 15-minute bag in <= {TARGET_S:g} s (paper: 234.25 s)")


if __name__ == "__main__":
    main()
