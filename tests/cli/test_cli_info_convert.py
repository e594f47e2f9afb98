from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from roadwatch.io.table import read_table

DEMO_LANES = Path(__file__).resolve().parents[2] / "src/roadwatch/examples/demo/lanes.geojson"


def test_info_on_real_table(cli, shared_data):
    path = shared_data / "ngsim" / "USA_US101-6_1_T-1" / "tracks.csv"
    res = cli("info", path)
    assert res.exit_code == 0, res.output
    assert "10.000 Hz" in res.stdout
    assert "29" in res.stdout  # tracks


def test_convert_csv_to_parquet_round_trips(cli, shared_data, tmp_path):
    src = shared_data / "ngsim" / "USA_US101-6_1_T-1" / "tracks.csv"
    out = tmp_path / "t.parquet"
    res = cli("convert", src, out)
    assert res.exit_code == 0, res.output
    a, b = read_table(src), read_table(out)
    np.testing.assert_array_equal(a.x, b.x)
    assert a.track_names.tolist() == b.track_names.tolist()


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("", "empty file"),
        ("timestamp,track_id,x\n0,a,1\n", "field 'y'"),
        ("timestamp,track_id,x,y\n0,a,1,zz\n", "field 'y', row 1: not a number"),
    ],
)
@pytest.mark.parametrize("command", ["info", "convert"])
def test_bad_input_exits_2_with_one_line(cli, tmp_path, text, fragment, command):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    args = [command, path] + ([tmp_path / "out.parquet"] if command == "convert" else [])
    res = cli(*args)
    assert res.exit_code == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1
    assert str(path) in lines[0] and fragment in lines[0]
    assert "Traceback" not in res.output
    assert not (tmp_path / "out.parquet").exists()


def test_missing_input(cli, tmp_path):
    res = cli("info", tmp_path / "missing.csv")
    assert res.exit_code == 2
    assert "cannot read input" in res.stderr


def test_python_dash_m_entry_point():
    res = subprocess.run(
        [sys.executable, "-m", "roadwatch", "--help"], capture_output=True, text=True, check=False
    )
    assert res.returncode == 0
    assert "convert" in res.stdout


@pytest.mark.parametrize(
    ("name", "fmt"), [("t.bag", None), ("t.mcap", None), ("r2", "ros2-sqlite3")]
)
def test_convert_table_to_bag_and_back(cli, shared_data, tmp_path, name, fmt):
    src = shared_data / "ngsim" / "USA_US101-6_1_T-1" / "tracks.csv"
    bag = tmp_path / name
    res = cli("convert", src, bag, *(["--bag-format", fmt] if fmt else []))
    assert res.exit_code == 0, res.output
    back = tmp_path / "back.csv"
    assert cli("convert", bag, back).exit_code == 0
    a, b = read_table(src), read_table(back)
    np.testing.assert_allclose(b.x, a.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.timestamp, a.timestamp, rtol=0, atol=1e-9)
    assert b.track_names.tolist() == a.track_names.tolist()


def test_convert_unknown_bag_format(cli, tmp_path):
    src = tmp_path / "t.csv"
    src.write_text("timestamp,track_id,x,y\n0,a,1,2\n")
    res = cli("convert", src, tmp_path / "out", "--bag-format", "ros3")
    assert res.exit_code == 2
    assert "unknown bag format" in res.output


@pytest.mark.parametrize(
    ("stamps", "clock", "note"),
    [
        ([0.0, 0.04, 0.08], "message stamps (t)", False),
        ([0.0, 0.0, 0.0], "the bag's receive time (t is zero in every message)", True),
    ],
)
def test_info_says_which_clock(cli, tmp_path, custom_bag, stamps, clock, note):
    frames = [(t, [{"id": "c", "x": float(k), "y": 0.0}]) for k, t in enumerate(stamps)]
    bag = custom_bag.write(tmp_path / "b", frames)
    mapping = custom_bag.mapping_toml(tmp_path / "m.toml")
    res = cli("info", bag, "--mapping", mapping)
    assert res.exit_code == 0, res.output
    assert clock in res.stdout
    assert "/sim/frames (sim_msgs/msg/Frame" in res.stdout
    assert ("note:" in res.stderr) is note
    # the duration follows the clock: 0.08 s of stamps or 2 ms of receive times
    assert ("0.08 s" if not note else "0.00 s") in res.stdout


def test_info_on_table_says_its_clock(cli, shared_data):
    res = cli("info", shared_data / "ngsim" / "USA_US101-6_1_T-1" / "tracks.csv")
    assert "the table's timestamp column" in res.stdout


