"""``roadwatch report`` for a detect run of the bundled example, and its bad input (exit 2)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from roadwatch.io.events import write_events

EXAMPLE = Path(__file__).resolve().parents[2] / "src" / "roadwatch" / "examples" / "demo"


@pytest.fixture(scope="module")
def demo_events(tmp_path_factory) -> Path:
    from roadwatch.config import load_config
    from roadwatch.io.inputs import read_recording
    from roadwatch.io.lanes import read_lanes
    from roadwatch.pipeline.detect import detect

    rec = read_recording(EXAMPLE / "tracks.parquet")
    events = detect(rec, read_lanes(EXAMPLE / "lanes.geojson"), load_config("default"))
    return write_events(tmp_path_factory.mktemp("demo") / "events.jsonl", events)


def test_detect_run_report_is_self_contained(cli, demo_events, tmp_path):
    from roadwatch.io.events import read_events

    out = tmp_path / "r" / "report.html"
    res = cli("report", demo_events, "--recording", EXAMPLE / "tracks.parquet", "--out", out)
    assert res.exit_code == 0, res.output
    text = out.read_text()
    counted = [e for e in read_events(demo_events) if e.counts]
    # one time-space diagram plus a snapshot and traces per counted event, and the traffic and
    # safety section's four (fundamental diagram, speed profile, TTC/PET, conflict map)
    assert text.count("src='data:image/png;base64,") == 1 + 2 * len(counted) + 4
    assert text.count("<div class='card'>") == 1 + len(counted) + 1
    assert not re.search(r"(src|href)=['\"]?(https?:)?//", text)  # nothing from the network
    files = sorted(p.name for p in (tmp_path / "r" / "report_files").iterdir())
    assert len(files) == 2 * (1 + 2 * len(counted) + 4)
    assert "conflict-map.png" in files and "fundamental-diagram.svg" in files
    assert "time-space.png" in files and "time-space.svg" in files
    assert (tmp_path / "r" / "report_files" / "time-space.png").read_bytes()[:4] == b"\x89PNG"
    # the lanes were found beside the recording; every event type is named in the page
    for e in counted:
        assert e.type.replace("_", " ") in text


@pytest.mark.parametrize(
    ("case", "expect"),
    [
        ("missing_recording", "--recording"),
        ("corrupt_events", "not valid JSON"),
        ("missing_field", "field 'x'"),
        ("not_html", "--out"),
        ("no_recording_no_truth", "needs --recording"),
        ("missing_input", "no such file"),
    ],
)
def test_bad_input_exits_2_with_one_line(cli, demo_events, tmp_path, case, expect):
    rec = EXAMPLE / "tracks.parquet"
    out = tmp_path / "r.html"
    bad = tmp_path / "bad.jsonl"
    args: list[object]
    if case == "missing_recording":
        args = [demo_events, "--recording", tmp_path / "nope.parquet", "--out", out]
    elif case == "corrupt_events":
        bad.write_text('{"type": "accident", "track_ids": [\n')
        args = [bad, "--recording", rec, "--out", out]
    elif case == "missing_field":
        bad.write_text('{"type":"accident","track_ids":["1"],"start_time":1,"end_time":2,"y":0}\n')
        args = [bad, "--recording", rec, "--out", out]
    elif case == "not_html":
        args = [demo_events, "--recording", rec, "--out", tmp_path / "r.pdf"]
    elif case == "no_recording_no_truth":
        args = [demo_events, "--out", out]
    else:
        args = [tmp_path / "nothing.jsonl", "--recording", rec, "--out", out]
    res = cli("report", *args)
    assert res.exit_code == 2
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and expect in lines[0], res.output
    assert "Traceback" not in res.output
    assert not out.exists()


def test_report_of_a_custom_bag_through_a_mapping(cli, demo_events, custom_bag, tmp_path):
    """A bag of a type roadwatch does not know is read through ``--mapping``, as by detect."""
    from roadwatch.io.table import read_table

    bag = custom_bag.from_recording(read_table(EXAMPLE / "tracks.parquet"), tmp_path / "custom")
    mapping = custom_bag.mapping_toml(tmp_path / "sim.toml")
    lanes = EXAMPLE / "lanes.geojson"
    common = ("report", demo_events, "--recording", bag, "--lanes", lanes)
    from_bag = cli(*common, "--mapping", mapping, "--out", tmp_path / "b" / "r.html")
    assert from_bag.exit_code == 0, from_bag.output
    from_table = cli(
        "report",
        demo_events,
        "--recording",
        EXAMPLE / "tracks.parquet",
        "--out",
        tmp_path / "t.html",
    )
    # the same recording, so the same cards (the figures' pixels are not compared)
    cards = "<div class='card'>"
    text_bag, text_table = (
        (tmp_path / "b" / "r.html").read_text(),
        (tmp_path / "t.html").read_text(),
    )
    assert from_table.exit_code == 0 and text_bag.count(cards) == text_table.count(cards) > 1
    # without the mapping the type is unknown: one line, exit 2
    res = cli(*common, "--out", tmp_path / "x.html")
    assert res.exit_code == 2 and "no topic with a known object message type" in res.stderr
