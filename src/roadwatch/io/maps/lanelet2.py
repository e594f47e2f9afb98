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
  ``shared_walkway``, ``crosswalk``, ``stairs``, ``bicycle_lane``, ``rail`` and lanelets closed to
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
from roadwatch.io.maps.pieces import Piece, centreline, lanes_from_pieces, paired
from roadwatch.road.georef import Georeference
from roadwatch.road.lanes import LaneMap

SHOULDER_SUBTYPES = frozenset({"emergency_lane"})
DROPPED_SUBTYPES = frozenset(
    {"walkway", "shared_walkway", "crosswalk", "stairs", "bicycle_lane", "rail"}
)
_NUMBER = re.compile(r"[-+]?\d+(?:\.\d+)?")


def read_lanelet2(path: str | Path, *, origin: tuple[float, float] | None = None) -> LaneMap:
    """Read a Lanelet2 OSM map (module docstring); ``origin`` (lat, lon) picks the UTM projector."""
    source = str(path)
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as err:
        raise InputError(f"not well-formed Lanelet2 OSM XML ({err})", source=source) from None
    ways = {w.get("id"): [nd.get("ref") for nd in w.iter("nd")] for w in root.iter("way")}
    relations = []
    for rel in root.iter("relation"):
        tags = {t.get("k"): t.get("v") for t in rel.iter("tag")}
        if tags.get("type") == "lanelet":
            roles = {m.get("role"): m.get("ref") for m in rel.iter("member")}
            relations.append((rel.get("id"), roles, tags))
    if not relations:
        raise InputError("Lanelet2 map has no lanelets", source=source, field="relation")
    georef, position = _projector(root, origin, source)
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
    return lanes_from_pieces(pieces, source=source, georef=georef)


def _dropped(tags: dict[str, str]) -> bool:
    return tags.get("subtype") in DROPPED_SUBTYPES or tags.get("participant:vehicle") == "no"


def _projector(root: ET.Element, origin: tuple[float, float] | None, source: str):
    """The georeference (or None) and a function: node ids -> (n, 2) positions in m."""
    keys = ("lat", "lon") if origin is not None else ("local_x", "local_y")
    ids, first, second = [], [], []
    for node in root.iter("node"):
        values = node.attrib if origin is not None else {t.get("k"): t.get("v") for t in node}
        ids.append(node.get("id"))
        first.append(values.get(keys[0]))
        second.append(values.get(keys[1]))
    if origin is None and (not ids or None in first or None in second):
        raise InputError(
            "Lanelet2 map needs a projector: give the UTM origin (--origin LAT,LON) or a map "
            "whose nodes carry local_x / local_y tags",
            source=source,
            field="origin",
        )
    coords = np.array(
        [_numbers(v, ids, k, source) for v, k in zip((first, second), keys, strict=True)]
    )
    georef = None
    if origin is not None:
        georef = Georeference.utm(*origin)
        coords = np.array(georef.from_wgs84(coords[0], coords[1]))
    xy = coords.T
    index = {nid: k for k, nid in enumerate(ids)}

    def position(node_ids: list[str]) -> np.ndarray:
        try:
            return xy[[index[n] for n in node_ids]]
        except KeyError as err:
            raise InputError(
                f"way refers to missing node {err.args[0]}", source=source, field="nd"
            ) from None

    return georef, position


def _numbers(texts: list[str | None], ids: list[str], key: str, source: str) -> np.ndarray:
    """Node coordinates as floats; the first that is not a number is an error naming its node."""
    try:
        out = np.array(texts, dtype=np.float64)
        if np.isfinite(out).all():
            return out
    except (TypeError, ValueError):
        out = np.empty(len(texts))
    for k, text in enumerate(texts):
        try:
            out[k] = float(text)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            out[k] = math.nan
        if not math.isfinite(out[k]):
            raise InputError(f"node {ids[k]}: {key} is not a number", source=source, field=key)
    return out


def _oriented(sides, position, rid: str, source: str):
    """((left way id, node ids, xy), (right ...)) oriented so that left lies on the left."""
    (lw, ln), (rw, rn) = sides
    left, right = position(ln), position(rn)
    same = np.hypot(*(left[0] - right[0])) + np.hypot(*(left[-1] - right[-1]))
    crossed = np.hypot(*(left[0] - right[-1])) + np.hypot(*(left[-1] - right[0]))
    if crossed < same:
        rn, right = rn[::-1], right[::-1]
    pl, pr = paired(left, right)
    step = np.diff((pl + pr) / 2.0, axis=0)  # along the centreline
    across = (pl[1:] + pl[:-1] - pr[1:] - pr[:-1]) / 2.0  # from the right bound to the left
    if np.sum(step[:, 0] * across[:, 1] - step[:, 1] * across[:, 0]) < 0.0:  # left is on the right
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
