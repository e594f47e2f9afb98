"""Lane maps as GeoJSON (contract section 2): read and write a :class:`~roadwatch.road.lanes.LaneMap`.

A ``FeatureCollection`` of ``LineString`` features, one per lane, in the metric map frame; the
properties ``lane_id`` (required, string or integer; kept as a string), ``width`` (required, m),
``kind`` (``driving`` default, ``shoulder``, ``ramp``), ``road`` (default
:data:`~roadwatch.road.lanes.DEFAULT_ROAD`) and ``speed_limit`` (km/h, optional). Other
properties are kept in ``Lane.extras`` and written back. Optional topology: ``successors`` (list of
lane ids), ``left`` / ``right`` (the adjacent lane id running the same way). The collection may
carry its georeference (a ``georeference`` member or a named projected ``crs`` member, see
:class:`~roadwatch.road.georef.Georeference`); a ``crs`` naming a geographic (degree) CRS is an
error. Errors are :class:`InputError` naming the
file, the property and the 0-based feature index (as ``row``; the message says ``features[i]``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import orjson

from roadwatch.errors import InputError
from roadwatch.io.atomic import atomic_path
from roadwatch.io.jsonfile import load_json
from roadwatch.road.georef import Georeference
from roadwatch.road.lanes import DEFAULT_KIND, DEFAULT_ROAD, Lane, LaneMap

#: Properties that map to :class:`Lane` fields; everything else goes to ``Lane.extras``.
LANE_PROPERTIES: tuple[str, ...] = (
    "lane_id",
    "width",
    "kind",
    "road",
    "speed_limit",
    "successors",
    "left",
    "right",
)


def read_lanes(path: str | Path) -> LaneMap:
    """Read a GeoJSON lane map (contract section 2) into a :class:`LaneMap`."""
    return lanes_from_geojson(load_json(path, "lane map"), source=str(path))


def lanes_from_geojson(doc: Any, *, source: str = "<memory>") -> LaneMap:
    """Build a :class:`LaneMap` from a parsed GeoJSON ``FeatureCollection``."""
    if not isinstance(doc, dict) or doc.get("type") != "FeatureCollection":
        got = doc.get("type") if isinstance(doc, dict) else type(doc).__name__
        raise InputError(
            f"lane map must be a GeoJSON FeatureCollection, got {got!r}",
            source=source,
            field="type",
        )
    features = doc.get("features")
    if not isinstance(features, list):
        raise InputError("'features' must be a list", source=source, field="features")
    if not features:
        raise InputError("lane map has no features (no lanes)", source=source, field="features")
    georef = Georeference.from_geojson(doc, source=source)
    lanes = [_lane_from_feature(f, i, source) for i, f in enumerate(features)]
    try:
        return LaneMap(lanes, georef=georef)
    except InputError as err:
        raise _located(err, source, err.row) from None


def _located(err: InputError, source: str, row: int | None) -> InputError:
    reason = f"features[{row}]: {err.reason}" if row is not None else err.reason
    return InputError(reason, source=source, field=err.field, row=row)


def _lane_from_feature(feature: Any, i: int, source: str) -> Lane:
    def fail(message: str, field: str) -> InputError:
        return InputError(f"features[{i}]: {message}", source=source, field=field, row=i)

    if not isinstance(feature, dict) or feature.get("type") != "Feature":
        raise fail("not a GeoJSON Feature", "type")
    geometry = feature.get("geometry")
    if not isinstance(geometry, dict):
        raise fail("geometry missing", "geometry")
    if geometry.get("type") != "LineString":
        raise fail(
            f"geometry must be a LineString (the lane centreline), got {geometry.get('type')!r}",
            "geometry",
        )
    coords = geometry.get("coordinates")
    if not isinstance(coords, list) or not all(
        isinstance(p, list)
        and len(p) >= 2
        and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in p)
        for p in coords
    ):
        raise fail("coordinates must be a list of [x, y] number pairs", "geometry")
    props = feature.get("properties")
    if props is None:
        props = {}
    if not isinstance(props, dict):
        raise fail("properties must be an object", "properties")
    if props.get("lane_id") is None:
        raise fail("lane_id missing", "lane_id")
    if props.get("width") is None:
        raise fail("width missing", "width")
    kind = props.get("kind")
    road = props.get("road")
    successors = props.get("successors", [])
    if not isinstance(successors, list):
        raise fail("successors must be a list of lane ids", "successors")
    try:
        return Lane(
            lane_id=props["lane_id"],
            width=props["width"],
            kind=DEFAULT_KIND if kind is None else kind,
            road=DEFAULT_ROAD if road is None else road,
            speed_limit=props.get("speed_limit"),
            xy=[p[:2] for p in coords],
            successors=tuple(successors),
            left=props.get("left"),
            right=props.get("right"),
            extras={k: v for k, v in props.items() if k not in LANE_PROPERTIES},
        )
    except InputError as err:
        raise _located(err, source, i) from None


def lanes_to_geojson(lane_map: LaneMap) -> dict[str, Any]:
    """The GeoJSON ``FeatureCollection`` of a lane map (``speed_limit``, topology and the
    georeference omitted where none)."""
    features = []
    for lane in lane_map:
        props: dict[str, Any] = {
            "lane_id": lane.lane_id,
            "width": lane.width,
            "kind": lane.kind,
            "road": lane.road,
        }
        if lane.speed_limit is not None:
            props["speed_limit"] = lane.speed_limit
        if lane.successors:
            props["successors"] = list(lane.successors)
        for side in ("left", "right"):
            if getattr(lane, side) is not None:
                props[side] = getattr(lane, side)
        props.update((k, v) for k, v in lane.extras.items() if k not in LANE_PROPERTIES)
        features.append(
            {
                "type": "Feature",
                "properties": props,
                "geometry": {"type": "LineString", "coordinates": lane.xy.tolist()},
            }
        )
    doc: dict[str, Any] = {"type": "FeatureCollection"}
    if lane_map.georef is not None:
        doc.update(lane_map.georef.to_geojson())
    doc["features"] = features
    return doc


def write_lanes(lane_map: LaneMap, path: str | Path) -> Path:
    """Write a lane map as GeoJSON, atomically; :func:`read_lanes` gives back the same map."""
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_bytes(orjson.dumps(lanes_to_geojson(lane_map), option=orjson.OPT_INDENT_2))
    return path
