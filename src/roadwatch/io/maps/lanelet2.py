"""Lanelet2 maps (OSM XML, ``<osm>``): lanelet relations as a lane map.

Read with the standard library's XML parser. Positions need a **projector**:

* ``origin=(lat, lon)``: Lanelet2's UTM projector: the UTM zone of the origin, x, y in metres
  from it (:meth:`~roadwatch.road.georef.Georeference.utm`, which also becomes the map's
  georeference; needs pyproj, extra ``geo``). The INTERACTION dataset's maps use origin 0, 0;
* without an origin, every node must carry the ``local_x`` / ``local_y`` tags (Autoware maps):
  they are the metric frame, and the map has no georeference.

Per lanelet relation (``type=lanelet``) with a ``left`` and a ``right`` way:

* the bounds are first made to run the same way (the right one is reversed where its start lies
  nearer the left one's end), then the **driving direction is the one in which the left bound
  lies on the left** (the way order is not the direction: ways are shared and drawn either way);
* centreline and widths from the bounds (:func:`~roadwatch.io.maps.pieces.centreline`);
* kind from ``subtype`` and the participants: ``emergency_lane`` -> shoulder; ``walkway``,
  ``shared_walkway``, ``crosswalk``, ``stairs``, ``bicycle_lane`` and lanelets closed to
  vehicles (``participant:vehicle=no``) are dropped; everything else is a driving lane (Lanelet2
  has no ramp subtype); a ``speed_limit`` tag (km/h) is kept;
* successors: lanelets whose oriented bounds start at the nodes where this one's end;
  left / right neighbour: the lanelet whose opposite bound is the same way, running the same way.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from roadwatch.errors import InputError
from roadwatch.io.maps.pieces import Piece, centreline, lanes_from_pieces
from roadwatch.road.georef import Georeference
from roadwatch.road.lanes import LaneMap

SHOULDER_SUBTYPES = frozenset({"emergency_lane"})
DROPPED_SUBTYPES = frozenset({"walkway", "shared_walkway", "crosswalk", "stairs", "bicycle_lane"})
_NUMBER = re.compile(r"[-+]?\d+(?:\.\d+)?")


def read_lanelet2(path: str | Path, *, origin: tuple[float, float] | None = None) -> LaneMap:
    """Read a Lanelet2 OSM map (module docstring); ``origin`` (lat, lon) picks the UTM projector."""
    source = str(path)
    nodes: dict[str, dict[str, str]] = {}
    ways: dict[str, list[str]] = {}
    relations: list[tuple[str, dict[str, str], dict[str, str]]] = []
    try:
        for _, elem in ET.iterparse(path, events=("end",)):
            if elem.tag == "node":
                attrs = dict(elem.attrib)
                attrs.update((t.get("k"), t.get("v")) for t in elem.findall("tag"))
                nodes[elem.get("id")] = attrs
                elem.clear()
            elif elem.tag == "way":
                ways[elem.get("id")] = [nd.get("ref") for nd in elem.findall("nd")]
                elem.clear()
            elif elem.tag == "relation":
                tags = {t.get("k"): t.get("v") for t in elem.findall("tag")}
                if tags.get("type") == "lanelet":
                    roles = {m.get("role"): m.get("ref") for m in elem.findall("member")}
                    relations.append((elem.get("id"), roles, tags))
                elem.clear()
    except ET.ParseError as err:
        raise InputError(f"not well-formed Lanelet2 OSM XML ({err})", source=source) from None
    if not relations:
        raise InputError("Lanelet2 map has no lanelets", source=source, field="relation")
    georef, position = _projector(nodes, origin, source)
    bounds = {}
    for rid, roles, tags in relations:
        if _dropped(tags):
            continue
        sides = []
        for role in ("left", "right"):
            way = ways.get(roles.get(role, ""))
            if way is None or len(way) < 2:
                raise InputError(
                    f"lanelet {rid}: no {role} bound (a way of at least two nodes)",
                    source=source,
                    field=role,
                )
            sides.append((roles[role], way))
        bounds[rid] = _oriented(sides, position, rid, source)
    pieces = _pieces(bounds, {rid: tags for rid, _, tags in relations})
    return lanes_from_pieces(
        pieces,
        source=source,
        lane_id=lambda chain: "-".join(p.piece_id for p in chain),
        pieces_key="lanelets",
        georef=georef,
    )


def _dropped(tags: dict[str, str]) -> bool:
    return tags.get("subtype") in DROPPED_SUBTYPES or tags.get("participant:vehicle") == "no"


def _projector(nodes: dict[str, dict[str, str]], origin: tuple[float, float] | None, source: str):
    if origin is not None:
        georef = Georeference.utm(*origin)

        def position(ids: list[str]) -> np.ndarray:
            lat = [_coord(nodes, i, "lat", source) for i in ids]
            lon = [_coord(nodes, i, "lon", source) for i in ids]
            x, y = georef.from_wgs84(lat, lon)
            return np.stack([x, y], axis=1)

        return georef, position
    if not nodes or not all("local_x" in n and "local_y" in n for n in nodes.values()):
        raise InputError(
            "Lanelet2 map needs a projector: give the UTM origin (--origin LAT,LON) or a map "
            "whose nodes carry local_x / local_y tags",
            source=source,
            field="origin",
        )

    def local(ids: list[str]) -> np.ndarray:
        return np.array(
            [[_coord(nodes, i, k, source) for k in ("local_x", "local_y")] for i in ids]
        )

    return None, local


def _coord(nodes: dict[str, dict[str, str]], node_id: str, key: str, source: str) -> float:
    node = nodes.get(node_id)
    if node is None:
        raise InputError(f"way refers to missing node {node_id}", source=source, field="nd")
    try:
        value = float(node.get(key, "nan"))
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise InputError(f"node {node_id}: {key} is not a number", source=source, field=key)
    return value


def _oriented(sides, position, rid: str, source: str):
    """((left way id, node ids, xy), (right ...)) oriented so that left lies on the left."""
    (lw, ln), (rw, rn) = sides
    left, right = position(ln), position(rn)
    same = np.hypot(*(left[0] - right[0])) + np.hypot(*(left[-1] - right[-1]))
    crossed = np.hypot(*(left[0] - right[-1])) + np.hypot(*(left[-1] - right[0]))
    if crossed < same:
        rn, right = rn[::-1], right[::-1]
    mid, _ = centreline(left, right)
    heading = mid[-1] - mid[0]
    offset = left.mean(axis=0) - right.mean(axis=0)
    if heading[0] * offset[1] - heading[1] * offset[0] < 0.0:  # left bound on the right: reverse
        ln, left, rn, right = ln[::-1], left[::-1], rn[::-1], right[::-1]
    if not np.isfinite(left).all() or not np.isfinite(right).all():
        raise InputError(f"lanelet {rid}: a bound has no position", source=source)
    return (lw, ln, left), (rw, rn, right)


def _pieces(bounds: dict, tags: dict[str, dict[str, str]]) -> list[Piece]:
    starts = {(lft[1][0], rgt[1][0]): rid for rid, (lft, rgt) in bounds.items()}
    # A way shared as one lanelet's left and another's right bound, drawn the same way round.
    by_right = {(rgt[0], rgt[1][0]): rid for rid, (_, rgt) in bounds.items()}
    by_left = {(lft[0], lft[1][0]): rid for rid, (lft, _) in bounds.items()}
    pieces = []
    for rid, (lft, rgt) in bounds.items():
        xy, widths = centreline(lft[2], rgt[2])
        nxt = starts.get((lft[1][-1], rgt[1][-1]))
        sub = tags[rid].get("subtype")
        limit = _NUMBER.match(tags[rid].get("speed_limit", "").strip())
        pieces.append(
            Piece(
                piece_id=rid,
                ref=int(rid) if rid.lstrip("-").isdigit() else rid,
                xy=xy,
                widths=widths,
                kind="shoulder" if sub in SHOULDER_SUBTYPES else "driving",
                speed_limit=float(limit.group()) if limit else None,
                successors=() if nxt is None else (nxt,),
                left=by_right.get((lft[0], lft[1][0])),
                right=by_left.get((rgt[0], rgt[1][0])),
            )
        )
    return pieces
