"""``roadwatch stats`` (contract section 4) on the bundled example and on a recording built
here: the two tables, their columns, what they count, the config's [safety] layer, bad input."""

from __future__ import annotations

import csv

import numpy as np
import orjson
import pyarrow.parquet as pq
import pytest

from roadwatch.io.lanes import read_lanes, write_lanes
from roadwatch.io.table import read_table, write_table
from roadwatch.recording import Recording
from roadwatch.road.lanes import straight_road
from roadwatch.service.replay import DEMO_DIR
from roadwatch.traffic.detectors import default_detector, detector_crossings

TRAFFIC_CONTRACT = [
    "section",
    "lane_id",
    "interval_start",
    "interval_s",
    "vehicles",
    "flow_vph",
    "mean_speed_kmh",
    "heavy_vehicles",
]
CONFLICT_CONTRACT = [
    "type",
    "follower",
    "leader",
    "time",
    "x",
    "y",
    "lane_id",
    "min_ttc_s",
    "pet_s",
    "max_drac_mps2",
]


def _rows(path):
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def test_demo_tables_have_the_contract_columns_and_count_every_crossing(cli, tmp_path):
    res = cli("stats", DEMO_DIR, "--out", tmp_path)
    assert res.exit_code == 0, res.output
    with (tmp_path / "traffic.csv").open() as f:
        header = next(csv.reader(f))
    assert header[: len(TRAFFIC_CONTRACT)] == TRAFFIC_CONTRACT
    with (tmp_path / "conflicts.csv").open() as f:
        assert next(csv.reader(f))[: len(CONFLICT_CONTRACT)] == CONFLICT_CONTRACT
    rows = _rows(tmp_path / "traffic.csv")
    assert {r["section"] for r in rows} == {"mid"} and {r["interval_s"] for r in rows} == {"60"}
    lanes = read_lanes(DEMO_DIR / "lanes.geojson")
    c = detector_crossings(read_table(DEMO_DIR / "tracks.parquet"), lanes, default_detector(lanes))
    assert sum(int(r["vehicles"]) for r in rows) == int((c.lane >= 0).sum()) > 0
    for r in rows:
        assert float(r["flow_vph"]) == pytest.approx(int(r["vehicles"]) * 60.0)
        assert float(r["interval_start"]) % 60.0 == 0.0  # on the data clock, whole intervals
    assert pq.read_table(tmp_path / "traffic.parquet").num_rows == len(rows)
    conflicts = _rows(tmp_path / "conflicts.csv")
    assert pq.read_table(tmp_path / "conflicts.parquet").num_rows == len(conflicts)
    for r in conflicts:
        assert r["type"] in ("rear_end", "lane_change", "crossing")
        ttc = float(r["min_ttc_s"]) if r["min_ttc_s"] else float("inf")
        pet = float(r["pet_s"]) if r["pet_s"] else float("inf")
        assert ttc <= 1.5 or pet <= 0.5  # the default [safety] thresholds


def _two_cars(tmp_path):
    """Lane 1 (y = 5.375 m): a car at 30 m/s closing on one at 25 m/s; gap 20.5 m at t = 0,
    so the TTC falls from 4.1 s by 1 s per second; their last frame is at t = 3.4 s (gap 3.5 m,
    TTC 0.7 s). Another car in lane 2 crosses x = 300 at t = 10 s."""
    t = np.round(np.arange(0.0, 3.5, 0.1), 6)
    t2 = np.round(np.arange(0.0, 20.0, 0.1), 6)
    n, m = len(t), len(t2)
    rec = Recording.from_columns(
        np.concatenate([t, t, t2]),
        np.array(["f"] * n + ["l"] * n + ["o"] * m),
        np.concatenate([100.0 + 30.0 * t, 125.0 + 25.0 * t, 20.0 + 28.0 * t2]),
        np.concatenate([np.full(2 * n, 5.375), np.full(m, 9.125)]),
        classes=np.array(["CAR"] * (2 * n) + ["TRUCK"] * m),
        vx=np.concatenate([np.full(n, 30.0), np.full(n, 25.0), np.full(m, 28.0)]),
        vy=np.zeros(2 * n + m),
    )
    write_table(rec, tmp_path / "tracks.parquet")
    write_lanes(straight_road(), tmp_path / "lanes.geojson")
    return tmp_path


def test_sections_intervals_and_the_safety_layer(cli, tmp_path):
    folder = _two_cars(tmp_path / "scene")
    out = tmp_path / "out"
    res = cli("stats", folder, "--section", "300,9.125", "--interval", "5", "--out", out)
    assert res.exit_code == 0, res.output
    rows = _rows(out / "traffic.csv")
    hit = [r for r in rows if int(r["vehicles"])]
    assert len(hit) == 1 and hit[0]["section"] == "300,9.125" and hit[0]["lane_id"] == "2"
    assert float(hit[0]["interval_start"]) == 10.0 and hit[0]["interval_s"] == "5"
    assert float(hit[0]["mean_speed_kmh"]) == pytest.approx(28.0 * 3.6)
    assert hit[0]["heavy_vehicles"] == "1" and float(hit[0]["flow_vph"]) == 720.0
    (c,) = _rows(out / "conflicts.csv")
    assert (c["type"], c["follower"], c["leader"], c["lane_id"]) == ("rear_end", "f", "l", "1")
    assert float(c["min_ttc_s"]) == pytest.approx(0.7, abs=0.02)
    assert float(c["time"]) == pytest.approx(3.4, abs=1e-6) and c["pet_s"] == ""
    assert float(c["max_drac_mps2"]) == pytest.approx(5.0**2 / (2.0 * 3.5), rel=0.02)
    # a user TOML of only [safety] is layered over the default preset: 0.5 s finds none
    toml = tmp_path / "ssm.toml"
    toml.write_text("[safety]\nttc_max_s = 0.5\n")
    res = cli("stats", folder, "--config", toml, "--out", out, "--json")
    assert res.exit_code == 0, res.output
    assert orjson.loads(res.stdout)["conflicts"] == 0 and _rows(out / "conflicts.csv") == []


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--section", "1,2,3"], "expected X,Y"),
        (["--section", "500,900"], "on no lane"),
        (["--interval", "0"], "positive"),
        (["--interval", "nan"], "positive"),
        (["--config", "missing.toml"], "no such config file"),
    ],
)
def test_bad_input_exits_2_with_one_line(cli, tmp_path, args, message):
    res = cli("stats", DEMO_DIR, *args, "--out", tmp_path / "out")
    assert res.exit_code == 2, res.output
    assert message in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out" / "traffic.csv").exists()


def test_bad_config_key_names_it(cli, tmp_path):
    toml = tmp_path / "bad.toml"
    toml.write_text("[safety]\nttc_max = 3.0\n")
    res = cli("stats", DEMO_DIR, "--config", toml, "--out", tmp_path / "out")
    assert res.exit_code == 2 and "safety.ttc_max" in res.stderr
