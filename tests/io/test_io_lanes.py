from __future__ import annotations

import json

import numpy as np
import pytest

from roadwatch.errors import InputError
from roadwatch.io.lanes import read_lanes, write_lanes
from roadwatch.road.lanes import Lane, LaneMap, straight_road


def feature(props: dict | None, coords=None, gtype: str = "LineString") -> dict:
    return {
        "type": "Feature",
        "properties": props,
        "geometry": {"type": gtype, "coordinates": [[0, 0], [10, 0]] if coords is None else coords},
    }


def collection(*features: dict) -> dict:
    return {"type": "FeatureCollection", "features": list(features)}


GOOD = {"lane_id": "a", "width": 3.5}


def test_read_minimal_defaults(tmp_path):
    path = tmp_path / "m.geojson"
    path.write_text(
        json.dumps(
            collection(feature(GOOD), feature({"lane_id": 2, "width": 3}, [[0, 4], [10, 4]]))
        )
    )
    m = read_lanes(path)
    assert m.lane_ids == ("a", "2")
    assert m.kinds == ("driving", "driving")
    assert m.roads == ("main", "main")
    assert np.isnan(m.speed_limits).all()
    np.testing.assert_array_equal(m.widths, [3.5, 3.0])
    loc = m.locate([5.0, 5.0, 5.0], [1.0, 3.0, 9.0])
    assert loc.lane.tolist() == [0, 1, -1]


def test_round_trip_exact(tmp_path):
    lanes = list(straight_road(n_lanes=2, heading=0.3, origin=(1.25, -3.5), both_directions=True))
    xy = np.column_stack([np.linspace(0, 100, 37), np.sin(np.linspace(0, 3, 37)) * 7.1 + 1 / 3])
    lanes.append(
        Lane(
            lane_id="r",
            width=4.123456789,
            kind="ramp",
            road="on-ramp",
            speed_limit=None,
            xy=xy,
            extras={"lanelets": [3, 4], "note": "x"},
        )
    )
    m = LaneMap(lanes)
    path = write_lanes(m, tmp_path / "sub" / "m.geojson")
    back = read_lanes(path)
    assert back.lane_ids == m.lane_ids
    assert back.kinds == m.kinds and back.roads == m.roads
    np.testing.assert_array_equal(back.widths, m.widths)
    np.testing.assert_array_equal(back.speed_limits, m.speed_limits)
    for a, b in zip(m, back, strict=True):
        np.testing.assert_array_equal(a.xy, b.xy)  # bit-exact
        assert a.extras == b.extras
    # and writing it again gives the same bytes
    again = write_lanes(back, tmp_path / "again.geojson")
    assert again.read_bytes() == path.read_bytes()
    assert not list(tmp_path.glob("**/.*.tmp"))


def test_real_ngsim_round_trips(shared_data, tmp_path):
    src = shared_data / "ngsim" / "USA_US101-22_1_T-1" / "lanes.geojson"
    m = read_lanes(src)
    assert len(m) == 8 and m.kinds.count("ramp") == 2
    assert m.lane(0).extras["lanelets"] == [30, 44, 42]
    back = read_lanes(write_lanes(m, tmp_path / "l.geojson"))
    for a, b in zip(m, back, strict=True):
        np.testing.assert_array_equal(a.xy, b.xy)
        assert (a.lane_id, a.width, a.kind, a.road, a.extras) == (
            b.lane_id,
            b.width,
            b.kind,
            b.road,
            b.extras,
        )
    original = json.loads(src.read_text())
    assert [f["geometry"]["coordinates"] for f in original["features"]] == [
        lane.xy.tolist() for lane in m
    ]


BAD_CASES = [
    # (file text, field, fragment of the message, feature index or None)
    ("{not json", None, "not valid JSON", None),
    (json.dumps([1, 2]), "type", "FeatureCollection", None),
    (json.dumps({"type": "Feature"}), "type", "FeatureCollection", None),
    (json.dumps({"type": "FeatureCollection"}), "features", "list", None),
    (json.dumps(collection()), "features", "no lanes", None),
    (json.dumps(collection(feature(GOOD, gtype="Polygon"))), "geometry", "LineString", 0),
    (
        json.dumps(collection(feature(GOOD, [[0, 0], [1, 0]]), feature(GOOD, gtype="Point"))),
        "geometry",
        "LineString",
        1,
    ),
    (json.dumps(collection(feature({"width": 3.0}))), "lane_id", "lane_id missing", 0),
    (json.dumps(collection(feature(None))), "lane_id", "lane_id missing", 0),
    (
        json.dumps(collection(feature(GOOD), feature(GOOD, [[0, 5], [9, 5]]))),
        "lane_id",
        "duplicate",
        1,
    ),
    (json.dumps(collection(feature({"lane_id": "a"}))), "width", "width missing", 0),
    (json.dumps(collection(feature({"lane_id": "a", "width": 0}))), "width", "positive", 0),
    (json.dumps(collection(feature({"lane_id": "a", "width": -2.5}))), "width", "positive", 0),
    (json.dumps(collection(feature({"lane_id": "a", "width": "wide"}))), "width", "number", 0),
    (json.dumps(collection(feature({"lane_id": "a", "width": True}))), "width", "number", 0),
    (json.dumps(collection(feature({**GOOD, "kind": "bus"}))), "kind", "unknown lane kind", 0),
    (json.dumps(collection(feature(GOOD, [[1, 1], [1, 1]]))), "geometry", "degenerate", 0),
    (json.dumps(collection(feature(GOOD, [[1, 1]]))), "geometry", "degenerate", 0),
    (json.dumps(collection(feature(GOOD, [[1, "a"], [2, 2]]))), "geometry", "number pairs", 0),
    (json.dumps(collection(feature({**GOOD, "speed_limit": "fast"}))), "speed_limit", "km/h", 0),
]


