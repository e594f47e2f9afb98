"""GeoJSON lane maps in WGS84 degrees projected to metres; metric ones read as they are."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from roadwatch.errors import InputError
from roadwatch.io.lanes import lanes_to_geojson, read_lanes
from roadwatch.io.maps import read_map
from roadwatch.road.georef import Georeference
from roadwatch.road.lanes import straight_road

#: The demo road placed near Garching (A9): its x, y are a tangent plane at this point.
SITE = (48.25, 11.65)


def _wgs84_doc(crs_member: bool) -> dict:
    doc = lanes_to_geojson(straight_road(n_lanes=3, length=2000.0))
    ref = Georeference.local(*SITE)
    for f in doc["features"]:
        xy = np.asarray(f["geometry"]["coordinates"])
        # more vertices, so that the curvature of the projection is sampled
        s = np.linspace(0.0, 1.0, 21)[:, None]
        xy = xy[0] + s * (xy[-1] - xy[0])
        lat, lon = ref.to_wgs84(xy[:, 0], xy[:, 1])
        f["geometry"]["coordinates"] = np.stack([lon, lat], axis=1).tolist()
    if crs_member:
        doc["crs"] = {"type": "name", "properties": {"name": "urn:ogc:def:crs:OGC:1.3:CRS84"}}
    return doc


def _write(tmp_path: Path, doc: dict) -> Path:
    path = tmp_path / "lanes.geojson"
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize("crs_member", [True, False])
def test_degrees_are_projected_onto_a_tangent_plane(tmp_path: Path, crs_member: bool) -> None:
    lane_map = read_map(_write(tmp_path, _wgs84_doc(crs_member)), origin=SITE)
    want = straight_road(n_lanes=3, length=2000.0)
    for got, lane in zip(lane_map, want, strict=True):
        assert got.xy[0] == pytest.approx(lane.xy[0], abs=1e-6)
        assert got.xy[-1] == pytest.approx(lane.xy[-1], abs=1e-6)
    assert lane_map.georef == Georeference.local(*SITE)


def test_default_origin_is_the_map_centre(tmp_path: Path) -> None:
    lane_map = read_map(_write(tmp_path, _wgs84_doc(True)))
    lo = np.min([lane.xy.min(axis=0) for lane in lane_map], axis=0)
    hi = np.max([lane.xy.max(axis=0) for lane in lane_map], axis=0)
    # the centre of the box in degrees is within a metre of the centre in metres
    assert np.abs((lo + hi) / 2.0).max() < 1.0
    # lanes stay 3.75 m apart and 2 km long (a true-scale projection)
    assert lane_map.lane(1).xy[0, 1] - lane_map.lane(0).xy[0, 1] == pytest.approx(3.75, abs=1e-3)
    assert lane_map.lane(0).length == pytest.approx(2000.0, abs=0.01)


def test_projected_crs_with_a_false_origin(tmp_path: Path) -> None:
    lane_map = read_map(_write(tmp_path, _wgs84_doc(True)), crs="EPSG:25832", origin=SITE)
    ref = lane_map.georef
    assert ref.crs == "EPSG:25832"
    # UTM 32 at 48.25 N, 11.65 E: 2.65 degrees east of 9 E, about 196 km from 500 km east
    assert 695_000 < ref.origin_x < 698_000 and 5_345_000 < ref.origin_y < 5_349_000
    # the site origin is (0, 0) of the map: the shoulder's centre starts 1.75 m from it
    shoulder = lane_map.lane(lane_map.index_of("shoulder"))
    assert np.hypot(*shoulder.xy[0]) == pytest.approx(1.75, abs=1e-3)
    assert lane_map.lane(0).length == pytest.approx(2000.0, rel=1e-3)  # UTM scale factor


def test_written_map_keeps_the_georeference(tmp_path: Path) -> None:
    from roadwatch.io.lanes import write_lanes

    lane_map = read_map(_write(tmp_path, _wgs84_doc(True)), origin=SITE)
    out = write_lanes(lane_map, tmp_path / "out.geojson")
    again = read_lanes(out)
    assert again.georef == lane_map.georef
    lat, lon = again.georef.to_wgs84(0.0, 0.0)
    assert (float(lat), float(lon)) == pytest.approx(SITE, abs=1e-9)


def test_metric_map_is_read_as_it_is(tmp_path: Path) -> None:
    path = _write(tmp_path, lanes_to_geojson(straight_road()))
    assert read_map(path).lane_ids == read_lanes(path).lane_ids
    with pytest.raises(InputError, match="already metric"):
        read_map(path, origin=SITE)


def test_degrees_are_refused_as_a_contract_lane_map(tmp_path: Path) -> None:
    """A lane map for detection must be metric: a geographic crs with no georeference is bad input."""
    with pytest.raises(InputError, match="not projected") as err:
        read_lanes(_write(tmp_path, _wgs84_doc(True)))
    assert err.value.field == "crs"
