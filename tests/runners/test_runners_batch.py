"""The batch runner: inputs, resume after an interruption, failures, merged outputs, pool and Dask."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest

from roadwatch.errors import InputError
from roadwatch.events import Event
from roadwatch.io.bags import write_bag
from roadwatch.io.events_dataset import read_events_dataset
from roadwatch.io.inputs import read_recording
from roadwatch.io.lanes import write_lanes
from roadwatch.io.table import write_table
from roadwatch.recording import Recording
from roadwatch.road.lanes import straight_road
from roadwatch.runners import batch as br

T0 = 1_700_000_000.0  # 2023-11-14 22:13:20 UTC


def _rec(n_moving: int, n_standing: int, seconds: float, t0: float = T0) -> Recording:
    """``n_moving`` tracks driving at 30 m/s and ``n_standing`` standing ones, 10 Hz; the last
    track is a pedestrian."""
    ts, tid, x, y, classes = [], [], [], [], []
    n = n_moving + n_standing
    for k in range(round(seconds * 10) + 1):
        for j in range(n):
            ts.append(t0 + k / 10)
            classes.append("PEDESTRIAN" if j == n - 1 else "CAR")
            tid.append(f"{'m' if j < n_moving else 's'}{j}")
            x.append(30.0 * k / 10 if j < n_moving else 5.0)
            y.append(5.375 + 3.75 * j)  # centres of lanes 1, 2, 3 of straight_road()
    return Recording.from_columns(
        np.array(ts), np.array(tid), np.array(x), np.array(y), classes=np.array(classes)
    )


@dataclass(frozen=True)
class Rules:
    """A stand-in detector (picklable): one ``speeding`` event per track that moves more than
    1 m, one ``standing_vehicle`` per other track. Records each call as a file in ``calls``;
    ``interrupt_on`` raises KeyboardInterrupt for that input (a Ctrl-C in the middle)."""

    calls: str
    interrupt_on: str | None = None

    def __call__(self, path, lanes, config, options) -> br.RecordingResult:
        name = Path(path).name
        Path(self.calls, f"{name}.{os.getpid()}.{len(os.listdir(self.calls))}").touch()
        if self.interrupt_on == name:
            raise KeyboardInterrupt
        rec = read_recording(path, **options)
        events = []
        for i in range(rec.n_tracks):
            s = rec.track_slice(i)
            moved = float(np.ptp(rec.x[s])) > 1.0
            events.append(
                Event(
                    type="speeding" if moved else "standing_vehicle",
                    track_ids=(str(rec.track_names[i]),),
                    start_time=float(rec.timestamp[s][0]),
                    end_time=float(rec.timestamp[s][-1]),
                    x=float(rec.x[s][0]),
                    y=float(rec.y[s][0]),
                    detected_time=float(rec.timestamp[s][0]),
                )
            )
        return br.RecordingResult.of(rec, events)


def _calls(folder: Path) -> list[str]:
    return sorted(p.name.split(".")[0] + "." + p.name.split(".")[1] for p in folder.iterdir())


@pytest.fixture
def inputs(tmp_path: Path) -> Path:
    """Four recordings in three formats: 2+1 / 1+1 / 3+0 / 1+2 tracks, 60 / 30 / 90 / 120 s."""
    d = tmp_path / "in"
    d.mkdir()
    write_table(_rec(2, 1, 60), d / "a.csv")
    write_table(_rec(1, 1, 30), d / "b.parquet")
    write_bag(_rec(3, 0, 90), d / "c.bag")
    write_bag(_rec(1, 2, 120), d / "d.mcap", format="mcap")
    write_lanes(straight_road(), d / "lanes.geojson")  # picked up beside each recording
    return d


def test_collect_inputs(tmp_path: Path, inputs: Path) -> None:
    ros2 = write_bag(_rec(1, 0, 1), inputs / "sub" / "e_ros2", format="ros2-sqlite3")
    labels = inputs / "sub" / "frames"
    labels.mkdir()
    for k in range(2):
        (labels / f"{k}.json").write_text('{"openlabel": {"frames": {}}}')
    (inputs / "sub" / "one.json").write_text('{"openlabel": {}}')
    (inputs / "sub" / "meta.json").write_text('{"seed": 1}')  # not OpenLABEL: ignored
    (inputs / "sub" / "notes.txt").write_text("x")
    (inputs / ".hidden.csv").write_text("x")
    out = inputs / "out"
    (out / "recordings").mkdir(parents=True)
    write_table(_rec(1, 0, 1), out / "recordings" / "old.csv")
    want = sorted(
        p.resolve()
        for p in [
            inputs / "a.csv",
            inputs / "b.parquet",
            inputs / "c.bag",
            inputs / "d.mcap",
            ros2,
            labels,
            inputs / "sub" / "one.json",
        ]
    )
    assert br.collect_inputs([inputs], exclude=out) == want
    listing = tmp_path / "list.txt"
    listing.write_text("# recordings\nin/a.csv\n\nin/*.bag\n")
    assert br.collect_inputs([f"@{listing}", inputs / "a.csv"]) == [
        (inputs / "a.csv").resolve(),
        (inputs / "c.bag").resolve(),
    ]
    with pytest.raises(InputError, match="pattern matches nothing"):
        br.collect_inputs([str(inputs / "*.zip")])
    with pytest.raises(InputError, match="no such file"):
        br.collect_inputs([inputs / "missing.csv"])


def test_batch_merges_and_summarizes(tmp_path: Path, inputs: Path) -> None:
    calls = tmp_path / "calls"
    calls.mkdir()
    out = tmp_path / "out"
    s = br.run_batch([inputs], out, workers=1, process=Rules(str(calls)))
    # by hand: 60 + 30 + 90 + 120 s = 5 min; tracks 3 + 2 + 3 + 3 = 11, of them 4 pedestrians
    assert (s.recordings, s.processed, s.skipped, s.failed) == (4, 4, 0, 0)
    assert s.hours == pytest.approx(300 / 3600)
    assert s.tracks == 11 and s.unique_vehicles == 7
    assert s.events_by_type == {"speeding": 2 + 1 + 3 + 1, "standing_vehicle": 1 + 1 + 0 + 2}
    assert s.days == 1
    assert s.detections == 3 * 601 + 2 * 301 + 3 * 901 + 3 * 1201
    saved = json.loads((out / "summary.json").read_text())
    assert saved["events_by_type"] == s.events_by_type and saved["failures"] == []
    table = read_events_dataset(out / "events.parquet")
    assert table.num_rows == 11
    assert sorted(p.name for p in (out / "events.parquet").iterdir()) == [
        "type=speeding",
        "type=standing_vehicle",
    ]
    by_rec = table.group_by("recording").aggregate([("type", "count")]).to_pydict()
    assert sorted(by_rec["type_count"]) == [2, 3, 3, 3]
    assert set(table.column("date").to_pylist()) == {"2023-11-14"}
    for folder in (out / "recordings").iterdir():
        assert sorted(p.name for p in folder.iterdir()) == ["done.json", "events.jsonl"]


def test_interrupted_run_resumes_without_recomputing(tmp_path: Path, inputs: Path) -> None:
    calls = tmp_path / "calls"
    calls.mkdir()
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        br.run_batch([inputs], out, workers=1, process=Rules(str(calls), interrupt_on="c.bag"))
    assert _calls(calls) == ["a.csv", "b.parquet", "c.bag"]
    done = sorted(p.parent.name.split("-")[0] for p in out.rglob("done.json"))
    assert done == ["in_a", "in_b"]
    assert not [p for p in out.rglob("*") if p.name.startswith(".")]  # no half-written files
    for p in calls.iterdir():
        p.unlink()
    s = br.run_batch([inputs], out, workers=1, process=Rules(str(calls)))
    assert _calls(calls) == ["c.bag", "d.mcap"]  # a and b were not recomputed
    assert (s.processed, s.skipped, s.failed) == (2, 2, 0)
    assert s.events == 11
    for p in calls.iterdir():
        p.unlink()
    again = br.run_batch([inputs], out, workers=2, process=Rules(str(calls)))
    assert _calls(calls) == [] and again.skipped == 4 and again.events_by_type == s.events_by_type


def test_changed_input_or_config_is_recomputed(tmp_path: Path, inputs: Path) -> None:
    calls = tmp_path / "calls"
    calls.mkdir()
    out = tmp_path / "out"
    br.run_batch([inputs], out, workers=1, process=Rules(str(calls)))
    for p in calls.iterdir():
        p.unlink()
    st = (inputs / "b.parquet").stat()
    os.utime(inputs / "b.parquet", ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000_000))
    br.run_batch([inputs], out, workers=1, process=Rules(str(calls)))
    assert _calls(calls) == ["b.parquet"]
    for p in calls.iterdir():
        p.unlink()
    br.run_batch([inputs], out, workers=1, config="paper", process=Rules(str(calls)))
    assert _calls(calls) == ["a.csv", "b.parquet", "c.bag", "d.mcap"]


def test_one_corrupt_input_among_good_ones(tmp_path: Path, inputs: Path) -> None:
    data = (inputs / "c.bag").read_bytes()
    (inputs / "c.bag").write_bytes(data[: len(data) // 2])
    calls = tmp_path / "calls"
    calls.mkdir()
    out = tmp_path / "out"
    s = br.run_batch([inputs], out, workers=2, process=Rules(str(calls)))
    assert (s.processed, s.failed) == (3, 1)
    ((bad, reason),) = s.failures
    assert bad == str((inputs / "c.bag").resolve())
    assert reason.startswith(bad) and "not a readable ROS1 bag" in reason and "\n" not in reason
    assert s.events_by_type == {"speeding": 2 + 1 + 1, "standing_vehicle": 1 + 1 + 2}
    assert read_events_dataset(out / "events.parquet").num_rows == 8
    # the failed one is retried next time, the others are not
    for p in calls.iterdir():
        p.unlink()
    write_bag(_rec(3, 0, 90), inputs / "c.bag")
    s2 = br.run_batch([inputs], out, workers=1, process=Rules(str(calls)))
    assert _calls(calls) == ["c.bag"] and s2.failed == 0 and s2.events == 11


def _sorted_events(table: pa.Table) -> list[tuple]:
    cols = ["recording", "type", "track_ids", "start_time", "end_time", "x", "y"]
    return sorted(zip(*(table.column(c).to_pylist() for c in cols), strict=True), key=repr)


def test_pool_and_inline_give_the_same(tmp_path: Path, inputs: Path) -> None:
    calls = tmp_path / "calls"
    calls.mkdir()
    br.run_batch([inputs], tmp_path / "o1", workers=1, process=Rules(str(calls)))
    br.run_batch([inputs], tmp_path / "o2", workers=2, process=Rules(str(calls)))
    a = read_events_dataset(tmp_path / "o1" / "events.parquet")
    b = read_events_dataset(tmp_path / "o2" / "events.parquet")
    assert _sorted_events(a) == _sorted_events(b) and a.num_rows == 11


def test_local_and_dask_give_the_same(tmp_path: Path, inputs: Path) -> None:
    """With the real detector (lanes.geojson beside the recordings)."""
    dask = pytest.importorskip("dask")
    distributed = pytest.importorskip("dask.distributed")
    local = br.run_batch([inputs], tmp_path / "local", workers=2)
    with (
        dask.config.set(br.DASK_CONFIG),
        distributed.LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
        ) as cluster,
    ):
        remote = br.run_batch([inputs], tmp_path / "dask", scheduler=cluster.scheduler_address)
    assert (local.processed, local.failed) == (4, 0)
    assert remote.processed == 4 and remote.events_by_type == local.events_by_type
    # 4 standing vehicles (1 + 1 + 0 + 2) stand in driving lanes for 30-120 s
    assert local.events_by_type.get("standing_vehicle", 0) >= 1
    a = read_events_dataset(tmp_path / "local" / "events.parquet")
    b = read_events_dataset(tmp_path / "dask" / "events.parquet")
    assert a.num_rows == local.events + sum(
        1 for s in a.column("status").to_pylist() if s == "withdrawn"
    )
    assert _sorted_events(a) == _sorted_events(b)


def test_bad_scheduler_address_is_input_error(
    tmp_path: Path, inputs: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    pytest.importorskip("dask.distributed")
    monkeypatch.setattr(br, "DASK_CONNECT_TIMEOUT_S", 1.0)
    with pytest.raises(InputError, match="cannot connect"):
        br.run_batch(
            [inputs / "a.csv"],
            tmp_path / "o",
            scheduler="tcp://127.0.0.1:9",
            process=Rules(str(tmp_path)),
        )


def test_mcap_cut_short_is_salvaged_not_failed(tmp_path: Path, inputs: Path) -> None:
    mcap = inputs / "d.mcap"
    frames = read_recording(mcap).n_frames
    mcap.write_bytes(mcap.read_bytes()[:-100])  # the summary and footer lost
    s = br.run_batch([inputs], tmp_path / "out", workers=1)
    assert (s.processed, s.failed) == (4, 0)
    ((name, line),) = s.salvaged
    assert name == str(mcap.resolve())
    assert line.startswith(f"damaged file salvaged: {frames} messages")
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["salvaged"] == [{"input": name, "salvaged": line}]
    # a second run skips it and still lists it
    assert br.run_batch([inputs], tmp_path / "out", workers=1).salvaged == s.salvaged