@pytest.mark.parametrize(("text", "field", "fragment", "index"), BAD_CASES)
def test_bad_lane_maps(tmp_path, text, field, fragment, index):
    path = tmp_path / "bad.geojson"
    path.write_text(text)
    with pytest.raises(InputError) as info:
        read_lanes(path)
    err = info.value
    msg = str(err)
    assert "\n" not in msg
    assert str(path) in msg and fragment in msg
    assert err.field == field
    if field is not None:
        assert f"field '{field}'" in msg
    assert err.row == index
    if index is not None:
        assert f"features[{index}]" in msg


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="cannot read lane map"):
        read_lanes(tmp_path / "nope.geojson")


def test_write_is_atomic_on_failure(tmp_path):
    path = tmp_path / "m.geojson"
    path.write_text("old")
    m = LaneMap([Lane(lane_id="a", width=3.0, xy=[[0, 0], [1, 0]], extras={"bad": object()})])
    with pytest.raises(TypeError):
        write_lanes(m, path)
    assert path.read_text() == "old"
    assert not list(tmp_path.glob(".*.tmp"))


@pytest.mark.parametrize(("text", "field", "fragment", "index"), BAD_CASES[::3])
def test_cli_info_with_bad_lanes_exits_2(cli, shared_data, tmp_path, text, field, fragment, index):
    tracks = shared_data / "ngsim" / "USA_US101-6_1_T-1" / "tracks.csv"
    bad = tmp_path / "bad.geojson"
    bad.write_text(text)
    res = cli("info", tracks, "--lanes", bad)
    assert res.exit_code == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1
    assert str(bad) in lines[0] and fragment in lines[0]
    if field is not None:
        assert f"field '{field}'" in lines[0]
    assert "Traceback" not in res.output


def test_cli_info_with_real_lanes(cli, shared_data):
    folder = shared_data / "ngsim" / "USA_US101-6_1_T-1"
    res = cli("info", folder / "tracks.csv", "--lanes", folder / "lanes.geojson")
    assert res.exit_code == 0, res.output
    # 1749 of the 1750 detections lie on a lane under the contract rule (one in a sliver)
    assert "99.9% of detections (1,749)" in res.stdout


def test_extras_cannot_override_lane_fields(tmp_path):
    lane = Lane(lane_id="a", width=3.0, xy=[[0, 0], [1, 0]], extras={"width": 9.0, "tag": 1})
    back = read_lanes(write_lanes(LaneMap([lane]), tmp_path / "m.geojson"))
    assert back.widths.tolist() == [3.0]
    assert back.lane(0).extras == {"tag": 1}


def test_topology_and_georeference_round_trip(tmp_path):
    from roadwatch.road.georef import Georeference

    lanes = [
        Lane(lane_id="a", width=3.5, xy=[[0, 0], [10, 0]], successors=("b", "c"), left="d"),
        Lane(lane_id="b", width=3.5, xy=[[10, 0], [20, 0]]),
        Lane(lane_id="c", width=3.5, xy=[[10, 0], [20, -3]]),
        Lane(lane_id="d", width=3.5, xy=[[0, 3.5], [10, 3.5]], right="a"),
    ]
    ref = Georeference("EPSG:25832", 690000.0, 5336000.0)
    path = write_lanes(LaneMap(lanes, georef=ref), tmp_path / "m.geojson")
    doc = json.loads(path.read_text())
    assert doc["georeference"] == {"crs": "EPSG:25832", "origin": [690000.0, 5336000.0]}
    assert doc["features"][0]["properties"]["successors"] == ["b", "c"]
    assert "successors" not in doc["features"][1]["properties"]
    m = read_lanes(path)
    assert m.georef == ref
    assert m.lane(0).successors == ("b", "c") and m.lane(0).left == "d"
    assert m.lane(3).right == "a" and m.lane(3).left is None
    assert m.successor_index == ((1, 2), (), (), ())
    assert m.predecessor_index == ((), (0,), (0,), ())


@pytest.mark.parametrize(
    ("props", "field"),
    [
        ({"successors": ["zz"]}, "successors"),
        ({"successors": "b"}, "successors"),
        ({"left": "zz"}, "left"),
        ({"right": 3.5}, "right"),
    ],
)
def test_bad_topology(tmp_path, props, field):
    path = tmp_path / "m.geojson"
    path.write_text(json.dumps(collection(feature({**GOOD, **props}))))
    with pytest.raises(InputError) as err:
        read_lanes(path)
    assert err.value.field == field and err.value.row == 0
