"""``roadwatch batch`` end to end with the real detector: outputs, resume, failures, bad usage."""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from roadwatch.io.bags import write_bag
from roadwatch.io.lanes import write_lanes
from roadwatch.io.table import write_table
from roadwatch.recording import Recording
from roadwatch.road.lanes import straight_road

LANE_2_Y = 9.125  # centre of lane "2" of straight_road(); lane "3" is at 12.875 m


def _scene(seconds: int, t0: float) -> Recording:
    """A car standing in lane 2 at x = 500 m and one passing in lane 3 at 100 km/h, 10 Hz."""
    ts, tid, x, y = [], [], [], []
    for k in range(seconds * 10 + 1):
        t = k / 10
        ts += [t0 + t, t0 + t]
        tid += ["mover", "stander"]
        x += [10 + 100 / 3.6 * t, 500.0]
        y += [12.875, LANE_2_Y]
    return Recording.from_columns(np.array(ts), np.array(tid), np.array(x), np.array(y))


@pytest.fixture
def scenes(tmp_path: Path) -> Path:
    d = tmp_path / "in"
    write_table(_scene(20, 0.0), d / "s1" / "tracks.csv")
    write_bag(_scene(30, 100.0), d / "s2" / "objects.bag")
    write_bag(_scene(10, 200.0), d / "s3" / "objects_ros2", format="ros2-mcap")
    for s in ("s1", "s2", "s3"):
        write_lanes(straight_road(), d / s / "lanes.geojson")
    return d


def test_batch_end_to_end_and_resume(cli, scenes: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    res = cli("batch", scenes, "--out", out, "--workers", "2")
    assert res.exit_code == 0, res.output
    summary = json.loads((out / "summary.json").read_text())
    # by hand: 3 recordings of 20 + 30 + 10 s, 2 vehicles each, one standing vehicle each
    assert summary["recordings"] == 3 and summary["processed"] == 3 and summary["failed"] == 0
    assert summary["hours"] == pytest.approx(60 / 3600)
    assert summary["unique_vehicles"] == 6
    assert summary["events_by_type"] == {"standing_vehicle": 3}
    assert "batch summary" in res.stdout and "standing_vehicle 3" in res.stdout
    per = sorted((out / "recordings").glob("*/events.jsonl"))
    assert len(per) == 3
    for p in per:
        (line,) = p.read_text().splitlines()
        ev = json.loads(line)
        assert ev["type"] == "standing_vehicle" and ev["track_ids"] == ["stander"]
        assert ev["x"] == pytest.approx(500.0) and ev["y"] == pytest.approx(LANE_2_Y)
    stamps = {p: p.stat().st_mtime_ns for p in out.rglob("done.json")}
    again = cli("batch", scenes, "--out", out)
    assert again.exit_code == 0, again.output
    assert "3 already done" in again.stderr
    assert {p: p.stat().st_mtime_ns for p in out.rglob("done.json")} == stamps
    assert json.loads((out / "summary.json").read_text())["skipped"] == 3


def test_one_corrupt_bag_is_reported_and_the_rest_go_on(cli, scenes: Path, tmp_path: Path) -> None:
    bag = scenes / "s2" / "objects.bag"
    bag.write_bytes(bag.read_bytes()[:200])
    out = tmp_path / "out"
    res = cli("batch", scenes, "--out", out, "--workers", "1")
    assert res.exit_code == 1
    failed = [line for line in res.stderr.splitlines() if line.startswith("failed:")]
    assert len(failed) == 1 and str(bag) in failed[0] and "ROS1 bag" in failed[0]
    assert "Traceback" not in res.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["failed"] == 1 and summary["processed"] == 2
    assert summary["failures"][0]["input"] == str(bag)
    assert summary["events_by_type"] == {"standing_vehicle": 2}


def test_missing_lane_map_fails_that_recording(cli, tmp_path: Path) -> None:
    write_table(_scene(5, 0.0), tmp_path / "in" / "t.csv")
    res = cli("batch", tmp_path / "in", "--out", tmp_path / "out")
    assert res.exit_code == 1
    assert "no lane map" in res.stderr
    lanes = tmp_path / "lanes.geojson"
    write_lanes(straight_road(), lanes)
    ok = cli("batch", tmp_path / "in", "--out", tmp_path / "out", "--lanes", lanes)
    assert ok.exit_code == 0, ok.output


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["{tmp}/nothing"], "no such file or folder"),
        (["{tmp}/*.zip"], "pattern matches nothing"),
        (["{tmp}/in", "--config", "{tmp}/missing.toml"], "no such config file"),
        (["{tmp}/in", "--lanes", "{tmp}/missing.geojson"], "no such lane map"),
        (["{tmp}/empty"], "no recordings found"),
    ],
)
def test_bad_usage_exits_2_with_one_line(
    cli, tmp_path: Path, args: list[str], fragment: str
) -> None:
    write_table(_scene(5, 0.0), tmp_path / "in" / "t.csv")
    (tmp_path / "empty").mkdir()
    res = cli("batch", *[a.format(tmp=tmp_path) for a in args], "--out", tmp_path / "out")
    assert res.exit_code == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0], res.stderr
    assert not (tmp_path / "out" / "summary.json").exists()


