"""HD maps to roadwatch lane maps: the format by content, one module per format.

:func:`read_map` opens OpenDRIVE (``<OpenDRIVE>``), Lanelet2 OSM (``<osm>``), CommonRoad
(``<commonRoad>``) and GeoJSON (metric, contract section 2, or WGS84 degrees) and returns a
:class:`~roadwatch.road.lanes.LaneMap`; :data:`MAP_FORMATS` describes them (the ``roadwatch map``
help lists it). The format is chosen from the file's first bytes, never from its suffix.
"""

from __future__ import annotations

from pathlib import Path

from roadwatch.errors import InputError
from roadwatch.road.lanes import LaneMap

#: Bytes read from the head of a file to tell its format.
SNIFF_BYTES = 4096
#: Format name -> what it is and how it is read.
MAP_FORMATS: dict[str, str] = {
    "opendrive": "OpenDRIVE .xodr (through SUMO netconvert, extra 'sim')",
    "lanelet2": "Lanelet2 .osm (needs a projector: --origin LAT,LON for UTM, or local x/y tags)",
    "commonroad": "CommonRoad scenario .xml (its lanelet network)",
    "geojson": "GeoJSON lane map, metric (contract section 2) or WGS84 degrees (projected)",
}
_XML_ROOTS = {"opendrive": "opendrive", "osm": "lanelet2", "commonroad": "commonroad"}


def sniff_map(path: str | Path) -> str:
    """The format of a map file (a key of :data:`MAP_FORMATS`), told from its content."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            head = fh.read(SNIFF_BYTES)
    except OSError as err:
        raise InputError(f"cannot read map ({err.strerror})", source=path) from None
    text = head.decode("utf-8", errors="replace").lstrip("\ufeff \t\r\n")
    if not text:
        raise InputError("map file is empty", source=path)
    if text.startswith("{"):
        return "geojson"
    if text.startswith("<"):
        root = _xml_root(text)
        if root in _XML_ROOTS:
            return _XML_ROOTS[root]
        raise InputError(
            f"XML root <{root}> is not a map format roadwatch reads ({', '.join(MAP_FORMATS)})",
            source=path,
        )
    raise InputError(f"not a map format roadwatch reads ({', '.join(MAP_FORMATS)})", source=path)


def _xml_root(text: str) -> str:
    pos = 0
    while True:
        start = text.find("<", pos)
        if start < 0:
            return ""
        if text.startswith(("<?", "<!"), start):
            end = (
                text.find("-->", start) + 3
                if text.startswith("<!--", start)
                else text.find(">", start) + 1
            )
            if end <= 0:
                return ""
            pos = end
            continue
        name = text[start + 1 :].split(None, 1)[0].split(">", 1)[0].split("/", 1)[0]
        return name.lower()


def read_map(
    path: str | Path,
    *,
    origin: tuple[float, float] | None = None,
    crs: str | None = None,
) -> LaneMap:
    """Read any supported map as a :class:`LaneMap` in a metric frame.

    ``origin`` (lat, lon degrees) is the Lanelet2 UTM projector's origin; for a WGS84 GeoJSON it
    is the tangent-plane origin (default: the map's centre), or with ``crs`` (a projected CRS)
    the false origin is that point's position in it.
    """
    fmt = sniff_map(path)
    if fmt == "opendrive":
        from roadwatch.io.maps.opendrive import read_opendrive

        return read_opendrive(path)
    if fmt == "commonroad":
        from roadwatch.io.maps.commonroad import read_commonroad

        return read_commonroad(path)
    if fmt == "lanelet2":
        from roadwatch.io.maps.lanelet2 import read_lanelet2

        return read_lanelet2(path, origin=origin)
    from roadwatch.io.maps.wgs84 import read_geojson_map

    return read_geojson_map(path, origin=origin, crs=crs)


__all__ = ["MAP_FORMATS", "read_map", "sniff_map"]
