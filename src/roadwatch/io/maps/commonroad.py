"""CommonRoad scenario XML (``<commonRoad>``): its lanelet network as a lane map.

Read with the standard library's XML parser (only the lanelets, the location and the old
``speedLimit`` element are used; obstacles and planning problems are skipped). Per lanelet:

* centreline = vertex-wise mean of ``leftBound`` and ``rightBound`` (CommonRoad gives both bounds
  the same number of points, in the driving direction), width = the bounds' distance per vertex;
* kind from ``laneletType``: ``shoulder`` -> shoulder, ``accessRamp`` / ``exitRamp`` -> ramp,
  lanelets that are only ``sidewalk``, ``crosswalk``, ``bicycleLane`` or ``parking`` are dropped,
  everything else is a driving lane;
* ``successor`` links, and ``adjacentLeft`` / ``adjacentRight`` with ``drivingDir="same"``;
* the speed limit (km/h) is the lowest of the lanelet's ``speedLimit`` (CommonRoad 2018) and
  the maximum-speed signs it references (``trafficSignRef`` to a ``trafficSign`` whose element
  has a :data:`MAX_SPEED_SIGNS` id; its ``additionalValue``), all in m/s;
* ``location/geoTransformation`` with a ``geoReferenceSurface`` (PROJ string) and x/y
  translation (no rotation, scaling 1) becomes the georeference: projected = scenario x, y +
  translation.

Lanelets are chained along one-to-one successor links (:mod:`roadwatch.io.maps.pieces`); a lane
is named by its lanelet ids joined with ``-`` and lists them as ``lanelets``.
"""

from __future__ import annotations

import math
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
SPEED_DECIMALS = 1
#: Traffic sign ids of a maximum speed (Germany and the ZAM scenarios 274, USA R2-1).
MAX_SPEED_SIGNS = frozenset({"274", "R2-1"})


def read_commonroad(path: str | Path) -> LaneMap:
    """Read the lanelet network of a CommonRoad scenario as a :class:`LaneMap`."""
    source = str(path)
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as err:
        raise InputError(f"not well-formed CommonRoad XML ({err})", source=source) from None
    signs = _speed_signs(root, source)
    pieces = [
        p for elem in network_lanelets(root) if (p := _piece(elem, signs, source)) is not None
    ]
    geo = root.find("location/geoTransformation")
    georef = None if geo is None else _georef(geo, source)
    return lanes_from_pieces(pieces, source=source, georef=georef)


def network_lanelets(root: ET.Element) -> list[ET.Element]:
    """The lanelet network's ``<lanelet>`` elements: children of ``<commonRoad>`` (or of a
    ``<laneletNetwork>`` wrapper), never the ``<lanelet ref="..."/>`` references of planning
    problems' goal regions."""
    return [*root.findall("lanelet"), *root.findall("laneletNetwork/lanelet")]


def _speed_signs(root: ET.Element, source: str) -> dict[str, float]:
    """Traffic sign id -> the maximum speed it shows (m/s)."""
    out: dict[str, float] = {}
    for sign in root.iter("trafficSign"):
        for element in sign.iter("trafficSignElement"):
            if (element.findtext("trafficSignID") or "").strip() in MAX_SPEED_SIGNS:
                value = _speed(
                    element.findtext("additionalValue"), f"trafficSign {sign.get('id')}", source
                )
                out[sign.get("id")] = min(value, out.get(sign.get("id"), value))
    return out


def _speed(text: str | None, where: str, source: str) -> float:
    try:
        value = float(text)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        value = math.nan
    if not (math.isfinite(value) and value > 0.0):
        raise InputError(f"{where}: speed {text!r} is not a positive number (m/s)", source=source)
    return value


def _piece(elem: ET.Element, signs: dict[str, float], source: str) -> Piece | None:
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
    limits = [signs[r.get("ref")] for r in elem.iter("trafficSignRef") if r.get("ref") in signs]
    if elem.find("speedLimit") is not None:
        limits.append(_speed(elem.findtext("speedLimit"), f"lanelet {lid}", source))
    return Piece(
        piece_id=lid,
        ref=int(lid) if lid.isdigit() else lid,
        xy=xy,
        widths=widths,
        kind=kind,
        speed_limit=round(min(limits) * MS_TO_KMH, SPEED_DECIMALS) if limits else None,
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
