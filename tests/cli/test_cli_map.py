"""``roadwatch map`` and the map checks of ``info`` and ``detect``: real files, bad input -> exit 2."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from roadwatch.io.lanes import read_lanes
from roadwatch.io.maps import MAP_FORMATS, read_map

DATA = Path(__file__).resolve().parents[1] / "data" / "maps"
US101_6 = DATA / "USA_US101-6_1_T-1.lanelets.xml"


def test_help_lists_the_formats(cli) -> None:
    res = cli("map", "--help")
    assert res.exit_code == 0
    text = " ".join(res.stdout.split())
    for name in ("OpenDRIVE", "Lanelet2", "CommonRoad", "GeoJSON"):
        assert name in text
    assert len(MAP_FORMATS) == 4
    assert "--origin" in text and "--crs" in text


def test_commonroad_to_lane_map(cli, tmp_path: Path) -> None:
    out = tmp_path / "lanes.geojson"
    res = cli("map", US101_6, "--out", out)
    assert res.exit_code == 0, res.output
    assert "5 lanes (5 driving)" in " ".join(res.stdout.split())
    written = read_lanes(out)
    direct = read_map(US101_6)
    assert written.lane_ids == direct.lane_ids
    assert all((a.xy == b.xy).all() for a, b in zip(written, direct, strict=True))
    assert json.loads(out.read_text())["features"][1]["properties"]["left"] == "26"


def _reversed_lanes(shared_data: Path, tmp_path: Path) -> Path:
    doc = json.loads((shared_data / "ngsim" / "USA_US101-6_1_T-1" / "lanes.geojson").read_text())
    for f in doc["features"]:
        f["geometry"]["coordinates"].reverse()
    path = tmp_path / "reversed.geojson"
    path.write_text(json.dumps(doc))
    return path


def test_info_reports_lanes_driven_against(cli, shared_data: Path, tmp_path: Path) -> None:
    tracks = shared_data / "ngsim" / "USA_US101-6_1_T-1" / "tracks.csv"
    res = cli("info", tracks, "--lanes", _reversed_lanes(shared_data, tmp_path))
    assert res.exit_code == 0, res.output
    text = " ".join(res.stdout.split())
    assert "26 6/6, 23 9/9, 20 6/6, 17 8/8, 14 4/4 moving vehicles" in text
    assert text.count("is the map reversed?") == 5
    assert "lane 23: 100 % of moving vehicles drive against its direction" in text


def test_detect_warns_once_per_lane(cli, shared_data: Path, tmp_path: Path) -> None:
    tracks = shared_data / "ngsim" / "USA_US101-6_1_T-1" / "tracks.csv"
    lanes = _reversed_lanes(shared_data, tmp_path)
    res = cli("detect", tracks, "--lanes", lanes, "--out", tmp_path)
    assert res.exit_code == 0, res.output
    warnings = [ln for ln in res.stderr.splitlines() if ln.startswith("warning:")]
    assert len(warnings) == 5 and all("is the map reversed?" in ln for ln in warnings)
    assert (tmp_path / "events.jsonl").is_file()
    ok = cli(
        "detect",
        tracks,
        "--lanes",
        shared_data / "ngsim" / "USA_US101-6_1_T-1" / "lanes.geojson",
        "--out",
        tmp_path,
    )
    assert ok.exit_code == 0 and "warning" not in ok.stderr


BAD = [
    ("empty.xml", "", "map file is empty"),
    ("none.xml", "<commonRoad></commonRoad>", "map has no lanes"),
    (
        "nobounds.xml",
        '<commonRoad><lanelet id="4"><rightBound><point><x>0</x><y>0</y></point>'
        "<point><x>9</x><y>0</y></point></rightBound></lanelet></commonRoad>",
        "lanelet 4: leftBound missing",
    ),
    (
        "noprojector.osm",
        "<osm><node id='1' lat='0' lon='0'/><way id='2'><nd ref='1'/></way>"
        "<relation id='3'><tag k='type' v='lanelet'/></relation></osm>",
        "needs a projector",
    ),
    ("bad.json", "{", "not valid JSON"),
]


@pytest.mark.parametrize(("name", "text", "fragment"), BAD)
def test_bad_maps_exit_2_with_one_line(
    cli, tmp_path: Path, name: str, text: str, fragment: str
) -> None:
    path = tmp_path / name
    path.write_text(text)
    res = cli("map", path, "--out", tmp_path / "out.geojson")
    assert res.exit_code == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0] and fragment in lines[0], res.stderr
    assert not (tmp_path / "out.geojson").exists()


def test_bad_origin_exits_2(cli, tmp_path: Path) -> None:
    res = cli("map", US101_6, "--out", tmp_path / "o.geojson", "--origin", "48.2")
    assert res.exit_code == 2 and "--origin must be LAT,LON" in res.stderr


def test_non_metric_lane_map_in_detect_exits_2(cli, shared_data: Path, tmp_path: Path) -> None:
    doc = json.loads((shared_data / "ngsim" / "USA_US101-6_1_T-1" / "lanes.geojson").read_text())
    doc["crs"] = {"type": "name", "properties": {"name": "EPSG:4326"}}
    lanes = tmp_path / "degrees.geojson"
    lanes.write_text(json.dumps(doc))
    tracks = shared_data / "ngsim" / "USA_US101-6_1_T-1" / "tracks.csv"
    res = cli("detect", tracks, "--lanes", lanes, "--out", tmp_path)
    assert res.exit_code == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "is not projected (metric)" in lines[0]


def test_wgs84_geojson_to_utm_lane_map(cli, tmp_path: Path) -> None:
    from roadwatch.io.lanes import lanes_to_geojson
    from roadwatch.road.georef import Georeference
    from roadwatch.road.lanes import straight_road

    doc = lanes_to_geojson(straight_road(n_lanes=2, length=500.0))
    site = Georeference.local(48.25, 11.65)
    for f in doc["features"]:
        xy = f["geometry"]["coordinates"]
        lat, lon = site.to_wgs84([p[0] for p in xy], [p[1] for p in xy])
        f["geometry"]["coordinates"] = [[float(a), float(b)] for a, b in zip(lon, lat, strict=True)]
    src = tmp_path / "wgs84.geojson"
    src.write_text(json.dumps(doc))
    out = tmp_path / "utm.geojson"
    res = cli("map", src, "--out", out, "--crs", "EPSG:25832", "--origin", "48.25,11.65")
    assert res.exit_code == 0, res.output
    written = json.loads(out.read_text())
    assert written["georeference"]["crs"] == "EPSG:25832"
    lane_map = read_lanes(out)
    # 500 m long, lanes 3.75 m apart (the UTM scale factor near 11.65 E is within 1e-3 of 1)
    assert lane_map.lane(0).length == pytest.approx(500.0, rel=1e-3)
    gap = np.hypot(*(lane_map.lane(1).xy[0] - lane_map.lane(0).xy[0]))
    assert gap == pytest.approx(3.75, rel=1e-3)
