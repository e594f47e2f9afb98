"""``roadwatch demo``: finds the bundled example's accident and breakdown, writes events.jsonl,
prints the evaluation against the example's truth; also from a zipped package."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import pytest

from roadwatch.cli import demo as demo_module
from roadwatch.io.events import read_events

EXAMPLE = Path(__file__).resolve().parents[2] / "src" / "roadwatch" / "examples" / "demo"
#: s: the breakdown rule of the default preset waits this long after the vehicle stopped.
BREAKDOWN_MIN_S = 30.0


def truth_of(type_: str) -> dict:
    """The example's true event of ``type_``, read straight from truth.jsonl."""
    rows = [json.loads(line) for line in (EXAMPLE / "truth.jsonl").read_text().splitlines()]
    (row,) = [r for r in rows if r["type"] == type_]
    return row


def found(events, truth: dict):
    """The confirmed prediction of the true event's type near it (30 m, its time span)."""
    hits = [
        e
        for e in events
        if e.type == truth["type"]
        and e.status == "confirmed"
        and abs(e.x - truth["x"]) < 30.0
        and abs(e.y - truth["y"]) < 30.0
        and e.start_time <= truth["end_time"]
        and e.end_time >= truth["start_time"]
    ]
    assert len(hits) == 1, [(e.type, e.start_time, e.x) for e in events]
    return hits[0]


def test_the_example_is_packaged_and_small():
    res = demo_module.example_resource()
    assert Path(str(res)).resolve() == EXAMPLE.resolve()
    total = sum((EXAMPLE / n).stat().st_size for n in demo_module.EXAMPLE_FILES)
    assert total < 2_000_000
    assert (EXAMPLE / "README.md").read_text().count("synthetic") >= 1


@pytest.mark.parametrize("stream", [False, True])
def test_demo_finds_the_accident_and_the_breakdown(cli, tmp_path, stream):
    out = tmp_path / "demo"
    res = cli("demo", "--out", out, *(["--stream"] if stream else []))
    assert res.exit_code == 0, res.output
    events = read_events(out / "events.jsonl")
    acc_t, bd_t = truth_of("accident"), truth_of("breakdown")
    acc = found(events, acc_t)
    # the impact is seen within a second (SUMO records the contact one 0.1 s step late)
    assert abs(acc.detected_time - acc_t["start_time"]) <= 1.0
    bd = found(events, bd_t)
    assert bd.lane_id == "shoulder"
    # a breakdown is claimed once the vehicle stood 30 s on the shoulder, not before
    delay = bd.detected_time - bd_t["start_time"]
    assert BREAKDOWN_MIN_S - 1.0 <= delay <= BREAKDOWN_MIN_S + 2.0
    assert not [e for e in events if e.type == "accident" and e is not acc and e.counts]
    text = " ".join(res.output.split())
    for type_ in ("accident", "breakdown", "standing_shoulder"):
        assert f"{type_} TP 1 FP 0 FN 0" in text
    assert f"found the accident {abs(acc.detected_time - acc_t['start_time']):.1f} s" in text
    assert f"the breakdown {delay:.1f} s after the vehicle stopped" in text
    assert "no false accident or breakdown" in text
    assert f"wrote {out / 'events.jsonl'}" in text


def test_batch_and_stream_write_the_same_events(cli, tmp_path):
    for name, extra in (("b", []), ("s", ["--stream"])):
        assert cli("demo", "--out", tmp_path / name, *extra).exit_code == 0
    batch = read_events(tmp_path / "b" / "events.jsonl")
    stream = read_events(tmp_path / "s" / "events.jsonl")
    assert [(e.type, e.start_time, e.track_ids) for e in batch] == [
        (e.type, e.start_time, e.track_ids) for e in stream
    ]


def test_demo_runs_from_a_zipped_package(cli, tmp_path, monkeypatch):
    """Installed as a zip the example is no folder: it is extracted to a temporary one."""
    archive = tmp_path / "roadwatch.zip"
    with zipfile.ZipFile(archive, "w") as zf:
        for name in demo_module.EXAMPLE_FILES:
            zf.write(EXAMPLE / name, f"roadwatch/examples/demo/{name}")
    res_zip = zipfile.Path(archive, "roadwatch/examples/demo/")
    assert not isinstance(res_zip, Path)
    monkeypatch.setattr(demo_module, "example_resource", lambda: res_zip)
    with demo_module.example_folder() as folder:
        assert sorted(p.name for p in folder.iterdir()) == sorted(demo_module.EXAMPLE_FILES)
        extracted = folder
    assert not extracted.exists()  # cleaned up
    res = cli("demo", "--out", tmp_path / "z")
    assert res.exit_code == 0, res.output
    assert found(read_events(tmp_path / "z" / "events.jsonl"), truth_of("accident"))


def test_tables_in_a_pipe_are_not_cut(cli, tmp_path, monkeypatch):
    """Without a terminal (the test runner's stdout) tables take the width of their content."""
    monkeypatch.delenv("COLUMNS", raising=False)
    res = cli("demo", "--out", tmp_path)
    assert res.exit_code == 0, res.output
    assert "…" not in res.stdout
    header = next(line for line in res.stdout.splitlines() if "detected s" in line)
    for col in ("type", "status", "start s", "detected s", "end s", "tracks", "lane", "x m", "y m"):
        assert f" {col} " in header
    # the evaluation lines keep their alignment: one line per scored type
    assert sum(line.startswith("  accident ") for line in res.stdout.splitlines()) == 1
