"""Georeference: UTM with a false origin, local tangent planes, GeoJSON members, bad input."""

from __future__ import annotations

import pytest

from roadwatch.errors import InputError
from roadwatch.road.georef import Georeference

#: The geoReference of esmini's e6mini.xodr: UTM 32 with a geoid grid that is not installed.
E6MINI_PROJ = (
    "+proj=utm +lat_0=37.35429341239328 +lon_0=-122.0859797650754 +k_0=1 +x_0=0 +y_0=0 "
    "+datum=WGS84 +geoidgrids=egm96_15.gtx +vunits=m +zone=32 +ellps=GRS80 +units=m +no_defs"
)


@pytest.mark.parametrize(
    ("lat", "lon", "crs"),
    [(48.25, 11.65, "EPSG:32632"), (34.138, -118.364, "EPSG:32611"), (-33.9, 18.4, "EPSG:32734")],
)
def test_utm_zone_and_false_origin(lat: float, lon: float, crs: str) -> None:
    # zone = floor((lon + 180) / 6) + 1: 11.65 E -> 32, 118.36 W -> 11, 18.4 E -> 34 (south: 327xx)
    ref = Georeference.utm(lat, lon)
    assert ref.crs == crs
    x, y = ref.from_wgs84(lat, lon)
    assert (float(x), float(y)) == pytest.approx((0.0, 0.0), abs=1e-6)
    # 1 km north of the origin is about 1/111.2 degrees of latitude
    la, _ = ref.to_wgs84(0.0, 1000.0)
    assert float(la) - lat == pytest.approx(1000.0 / 111_200.0, rel=5e-3)


def test_local_plane_is_metric_east_north() -> None:
    ref = Georeference.local(48.25, 11.65)
    lat, lon = ref.to_wgs84([0.0, 1000.0], [0.0, 0.0])
    assert float(lat[0]) == pytest.approx(48.25) and float(lon[0]) == pytest.approx(11.65)
    # 1 km east at 48.25 N: 1000 / (111 320 cos 48.25 deg) = 0.013 45 degrees of longitude
    assert float(lon[1] - lon[0]) == pytest.approx(0.013446, rel=2e-3)


@pytest.mark.parametrize(
    "doc",
    [
        {"georeference": {"crs": "EPSG:25832", "origin": [690000.0, 5336000.0]}},
        {"georeference": {"origin_lat": 48.25, "origin_lon": 11.65}},
        {"crs": {"type": "name", "properties": {"name": "EPSG:25832"}}},
    ],
)
def test_geojson_members_round_trip(doc: dict) -> None:
    ref = Georeference.from_geojson(doc)
    assert Georeference.from_geojson(ref.to_geojson()) == ref


def test_no_member_is_no_georeference() -> None:
    assert Georeference.from_geojson({"type": "FeatureCollection"}) is None


@pytest.mark.parametrize(
    ("doc", "message"),
    [
        ({"crs": {"type": "name", "properties": {"name": "EPSG:4326"}}}, "not projected"),
        ({"crs": {"type": "link"}}, "named CRS"),
        ({"crs": {"type": "name", "properties": {"name": "EPSG:999999"}}}, "unknown CRS"),
        ({"georeference": "EPSG:25832"}, "must be an object"),
        ({"georeference": {"crs": "EPSG:25832", "origin": [1.0]}}, "origin"),
        ({"georeference": {"origin_lat": 95.0, "origin_lon": 0.0}}, "latitude/longitude"),
        (
            {"georeference": {"crs": E6MINI_PROJ}},
            "cannot be transformed to WGS84",
        ),
    ],
)
def test_bad_georeference(doc: dict, message: str) -> None:
    with pytest.raises(InputError, match=message):
        Georeference.from_geojson(doc, source="m.geojson")


def test_utm_outside_its_latitudes() -> None:
    with pytest.raises(InputError, match="UTM latitudes"):
        Georeference.utm(85.0, 0.0)