def test_bag_options_on_a_table_are_bad_input(cli, shared_data):
    path = shared_data / "ngsim" / "USA_US101-6_1_T-1" / "tracks.csv"
    res = cli("info", path, "--topic", "/x")
    assert res.exit_code == 2
    assert (
        res.stderr.strip()
        == f"error: {path}: field '--topic': --topic and --mapping apply to bags; this input is table"
    )


def test_info_json(cli, tmp_path):
    import json

    from roadwatch.io.table import write_table
    from roadwatch.recording import Recording

    # by hand: 2 cars and a truck at 10 Hz for 2 s, frame 0.5 s missing (one dropped frame)
    t = np.array([k / 10 for k in range(21) if k != 5])
    n = len(t)
    rec = Recording.from_columns(
        np.concatenate([t, t, t]),
        np.array(["a"] * n + ["b"] * n + ["c"] * n),
        np.concatenate([t * 30, t * 30 + 50, t * 20]),
        np.concatenate([np.zeros(n), np.full(n, 3.5), np.full(n, 7.0)]),
        classes=np.array(["CAR"] * (2 * n) + ["TRUCK"] * n),
    )
    path = write_table(rec, tmp_path / "t.parquet")
    res = cli("info", path, "--json")
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["format"] == "table" and doc["clock"] == "the table's timestamp column"
    assert doc["detections"] == 60 and doc["frames"] == 20 and doc["tracks"] == 3
    assert doc["duration_s"] == pytest.approx(2.0)
    assert doc["frame_rate"]["rate_hz"] == pytest.approx(10.0)
    assert doc["frame_rate"]["dropped"] == 1
    assert doc["classes"] == {
        "CAR": {"tracks": 2, "detections": 40},
        "TRUCK": {"tracks": 1, "detections": 20},
    }


@pytest.mark.parametrize("command", ["info", "detect", "convert"])
def test_missing_mapping_file_is_bad_input(cli, tmp_path, custom_bag, command):
    bag = custom_bag.write(tmp_path / "b", [(0.0, [{"id": "c", "x": 0.0, "y": 0.0}])])
    missing = tmp_path / "nope.toml"
    extra = {
        "info": [],
        "detect": ["--lanes", DEMO_LANES],
        "convert": [tmp_path / "o.csv"],
    }
    res = cli(command, bag, *extra[command], "--mapping", missing)
    assert res.exit_code == 2
    assert (
        res.stderr.strip() == f"error: {missing}: cannot read mapping (No such file or directory)"
    )


def test_mcap_cut_short_info_detect_and_strict(cli, tmp_path):
    """A bare MCAP of the demo recording, cut 100 bytes before its end (its summary lost):
    info and detect read every message, say so once on stderr and exit 0; --strict exits 2."""
    import orjson

    from roadwatch.io.bags import write_bag
    from roadwatch.io.table import read_table

    demo = DEMO_LANES.parent
    whole = write_bag(read_table(demo / "tracks.parquet"), tmp_path / "demo.mcap", format="mcap")
    data = whole.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:-100])
    res = cli("info", cut, "--json")
    assert res.exit_code == 0, res.output
    facts = orjson.loads(res.stdout)
    whole_facts = orjson.loads(cli("info", whole, "--json").stdout)
    assert facts["salvaged"]["size"] == len(data) - 100
    assert facts["salvaged"]["messages"] == whole_facts["frames"]
    assert facts["frames"] == whole_facts["frames"] and "salvaged" not in whole_facts
    assert res.stderr.count("damaged file salvaged") == 1
    out = tmp_path / "out"
    res = cli("detect", cut, "--lanes", DEMO_LANES, "--out", out)
    assert res.exit_code == 0, res.output
    assert res.stderr.count("damaged file salvaged") == 1
    ref = tmp_path / "ref"
    assert cli("detect", whole, "--lanes", DEMO_LANES, "--out", ref).exit_code == 0
    assert (out / "events.jsonl").read_bytes() == (ref / "events.jsonl").read_bytes()
    res = cli("detect", cut, "--lanes", DEMO_LANES, "--out", out, "--json")
    assert orjson.loads(res.stdout)["salvaged"] == facts["salvaged"]
    assert "salvaged" not in orjson.loads(
        cli("detect", whole, "--lanes", DEMO_LANES, "--out", ref, "--json").stdout
    )
    for extra in ([], ["--lanes", DEMO_LANES, "--out", tmp_path / "s"]):
        res = cli("detect" if extra else "info", cut, "--strict", *extra)
        assert res.exit_code == 2 and "not a readable MCAP file" in res.stderr
