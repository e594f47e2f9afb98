"""OpenDRIVE ``.xodr`` maps through SUMO's ``netconvert`` (extra ``sim``).

``netconvert --opendrive-files MAP.xodr`` turns the road geometry (lines, arcs, spirals, cubic
polynomials, lane offsets and widths) into lane centrelines in the map's own coordinates
(``--offset.disable-normalization``; curves sampled every :data:`CURVE_RESOLUTION_M`). The SUMO
net is then read with the standard library's XML parser:

* every SUMO lane (including the short lanes inside junctions, which bridge the gaps between
  OpenDRIVE roads) is a lane piece, chained into lanes along one-to-one connections
  (:mod:`roadwatch.io.maps.pieces`); a lane is named by the ``ROAD_LANE`` id of its first
  OpenDRIVE piece (``53_-3``: road 53, lane -3) and lists them all as ``opendrive``;
* the OpenDRIVE lane type gives the kind (:data:`KIND_BY_TYPE`): ``driving`` -> driving,
  ``entry`` / ``exit`` / ``onRamp`` / ``offRamp`` / ``connectingRamp`` -> ramp, ``shoulder`` /
  ``stop`` (the hard shoulder) / ``restricted`` -> shoulder; other lanes (``border``,
  ``sidewalk``, ``biking``, ``parking``, ``median``, ``none``, …) are dropped. Lanes inside a
  junction take the kind and speed limit of the lane that leads into them;
* the width is SUMO's lane width (one value per lane section: a lane whose width varies within a
  section keeps netconvert's value); the speed limit (km/h) is the lane's ``<speed max>``, or
  the road type's, and none for a lane without either (netconvert would fill in a default);
* the header's ``<geoReference>`` (a PROJ string of a projected CRS; its vertical parameters
  ``+geoidgrids`` / ``+vunits`` dropped) and ``<offset x y>`` (no heading) become the
  georeference: projected = x, y + offset.
"""

from __future__ import annotations

import subprocess
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from roadwatch.errors import InputError
from roadwatch.io.maps.pieces import Piece, lanes_from_pieces
from roadwatch.road.georef import Georeference
from roadwatch.road.lanes import LaneMap

#: OpenDRIVE lane type (lower case) -> roadwatch lane kind; other types are dropped.
KIND_BY_TYPE: dict[str, str] = {
    "driving": "driving",
    "entry": "ramp",
    "exit": "ramp",
    "onramp": "ramp",
    "offramp": "ramp",
    "connectingramp": "ramp",
    "shoulder": "shoulder",
    "stop": "shoulder",
    "restricted": "shoulder",
}
#: PROJ parameters of the vertical datum, dropped from a header's geoReference.
VERTICAL_PROJ_PARAMS = ("+geoidgrids=", "+vunits=")
#: m: SUMO's lane width where the net gives none.
SUMO_DEFAULT_WIDTH_M = 3.2
#: m: netconvert samples curved geometry at this spacing.
CURVE_RESOLUTION_M = 1.0
#: Decimals netconvert writes coordinates with (0.1 mm).
NET_PRECISION = 4
#: s: wall-clock limit of one netconvert run.
NETCONVERT_TIMEOUT_S = 300.0
#: m/s -> km/h, rounded to 0.1 km/h (the net stores m/s to 0.01).
MS_TO_KMH = 3.6
SPEED_DECIMALS = 1


def read_opendrive(path: str | Path) -> LaneMap:
    """Read an OpenDRIVE map as a :class:`LaneMap` (module docstring)."""
    path = Path(path)
    source = str(path)
    georef, with_speed = _header_and_speeds(path)
    with tempfile.TemporaryDirectory(prefix="roadwatch-xodr-") as tmp:
        net = Path(tmp) / "net.net.xml"
        _netconvert(path, net)
        pieces = _pieces(net, source, with_speed)
    return lanes_from_pieces(
        pieces,
        source=source,
        lane_id=lambda chain: str(chain[0].ref),
        pieces_key="opendrive",
        georef=georef,
    )


def _netconvert(xodr: Path, net: Path) -> None:
    from roadwatch.sumo import SumoUnavailable, sumo_home

    try:
        binary = sumo_home() / "bin" / "netconvert"
    except SumoUnavailable as err:
        raise InputError(f"OpenDRIVE maps need SUMO's netconvert: {err}", source=xodr) from None
    cmd = [
        str(binary),
        "--opendrive-files", str(xodr),
        "--output-file", str(net),
        "--opendrive.import-all-lanes", "true",
        "--opendrive.internal-shapes", "true",
        "--opendrive.curve-resolution", str(CURVE_RESOLUTION_M),
        "--output.original-names", "true",
        "--offset.disable-normalization", "true",
        "--precision", str(NET_PRECISION),
        "--no-turnarounds", "true",
        "--no-warnings", "true",
        "--xml-validation", "never",
    ]  # fmt: skip
    done = subprocess.run(
        cmd, capture_output=True, text=True, check=False, timeout=NETCONVERT_TIMEOUT_S
    )
    if done.returncode != 0 or not net.is_file():
        lines = [ln[6:].strip() for ln in done.stderr.splitlines() if ln.startswith("Error")] or [
            done.stderr.strip().splitlines()[-1] if done.stderr.strip() else "no output"
        ]
        raise InputError(f"netconvert cannot read this OpenDRIVE map: {lines[0]}", source=xodr)


