"""GeoJSON lane maps: metric ones as they are, WGS84 ones (degrees) projected to metres.

A GeoJSON map is in **degrees** when its ``crs`` member names a geographic CRS (``EPSG:4326``,
``urn:ogc:def:crs:OGC:1.3:CRS84``), or when it has neither a ``crs`` nor a ``georeference``
member and every coordinate is a longitude / latitude with the whole map inside
:data:`DEGREE_EXTENT_MAX` degrees (a metric map of lanes is never that small). Coordinates are
``[lon, lat]`` (GeoJSON order). The projection:

* ``crs`` given (a projected CRS, e.g. ``EPSG:25832``): x, y in it, less the false origin
  ``origin`` (lat, lon) projected (none: no false origin);
* otherwise a local tangent plane at ``origin`` (lat, lon), by default the centre of the map's
  bounding box (rounded to :data:`ORIGIN_DECIMALS` decimals).

The lane properties are those of contract section 2; the result carries the georeference.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from roadwatch.errors import InputError
from roadwatch.io.jsonfile import load_json
from roadwatch.io.lanes import lanes_from_geojson
from roadwatch.road.georef import GEOJSON_MEMBER, Georeference
from roadwatch.road.lanes import LaneMap

#: degrees: a map without a CRS whose coordinates all fit in this extent is read as WGS84.
DEGREE_EXTENT_MAX = 1.0
#: Decimals of the default tangent-plane origin (1e-6 degrees, about 0.1 m).
ORIGIN_DECIMALS = 6


def read_geojson_map(
    path: str | Path,
    *,
    origin: tuple[float, float] | None = None,
    crs: str | None = None,
) -> LaneMap:
    """A GeoJSON lane map in metres; WGS84 degrees are projected (module docstring)."""
    source = str(path)
    doc = load_json(path, "lane map")
    lines = _lines(doc)
    if not _in_degrees(doc, lines, source):
        if crs is not None or origin is not None:
            raise InputError(
                "the map is already metric; --crs / --origin apply to WGS84 maps only",
                source=source,
                field="crs",
            )
        return lanes_from_geojson(doc, source=source)
    lonlat = np.concatenate([np.asarray(c, dtype=np.float64)[:, :2] for c in lines])
    if crs is not None:
        georef = Georeference(crs)
        georef.check(source=source)
        if origin is not None:
            ex, ny = georef.from_wgs84(*origin)
            georef = Georeference(crs, float(ex), float(ny))
    else:
        if origin is None:
            lo, hi = lonlat.min(axis=0), lonlat.max(axis=0)
            centre = np.round((lo + hi) / 2.0, ORIGIN_DECIMALS)
            origin = (float(centre[1]), float(centre[0]))
        georef = Georeference.local(*origin)
    for coords in lines:
        arr = np.asarray(coords, dtype=np.float64)
        x, y = georef.from_wgs84(arr[:, 1], arr[:, 0])
        coords[:] = np.stack([x, y], axis=1).tolist()
    doc = {k: v for k, v in doc.items() if k != "crs"}
    doc[GEOJSON_MEMBER] = georef.to_mapping()
    return lanes_from_geojson(doc, source=source)


def _lines(doc: Any) -> list[list]:
    """The coordinate lists of well-formed LineString features (others are left to the reader)."""
    out = []
    features = doc.get("features") if isinstance(doc, dict) else None
    for f in features if isinstance(features, list) else []:
        geom = f.get("geometry") if isinstance(f, dict) else None
        coords = geom.get("coordinates") if isinstance(geom, dict) else None
        if (
            isinstance(coords, list)
            and coords
            and all(
                isinstance(p, list)
                and len(p) >= 2
                and all(isinstance(v, int | float) and not isinstance(v, bool) for v in p)
                for p in coords
            )
        ):
            out.append(coords)
    return out


def _in_degrees(doc: Any, lines: list[list], source: str) -> bool:
    if not isinstance(doc, dict) or doc.get(GEOJSON_MEMBER) is not None:
        return False
    crs = doc.get("crs")
    if crs is not None:
        name = (crs.get("properties") or {}).get("name") if isinstance(crs, dict) else None
        if not isinstance(name, str):
            return False  # the reader reports the malformed member
        from pyproj import CRS
        from pyproj.exceptions import CRSError

        try:
            return bool(CRS.from_user_input(name).is_geographic)
        except CRSError:
            raise InputError(f"unknown CRS {name!r}", source=source, field="crs") from None
    if not lines:
        return False
    pts = np.concatenate([np.asarray(c, dtype=np.float64)[:, :2] for c in lines])
    if not np.isfinite(pts).all():
        return False
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    inside = lo[0] >= -180.0 and hi[0] <= 180.0 and lo[1] >= -90.0 and hi[1] <= 90.0
    return bool(inside and (hi - lo).max() <= DEGREE_EXTENT_MAX)
