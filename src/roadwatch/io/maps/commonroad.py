"""CommonRoad scenario XML (``<commonRoad>``): its lanelet network as a lane map.

Read with the standard library's XML parser (only the lanelets, the location and the old
``speedLimit`` element are used; obstacles and planning problems are skipped). Per lanelet:

* centreline = vertex-wise mean of ``leftBound`` and ``rightBound`` (CommonRoad gives both bounds
  the same number of points, in the driving direction), width = the bounds' distance per vertex;
* kind from ``laneletType``: ``shoulder`` -> shoulder, ``accessRamp`` / ``exitRamp`` -> ramp,
  lanelets that are only ``sidewalk``, ``crosswalk``, ``bicycleLane`` or ``parking`` are dropped,
  everything else is a driving lane;
* ``successor`` links, and ``adjacentLeft`` / ``adjacentRight`` with ``drivingDir="same"``;
* ``speedLimit`` (CommonRoad 2018, m/s) becomes ``speed_limit`` in km/h; the speed signs of
  later versions are not read;
* ``location/geoTransformation`` with a ``geoReferenceSurface`` (PROJ string) and x/y
  translation (no rotation, scaling 1) becomes the georeference: projected = scenario x, y +
  translation.

Lanelets are chained along one-to-one successor links (:mod:`roadwatch.io.maps.pieces`); a lane
is named by its lanelet ids joined with ``-`` and lists them as ``lanelets``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from roadwatch.errors import InputError
from roadwatch.io.maps.pieces import Piece, centreline, lanes_from_pieces
from roadwatch.road.georef import Georeference
from roadwatch.road.lanes import LaneMap

#: laneletType values that make a lanelet a shoulder or a ramp.
SHOULDER_TYPES = frozenset({"shoulder"})
RAMP_TYPES = frozenset({"accessRamp", "exitRamp"})
#: laneletType values of lanes that are not for motor traffic (dropped unless another type says so).
DROPPED_TYPES = frozenset({"sidewalk", "crosswalk", "bicycleLane", "parking"})
#: m/s -> km/h.
MS_TO_KMH = 3.6


def read_commonroad(path: str | Path) -> LaneMap:
    """Read the lanelet network of a CommonRoad scenario as a :class:`LaneMap`."""
    source = str(path)
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as err:
        raise InputError(f"not well-formed CommonRoad XML ({err})", source=source) from None
    pieces = [p for elem in root.iter("lanelet") if (p := _piece(elem, source)) is not None]
    geo = root.find("location/geoTransformation")
    georef = None if geo is None else _georef(geo, source)
    return lanes_from_pieces(pieces, source=source, georef=georef)


def _piece(elem: ET.Element, source: str) -> Piece | None:
    lid = elem.get("id")
    if not lid:
        raise InputError("a lanelet has no id", source=source, field="lanelet")
    bounds = []
    for name in ("leftBound", "rightBound"):
        bound = elem.find(name)
        points = [] if bound is None else bound.findall("point")
        if len(points) < 2:
            raise InputError(
                f"lanelet {lid}: {name} missing or with fewer than two points",
                source=source,
                field=name,
            )
        bounds.append(
            np.column_stack([_numbers(bound, tag, len(points), lid, source) for tag in "xy"])
        )
    types = {(t.text or "").strip() for t in elem.findall("laneletType")}
    if types and types <= DROPPED_TYPES:
        return None
    kind = "shoulder" if types & SHOULDER_TYPES else "ramp" if types & RAMP_TYPES else "driving"
    xy, widths = centreline(*bounds)
    limit = elem.find("speedLimit")
    return Piece(
        piece_id=lid,
        ref=int(lid) if lid.isdigit() else lid,
        xy=xy,
        widths=widths,
        kind=kind,
        speed_limit=None if limit is None else round(float(limit.text) * MS_TO_KMH, 3),
        successors=tuple(s.get("ref") for s in elem.findall("successor") if s.get("ref")),
        left=_adjacent(elem, "adjacentLeft"),
        right=_adjacent(elem, "adjacentRight"),
    )


def _adjacent(elem: ET.Element, tag: str) -> str | None:
    adj = elem.find(tag)
    if adj is None or adj.get("drivingDir") != "same":
        return None
    return adj.get("ref")


def _numbers(bound: ET.Element, tag: str, n: int, lid: str, source: str) -> np.ndarray:
    """The ``tag`` coordinate (m) of the ``n`` points of a bound."""
    texts = [c.text for point in bound.iter("point") for c in point if c.tag == tag]
    try:
        values = np.array(texts, dtype=np.float64)
    except (TypeError, ValueError):
        values = np.full(n, np.nan)
    if len(values) != n or not np.isfinite(values).all():
        raise InputError(
            f"lanelet {lid}: a bound point has no numeric {tag}", source=source, field=tag
        )
    return values


def _georef(elem: ET.Element, source: str) -> Georeference | None:
    proj = (elem.findtext("geoReferenceSurface") or "").strip()
    if not proj:
        return None
    values = {
        k: float(elem.findtext(k) or default)
        for k, default in (
            ("xTranslation", 0.0),
            ("yTranslation", 0.0),
            ("zRotation", 0.0),
            ("scaling", 1.0),
        )
    }
    if values["zRotation"] != 0.0 or values["scaling"] != 1.0:
        raise InputError(
            "geoTransformation with a rotation or scaling is not supported",
            source=source,
            field="geoTransformation",
        )
    ref = Georeference(proj, values["xTranslation"], values["yTranslation"])
    ref.check(source=source)
    return ref
