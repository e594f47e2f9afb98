"""``roadwatch traffic`` on the bundled example: the table it writes agrees with the library's
figures, and bad options exit 2 with one line."""

from __future__ import annotations

import csv

import orjson
import pytest

from roadwatch.io.lanes import read_lanes
from roadwatch.io.table import read_table
from roadwatch.service.replay import DEMO_DIR
from roadwatch.traffic.detectors import default_detector, detector_crossings


def test_table_counts_every_crossing(cli, tmp_path):
    out = tmp_path / "t.csv"
    res = cli("traffic", DEMO_DIR, "--interval", "30", "--out", out)
    assert res.exit_code == 0, res.output
    rows = list(csv.DictReader(out.open()))
    lanes = read_lanes(DEMO_DIR / "lanes.geojson")
    c = detector_crossings(read_table(DEMO_DIR / "tracks.parquet"), lanes, default_detector(lanes))
    assert sum(int(r["vehicles"]) for r in rows) == int((c.lane >= 0).sum()) > 0
    assert {float(r["end_s"]) - float(r["start_s"]) for r in rows} == {30.0}
    for r in rows:  # flow is the count scaled to an hour
        assert float(r["flow_veh_h"]) == pytest.approx(int(r["vehicles"]) * 120.0)
    res = cli("traffic", DEMO_DIR, "--json", "--at", "500,5.375,km0.5", "--at", "900,5.375")
    doc = orjson.loads(res.stdout)
    assert {r["detector"] for r in doc["rows"]} <= {"km0.5", "900,5.375"}


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--at", "1,2,3,4"], "expected X,Y[,NAME]"),
        (["--at", "500,900"], "on no lane"),
        (["--interval", "0"], "positive"),
        (["--half-length", "-1"], "positive length"),
        (["--out", "t.txt"], ".csv or .parquet"),
    ],
)
def test_bad_options_exit_2(cli, tmp_path, args, message):
    args = [str(tmp_path / a) if a == "t.txt" else a for a in args]
    res = cli("traffic", DEMO_DIR, *args)
    assert res.exit_code == 2 and message in res.stderr and len(res.stderr.splitlines()) == 1