@pytest.mark.parametrize("signame", ["SIGINT", "SIGTERM"])
def test_ctrl_c_or_sigterm_stops_the_pool_and_the_rerun_resumes(
    cli, tmp_path: Path, signame: str
) -> None:
    """Ctrl-C, or SIGTERM (a service manager's stop), ends the run with its workers: exit 130,
    no worker process left, the finished recordings kept, the rerun resumes."""
    import signal
    import subprocess
    import sys
    import time

    import psutil

    n = 40
    for i in range(n):
        write_table(_scene(10, 100.0 * i), tmp_path / "in" / f"r{i:02d}.csv")
    write_lanes(straight_road(), tmp_path / "in" / "lanes.geojson")
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "roadwatch",
            "batch",
            str(tmp_path / "in"),
            "--out",
            str(out),
            "-j",
            "2",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.monotonic() + 120
    while not list(out.glob("recordings/*/done.json")) and time.monotonic() < deadline:
        time.sleep(0.01)
    workers = psutil.Process(proc.pid).children(recursive=True)
    assert workers  # the pool is running
    proc.send_signal(getattr(signal, signame))
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    _, alive = psutil.wait_procs(workers, timeout=30)
    assert not alive, [p.cmdline() for p in alive]
    assert "interrupted" in err and "Traceback" not in err
    assert not [p for p in out.rglob("*") if p.name.startswith(".")]
    done = len(list(out.glob("recordings/*/done.json")))
    assert 1 <= done < n
    res = cli("batch", tmp_path / "in", "--out", out, "-j", "2")
    assert res.exit_code == 0, res.output
    summary = json.loads((out / "summary.json").read_text())
    assert (summary["skipped"], summary["processed"]) == (done, n - done)
    assert summary["events_by_type"] == {"standing_vehicle": n}


def test_batch_json_summary(cli, scenes: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    res = cli("batch", scenes, "--out", out, "--workers", "1", "--json")
    assert res.exit_code == 0, res.output
    printed = json.loads(res.stdout)
    assert printed == json.loads((out / "summary.json").read_text())
    assert printed["events_by_type"] == {"standing_vehicle": 3} and printed["recordings"] == 3


def test_a_bag_cut_short_is_salvaged_or_with_strict_failed(
    cli, scenes: Path, tmp_path: Path
) -> None:
    bag = scenes / "s2" / "objects.bag"
    bag.write_bytes(bag.read_bytes()[:-60])  # the index lost, every chunk complete
    out = tmp_path / "out"
    res = cli("batch", scenes, "--out", out, "--workers", "1")
    assert res.exit_code == 0, res.output
    assert "salvaged" in res.stdout  # the table's row
    lines = [ln for ln in res.stderr.splitlines() if ln.startswith("salvaged:")]
    assert len(lines) == 1 and str(bag) in lines[0] and "301 messages" in lines[0]  # 30 s, 10 Hz
    summary = json.loads((out / "summary.json").read_text())
    assert summary["events_by_type"] == {"standing_vehicle": 3}
    assert [s["input"] for s in summary["salvaged"]] == [str(bag)]
    res = cli("batch", scenes, "--out", tmp_path / "strict", "--workers", "1", "--strict")
    assert res.exit_code == 1
    summary = json.loads((tmp_path / "strict" / "summary.json").read_text())
    assert summary["failed"] == 1 and summary["failures"][0]["input"] == str(bag)


def test_stats_per_recording_merged_by_recording_and_day(cli, tmp_path):
    """``--stats``: each recording's traffic and conflict tables, merged with its name and the
    UTC day (a Unix-clock copy of the example lands on 2023-11-14; the relative one on none)."""
    import csv

    import pyarrow.parquet as pq

    from roadwatch.io.table import read_table, write_table
    from roadwatch.service.replay import DEMO_DIR

    src = tmp_path / "in"
    rel, unix = src / "rel", src / "unix"
    shutil.copytree(DEMO_DIR, rel)
    shutil.copytree(DEMO_DIR, unix)
    rec = read_table(DEMO_DIR / "tracks.parquet")
    shifted = dataclasses.replace(rec, timestamp=rec.timestamp + 1_700_000_000.0)
    write_table(shifted, unix / "tracks.parquet")
    out = tmp_path / "out"
    res = cli("batch", src, "--out", out, "--stats", "--stats-interval", "60", "-j", "1")
    assert res.exit_code == 0, res.output
    per = {}
    for folder in (out / "recordings").iterdir():
        with (folder / "traffic.csv").open() as f:
            per[folder.name] = list(csv.DictReader(f))
        assert (folder / "conflicts.csv").is_file()
    merged = pq.read_table(out / "traffic.parquet").to_pylist()
    assert len(merged) == sum(map(len, per.values())) > 0
    days = {r["recording"]: r["day"] for r in merged}
    assert {days[k] for k in per if k.startswith("unix")} == {"2023-11-14"}
    assert {days[k] for k in per if k.startswith("rel")} == {None}
    assert {r["interval_s"] for r in merged} == {60.0}
    conflicts = pq.read_table(out / "conflicts.parquet").to_pylist()
    by_rec = {k: sum(r["recording"] == k for r in conflicts) for k in per}
    assert len(set(by_rec.values())) == 1  # the same traffic on both clocks: the same conflicts
    # resumed: nothing is processed again, the merged tables are rebuilt the same
    res = cli("batch", src, "--out", out, "--stats", "--stats-interval", "60", "-j", "1")
    assert res.exit_code == 0 and pq.read_table(out / "traffic.parquet").to_pylist() == merged


def test_bad_stats_interval_exits_2(cli, tmp_path):
    from roadwatch.service.replay import DEMO_DIR

    res = cli("batch", DEMO_DIR, "--out", tmp_path / "o", "--stats", "--stats-interval", "-1")
    assert res.exit_code == 2 and "--stats-interval" in res.stderr
