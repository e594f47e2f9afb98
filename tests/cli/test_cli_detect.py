"""``roadwatch detect``: events.jsonl, scenario folders, presets/configs, stream driver,
OpenLABEL output, and bad input -> exit code 2 with a one-line message."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from roadwatch.io.events import read_events
from roadwatch.io.lanes import write_lanes
from roadwatch.io.table import write_table
from roadwatch.recording import Recording
from roadwatch.road.lanes import straight_road


@pytest.fixture
def scenario(tmp_path: Path) -> Path:
    """A scenario folder: a car standing in lane 1 for 5 s while another passes in lane 2."""
    t = np.round(np.arange(0, 5, 0.1), 3)
    rec = Recording.from_columns(
        np.concatenate([t, t]),
        np.array(["parked"] * len(t) + ["mover"] * len(t)),
        np.concatenate([np.full(len(t), 300.0), 100 + 30 * t]),
        np.concatenate([np.full(len(t), 5.375), np.full(len(t), 9.125)]),
    )
    d = tmp_path / "scene"
    d.mkdir()
    write_table(rec, d / "tracks.parquet")
    write_lanes(straight_road(), d / "lanes.geojson")
    return d


def test_scenario_folder_defaults_lanes_and_writes_events(cli, scenario, tmp_path):
    out = tmp_path / "out"
    res = cli("detect", scenario, "--out", out)
    assert res.exit_code == 0, res.output
    events = read_events(out / "events.jsonl")
    # standing from t = 0.1 (speed known from the 2nd sample), held 2 s
    assert [(e.type, e.track_ids, e.detected_time) for e in events] == [
        ("standing_vehicle", ("parked",), pytest.approx(2.1))
    ]
    assert "standing_vehicle" in res.output


def test_stream_driver_and_openlabel(cli, scenario, tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    assert cli("detect", scenario, "--out", a).exit_code == 0
    res = cli("detect", scenario, "--out", b, "--stream", "--openlabel")
    assert res.exit_code == 0, res.output
    assert (a / "events.jsonl").read_bytes() == (b / "events.jsonl").read_bytes()
    assert (b / "events.openlabel.json").is_file()


def test_preset_and_config_file(cli, scenario, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[standing]\nmin_s = 10.0\n")
    res = cli("detect", scenario, "--out", tmp_path / "o1", "--config", cfg)
    assert res.exit_code == 0
    assert read_events(tmp_path / "o1" / "events.jsonl") == []  # never held 10 s
    res = cli("detect", scenario, "--out", tmp_path / "o2", "--preset", "paper")
    assert res.exit_code == 0
    assert {e.type for e in read_events(tmp_path / "o2" / "events.jsonl")} == {"standing_vehicle"}


def test_table_input_with_lanes_option(cli, scenario, tmp_path):
    res = cli(
        "detect", scenario / "tracks.parquet", "--lanes", scenario / "lanes.geojson",
        "--out", tmp_path / "o",
    )  # fmt: skip
    assert res.exit_code == 0
    assert len(read_events(tmp_path / "o" / "events.jsonl")) == 1


@pytest.mark.parametrize(
    ("make_args", "words"),
    [
        (lambda s, tmp: [s / "tracks.parquet"], "no lane map"),
        (lambda s, tmp: [tmp / "missing.csv", "--lanes", s / "lanes.geojson"], "missing.csv"),
        (lambda s, tmp: [s, "--preset", "fast"], "not a preset"),
        (lambda s, tmp: [s, "--preset", "paper", "--config", s / "lanes.geojson"], "not both"),
    ],
)
def test_bad_input_exits_2(cli, scenario, tmp_path, make_args, words):
    out = tmp_path / "never"
    res = cli("detect", *make_args(scenario, tmp_path), "--out", out)
    assert res.exit_code == 2
    assert words in res.output
    assert "Traceback" not in res.output
    assert not (out / "events.jsonl").exists()


def test_bad_config_key_exits_2_naming_it(cli, scenario, tmp_path):
    cfg = tmp_path / "bad.toml"
    cfg.write_text("[accident]\nttc_seconds = 1\n")
    res = cli("detect", scenario, "--config", cfg, "--out", tmp_path / "o")
    assert res.exit_code == 2
    assert "accident.ttc_seconds" in res.output and "bad.toml" in res.output


DEMO = Path(__file__).resolve().parents[2] / "src" / "roadwatch" / "examples" / "demo"


def test_custom_bag_through_a_mapping_gives_the_table_s_events(cli, custom_bag, tmp_path):
    """The bundled example as a bag of a type roadwatch has never seen, read through a mapping."""
    from roadwatch.io.table import read_table

    rec = read_table(DEMO / "tracks.parquet")
    bag = custom_bag.from_recording(rec, tmp_path / "custom")
    mapping = custom_bag.mapping_toml(tmp_path / "sim.toml")
    lanes = DEMO / "lanes.geojson"
    table_res = cli("detect", DEMO / "tracks.parquet", "--lanes", lanes, "--out", tmp_path / "t")
    bag_res = cli("detect", bag, "--lanes", lanes, "--mapping", mapping, "--out", tmp_path / "b")
    assert table_res.exit_code == 0, table_res.output
    assert bag_res.exit_code == 0, bag_res.output
    from_table = read_events(tmp_path / "t" / "events.jsonl")
    from_bag = read_events(tmp_path / "b" / "events.jsonl")
    # the example holds a breakdown and a rear-end crash (its truth.jsonl)
    assert {"accident", "breakdown"} <= {e.type for e in from_table if e.counts}
    assert from_bag == from_table
    # without the mapping the type is unknown: one line, exit 2
    res = cli("detect", bag, "--lanes", lanes, "--out", tmp_path / "x")
    assert res.exit_code == 2
    assert "no topic with a known object message type" in res.stderr
    assert "/sim/frames (sim_msgs/msg/Frame, 1700 messages)" in res.stderr


def test_convert_custom_bag_through_a_mapping(cli, custom_bag, tmp_path):
    from roadwatch.io.table import read_table

    rec = read_table(DEMO / "tracks.parquet")
    bag = custom_bag.from_recording(rec, tmp_path / "custom")
    mapping = custom_bag.mapping_toml(tmp_path / "sim.toml")
    res = cli(
        "convert", bag, tmp_path / "back.parquet", "--mapping", mapping, "--topic", "/sim/frames"
    )
    assert res.exit_code == 0, res.output
    back = read_table(tmp_path / "back.parquet")
    for col in ("timestamp", "x", "y", "yaw", "vx", "vy", "length", "score"):
        np.testing.assert_array_equal(back.column(col), rec.column(col), err_msg=col)
    assert back.track_id.tolist() == rec.track_id.tolist()


def test_detect_json(cli, scenario, tmp_path):
    import json

    out = tmp_path / "out"
    res = cli("detect", scenario, "--out", out, "--json")
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    events = read_events(out / "events.jsonl")
    assert [e.to_dict() for e in events] == doc["events"]
    # the fixture: one car standing in lane 1 -> one confirmed standing vehicle
    assert doc["events_by_type"] == {
        "standing_vehicle": {"confirmed": 1, "candidate": 0, "withdrawn": 0}
    }
    assert doc["config"] == "default" and doc["driver"] == "batch"
    assert doc["written"] == [str(out / "events.jsonl")]
    assert doc["input"] == str(scenario / "tracks.parquet")
