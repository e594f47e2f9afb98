"""Where a site is on Earth: the transform between a lane map's metric frame and WGS84.

A site's metric frame is a projected CRS shifted by a false origin: ``easting = x + origin_x``,
``northing = y + origin_y`` (metres). Two ways to name it:

* ``crs`` an EPSG code or PROJ string of a metric CRS (for example ``"EPSG:25832"``, UTM 32N
  on ETRS89, the A9's) plus the false origin ``origin`` ``[x, y]`` in that CRS;
* ``origin_lat`` / ``origin_lon`` (degrees): a local tangent plane, x east and y north in metres
  from that point (a transverse Mercator centred on it, exact to millimetres over a site).

:meth:`Georeference.utm` is the UTM zone of a point with that point as the false origin (the
Lanelet2 ``UtmProjector`` convention). In a GeoJSON lane map the georeference is the top-level
``georeference`` member (either form above) or a named ``crs`` member (the 2008 GeoJSON form,
coordinates directly in that CRS): :meth:`Georeference.from_geojson`, :meth:`to_geojson`.

Transforms use pyproj (extra ``geo``); it is imported on first use only.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from roadwatch.errors import InputError

WGS84 = "EPSG:4326"
#: The top-level member of a GeoJSON lane map that holds the georeference.
GEOJSON_MEMBER = "georeference"


@dataclass(frozen=True)
class Georeference:
    """A metric site frame: ``crs`` (projected, metres) and the false origin (m) added to x, y."""

    crs: str
    origin_x: float = 0.0
    origin_y: float = 0.0

    @classmethod
    def local(cls, lat: float, lon: float) -> Georeference:
        """A local tangent plane at ``lat``, ``lon`` (degrees): x east, y north, metres."""
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            raise InputError(f"origin {lat}, {lon} is not a latitude/longitude in degrees")
        return cls(f"+proj=tmerc +lat_0={lat!r} +lon_0={lon!r} +k=1 +x_0=0 +y_0=0 +ellps=WGS84")

    @classmethod
    def utm(cls, lat: float, lon: float) -> Georeference:
        """The UTM zone (WGS84) holding ``lat``, ``lon`` (degrees), false origin at that point."""
        if not (-80.0 <= lat <= 84.0 and -180.0 <= lon <= 180.0):
            raise InputError(f"origin {lat}, {lon} is outside the UTM latitudes (-80..84 degrees)")
        zone = min(int((lon + 180.0) // 6.0) + 1, 60)
        ref = cls(f"EPSG:{32600 + zone if lat >= 0 else 32700 + zone}")
        x, y = ref.from_wgs84(lat, lon)
        return cls(ref.crs, float(x), float(y))

    @classmethod
    def from_geojson(
        cls, doc: Mapping[str, Any], *, source: str = "<memory>"
    ) -> Georeference | None:
        """The georeference of a GeoJSON document, or ``None`` when it names none.

        The ``georeference`` member wins over a ``crs`` member; a ``crs`` member must name a
        projected CRS (``{"type": "name", "properties": {"name": "EPSG:25832"}}``).
        """
        member = doc.get(GEOJSON_MEMBER)
        if member is not None:
            if not isinstance(member, Mapping):
                raise InputError("'georeference' must be an object", source=source, field="crs")
            return cls.from_mapping(member, source=source)
        crs = doc.get("crs")
        if crs is None:
            return None
        props = crs.get("properties") if isinstance(crs, Mapping) else None
        name = props.get("name") if isinstance(props, Mapping) else None
        if not isinstance(name, str) or not name.strip():
            raise InputError(
                "'crs' must be a named CRS {'type': 'name', 'properties': {'name': ...}}",
                source=source,
                field="crs",
            )
        ref = cls(name.strip())
        ref.check(source=source)
        return ref

    def to_geojson(self) -> dict[str, Any]:
        """Top-level GeoJSON members for this georeference (inverse of :meth:`from_geojson`)."""
        return {GEOJSON_MEMBER: self.to_mapping()}

    @classmethod
    def from_mapping(cls, doc: Mapping[str, Any], *, source: str = "<memory>") -> Georeference:
        """From ``{"crs": ..., "origin": [x, y]}`` or ``{"origin_lat": ..., "origin_lon": ...}``."""
        if "origin_lat" in doc or "origin_lon" in doc:
            lat, lon = (_number(doc, k, source) for k in ("origin_lat", "origin_lon"))
            try:
                return cls.local(lat, lon)
            except InputError as err:
                raise InputError(err.reason, source=source, field="origin_lat") from None
        crs = doc.get("crs")
        if not isinstance(crs, str) or not crs.strip():
            raise InputError(
                "georeference needs 'crs' (e.g. 'EPSG:25832') or 'origin_lat'/'origin_lon'",
                source=source,
                field="crs",
            )
        origin = doc.get("origin", [0.0, 0.0])
        if (
            not isinstance(origin, list | tuple)
            or len(origin) != 2
            or not all(isinstance(v, int | float) and math.isfinite(v) for v in origin)
        ):
            raise InputError("'origin' must be [x, y] in metres", source=source, field="origin")
        ref = cls(crs.strip(), float(origin[0]), float(origin[1]))
        ref.check(source=source)
        return ref

    def to_mapping(self) -> dict[str, Any]:
        """The inverse of :meth:`from_mapping` (the ``crs`` form)."""
        return {"crs": self.crs, "origin": [self.origin_x, self.origin_y]}

    def check(self, *, source: str = "<memory>") -> None:
        """Raise :class:`InputError` unless ``crs`` is a known, projected (metric) CRS that
        transforms to WGS84 here (a PROJ string needing a grid file that is absent does not)."""
        from pyproj import CRS
        from pyproj.exceptions import CRSError, ProjError

        try:
            crs = CRS.from_user_input(self.crs)
        except CRSError:
            raise InputError(f"unknown CRS {self.crs!r}", source=source, field="crs") from None
        if not crs.is_projected:
            raise InputError(
                f"CRS {self.crs!r} is not projected (metric); give a projected CRS or an origin",
                source=source,
                field="crs",
            )
        try:
            self._forward  # noqa: B018 - builds (and caches) the transformer
        except ProjError as err:
            raise InputError(
                f"CRS {self.crs!r} cannot be transformed to WGS84 ({err})",
                source=source,
                field="crs",
            ) from None

    @cached_property
    def _forward(self) -> Any:
        from pyproj import Transformer

        return Transformer.from_crs(self.crs, WGS84, always_xy=True)

    @cached_property
    def _inverse(self) -> Any:
        from pyproj import Transformer

        return Transformer.from_crs(WGS84, self.crs, always_xy=True)

    def to_wgs84(self, x: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
        """Map-frame ``x``, ``y`` (m; scalars or arrays) to ``(lat, lon)`` in degrees."""
        ex = np.asarray(x, dtype=np.float64) + self.origin_x
        ny = np.asarray(y, dtype=np.float64) + self.origin_y
        lon, lat = self._forward.transform(ex, ny)
        return np.asarray(lat), np.asarray(lon)

    def from_wgs84(self, lat: Any, lon: Any) -> tuple[np.ndarray, np.ndarray]:
        """``lat``, ``lon`` (degrees) to map-frame ``(x, y)`` in metres."""
        ex, ny = self._inverse.transform(
            np.asarray(lon, dtype=np.float64), np.asarray(lat, dtype=np.float64)
        )
        return np.asarray(ex) - self.origin_x, np.asarray(ny) - self.origin_y


def _number(doc: Mapping[str, Any], key: str, source: str) -> float:
    v = doc.get(key)
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise InputError(f"'{key}' must be a number (degrees)", source=source, field=key)
    return float(v)


#: Points per lane of :func:`lane_outlines` at most (a site's outline on a network map).
OUTLINE_POINTS = 48


def lane_outlines(
    lanes: Any, georef: Georeference, max_points: int = OUTLINE_POINTS
) -> list[list[list[float]]]:
    """Each lane's centre line of the map ``lanes`` (a :class:`~roadwatch.road.lanes.LaneMap`)
    in WGS84: ``[[lat, lon], ...]`` (degrees, 7 decimals), at most ``max_points`` points per
    lane (evenly picked, both ends kept): enough to draw a site on a network overview."""
    out = []
    for lane in lanes.lanes:
        xy = np.asarray(lane.xy, dtype=np.float64)
        if len(xy) > max_points:
            xy = xy[np.unique(np.linspace(0, len(xy) - 1, max_points).round().astype(int))]
        lat, lon = georef.to_wgs84(xy[:, 0], xy[:, 1])
        out.append(
            [[round(float(a), 7), round(float(b), 7)] for a, b in zip(lat, lon, strict=True)]
        )
    return out