def _pieces(net: Path, source: str, with_speed: set[str]) -> list[Piece]:
    lanes: dict[str, dict] = {}
    edge_lanes: dict[str, list[str]] = {}
    links: dict[str, list[str]] = {}
    root = ET.parse(net).getroot()
    for edge in root.iter("edge"):
        ids = []
        for lane in edge.iter("lane"):
            origin = lane.find("param[@key='origId']")
            lanes[lane.get("id")] = {
                "shape": lane.get("shape"),
                "width": float(lane.get("width", SUMO_DEFAULT_WIDTH_M)),
                "speed": float(lane.get("speed")),
                "type": lane.get("type"),
                "ref": lane.get("id") if origin is None else origin.get("value"),
            }
            ids.append(lane.get("id"))
        edge_lanes[edge.get("id")] = ids
    for conn in root.iter("connection"):
        src = f"{conn.get('from')}_{conn.get('fromLane')}"
        links.setdefault(src, []).append(
            conn.get("via") or f"{conn.get('to')}_{conn.get('toLane')}"
        )
    kept = _kind_and_speed(lanes, links, with_speed)
    pieces = []
    for ids in edge_lanes.values():
        for k, lid in enumerate(ids):
            if lid not in kept:
                continue
            kind, limit = kept[lid]
            lane = lanes[lid]
            xy = np.array([[float(v) for v in p.split(",")[:2]] for p in lane["shape"].split()])
            pieces.append(
                Piece(
                    piece_id=lid,
                    ref=lane["ref"],
                    xy=xy,
                    widths=np.full(len(xy), lane["width"]),
                    kind=kind,
                    speed_limit=limit,
                    successors=tuple(links.get(lid, ())),
                    left=ids[k + 1] if k + 1 < len(ids) else None,
                    right=ids[k - 1] if k > 0 else None,
                )
            )
    if not pieces:
        raise InputError("OpenDRIVE map has no driving, ramp or shoulder lanes", source=source)
    return pieces


def _kind_and_speed(
    lanes: dict[str, dict], links: dict[str, list[str]], with_speed: set[str]
) -> dict[str, tuple[str, float | None]]:
    """(kind, km/h or None) of every kept lane; lanes inside junctions (SUMO ids ``:…``, no type)
    take their feeder's."""
    kept: dict[str, tuple[str, float | None]] = {}
    for lid, lane in lanes.items():
        kind = KIND_BY_TYPE.get((lane["type"] or "").lower())
        if kind is not None:
            given = lane["ref"] in with_speed
            kept[lid] = (kind, round(lane["speed"] * MS_TO_KMH, SPEED_DECIMALS) if given else None)
    frontier = list(kept)
    while frontier:
        nxt = []
        for lid in frontier:
            for dst in links.get(lid, ()):
                if dst.startswith(":") and dst in lanes and dst not in kept:
                    kept[dst] = kept[lid]
                    nxt.append(dst)
        frontier = nxt
    return kept


def _header_and_speeds(path: Path) -> tuple[Georeference | None, set[str]]:
    """The georeference of the header, and the ``ROAD_LANE`` ids that have a speed limit."""
    proj, offset = None, None
    with_speed: set[str] = set()
    try:
        for _, elem in ET.iterparse(path, events=("end",)):
            if elem.tag == "geoReference" and elem.text:
                proj = _horizontal(elem.text)
            elif elem.tag == "offset":
                offset = dict(elem.attrib)
            elif elem.tag == "road":
                road_speed = elem.find("type/speed") is not None
                for lane in elem.iterfind("lanes/laneSection/*/lane"):
                    if road_speed or lane.find("speed") is not None:
                        with_speed.add(f"{elem.get('id')}_{lane.get('id')}")
                elem.clear()
    except ET.ParseError as err:
        raise InputError(f"not well-formed OpenDRIVE XML ({err})", source=path) from None
    return _georef(path, proj, offset), with_speed


def _horizontal(proj: str) -> str | None:
    """The PROJ string without its vertical parameters (the lane map is 2D): a geoid grid
    named there need not be installed."""
    kept = [t for t in proj.split() if not t.startswith(VERTICAL_PROJ_PARAMS)]
    return " ".join(kept) or None


def _georef(path: Path, proj: str | None, offset: dict[str, str] | None) -> Georeference | None:
    if proj is None:
        return None
    ox = oy = 0.0
    if offset is not None:
        if float(offset.get("hdg", 0.0)) != 0.0:
            raise InputError(
                "header offset with a heading is not supported", source=path, field="offset"
            )
        ox, oy = float(offset.get("x", 0.0)), float(offset.get("y", 0.0))
    ref = Georeference(proj, ox, oy)
    ref.check(source=path)
    return ref
