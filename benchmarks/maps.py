"""Map conversion speed: a 10 km motorway as OpenDRIVE, CommonRoad and Lanelet2 -> lane map.

The road: both carriageways, each three 3.75 m driving lanes and a 3.5 m hard shoulder, along a
gentle S-curve (amplitude 300 m, wavelength 5 km), 10 km long. As OpenDRIVE it is built with
SUMO's netconvert from plain XML (ten 1 km edges, a vertex every 2 m) and exported with
``--opendrive-output``; as CommonRoad and Lanelet2 it is written here, one lanelet per lane and
100 m (800 lanelets, bounds with a vertex every 2 m; Lanelet2 in UTM with an origin). Each
conversion is :func:`roadwatch.io.maps.read_map` (netconvert included for OpenDRIVE) plus
writing the GeoJSON; the target is at most 5 s.

Run: ``.venv/bin/python benchmarks/maps.py [--repeat K]``. Prints the best of K runs per format,
the lanes and lanelets/pieces, and the ratio to the 5 s target.
"""

from __future__ import annotations

import argparse
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from roadwatch.io.lanes import write_lanes
from roadwatch.io.maps import read_map
from roadwatch.road.georef import Georeference
from roadwatch.sumo import sumo_home

LENGTH_M = 10_000.0
EDGE_M = 1000.0
LANELET_M = 100.0
VERTEX_M = 2.0
AMPLITUDE_M = 300.0
WAVELENGTH_M = 5000.0
N_LANES = 3
LANE_M = 3.75
SHOULDER_M = 3.5
TARGET_S = 5.0
ORIGIN = (48.25, 11.65)


def reference(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points (n, 2) and unit left normals of the median line at parameter ``s`` (m along x)."""
    k = 2 * np.pi / WAVELENGTH_M
    xy = np.column_stack([s, AMPLITUDE_M * np.sin(k * s)])
    tangent = np.column_stack([np.ones_like(s), AMPLITUDE_M * k * np.cos(k * s)])
    tangent /= np.linalg.norm(tangent, axis=1)[:, None]
    return xy, np.column_stack([-tangent[:, 1], tangent[:, 0]])


def edges_offsets() -> list[float]:
    """Lateral offsets (m, right of the median) of the lane edges of one carriageway."""
    return [k * LANE_M for k in range(N_LANES + 1)] + [N_LANES * LANE_M + SHOULDER_M]


def opendrive(folder: Path) -> Path:
    netconvert = str(sumo_home() / "bin" / "netconvert")
    cuts = np.arange(0.0, LENGTH_M + 1.0, EDGE_M)
    pts, _ = reference(cuts)
    nodes = "".join(f'<node id="n{i}" x="{x:.4f}" y="{y:.4f}"/>' for i, (x, y) in enumerate(pts))
    lanes = '<lane index="0" allow="emergency authority" width="3.5"/>' + "".join(
        f'<lane index="{k}" width="{LANE_M}"/>' for k in range(1, N_LANES + 1)
    )
    edges = []
    for i in range(len(cuts) - 1):
        s = np.arange(cuts[i], cuts[i + 1] + 0.5, VERTEX_M)
        xy, _ = reference(s)
        for tag, line, a, b in (("f", xy, i, i + 1), ("r", xy[::-1], i + 1, i)):
            shape = " ".join(f"{x:.4f},{y:.4f}" for x, y in line)
            edges.append(
                f'<edge id="{tag}{i}" from="n{a}" to="n{b}" numLanes="{N_LANES + 1}" '
                f'speed="36.11" spreadType="right" shape="{shape}">{lanes}</edge>'
            )
    (folder / "m.nod.xml").write_text(f"<nodes>{nodes}</nodes>")
    (folder / "m.edg.xml").write_text(f"<edges>{''.join(edges)}</edges>")
    net, xodr = folder / "m.net.xml", folder / "motorway.xodr"
    common = ["--no-warnings", "true", "--precision", "4", "--no-turnarounds", "true"]
    subprocess.run(
        [netconvert, "-n", folder / "m.nod.xml", "-e", folder / "m.edg.xml", "-o", net,
         "--offset.disable-normalization", "true", *common],
        check=True, capture_output=True,
    )  # fmt: skip
    subprocess.run([netconvert, "-s", net, "--opendrive-output", xodr, *common], check=True)
    return xodr


def lanelet_bounds() -> list[tuple[str, int, list[np.ndarray]]]:
    """Per carriageway side and lane: the lane-edge polylines of each 100 m lanelet, in the
    direction of travel, as (side, lane index, [edge k polyline for every k])."""
    out = []
    cuts = np.arange(0.0, LENGTH_M + 1.0, LANELET_M)
    for i in range(len(cuts) - 1):
        s = np.arange(cuts[i], cuts[i + 1] + 0.5, VERTEX_M)
        xy, left = reference(s)
        for side, sign in (("f", -1.0), ("r", 1.0)):  # forward lanes right of the median
            lines = [xy + sign * off * left for off in edges_offsets()]
            if side == "r":
                lines = [line[::-1] for line in lines]
            out.append((side, i, lines))
    return out


def commonroad(folder: Path) -> Path:
    def points(line: np.ndarray) -> str:
        return "".join(f"<point><x>{x:.4f}</x><y>{y:.4f}</y></point>" for x, y in line)

    parts, n_cut = [], int(LENGTH_M / LANELET_M)
    for side, i, lines in lanelet_bounds():
        for k in range(N_LANES + 1):  # k = 0 inner lane ... N_LANES shoulder
            lid = ((0 if side == "f" else 1) * (N_LANES + 1) + k) * 1000 + i + 1
            nxt = i + 1 if side == "f" else i - 1
            succ = f'<successor ref="{lid - i - 1 + nxt + 1}"/>' if 0 <= nxt < n_cut else ""
            kind = "<laneletType>shoulder</laneletType>" if k == N_LANES else ""
            adj = f'<adjacentLeft ref="{lid - 1000}" drivingDir="same"/>' if k else ""
            if k < N_LANES:
                adj += f'<adjacentRight ref="{lid + 1000}" drivingDir="same"/>'
            parts.append(
                f'<lanelet id="{lid}"><leftBound>{points(lines[k])}</leftBound>'
                f"<rightBound>{points(lines[k + 1])}</rightBound>{succ}{adj}{kind}</lanelet>"
            )
    path = folder / "motorway.xml"
    path.write_text(f'<commonRoad commonRoadVersion="2020a">{"".join(parts)}</commonRoad>')
    return path


def lanelet2(folder: Path) -> Path:
    ref = Georeference.utm(*ORIGIN)
    nodes, ways, rels = [], [], []
    node_ids: dict[tuple[float, float], int] = {}
    way_ids: dict[tuple[str, int, int], int] = {}

    def node(x: float, y: float) -> int:
        key = (round(x, 4), round(y, 4))
        if key not in node_ids:
            node_ids[key] = len(node_ids) + 1
            lat, lon = ref.to_wgs84(x, y)
            nodes.append(f'<node id="{node_ids[key]}" lat="{lat:.10f}" lon="{lon:.10f}"/>')
        return node_ids[key]

    for side, i, lines in lanelet_bounds():
        for k, line in enumerate(lines):
            wid = way_ids[(side, i, k)] = 10_000_000 + len(way_ids)
            refs = "".join(f'<nd ref="{node(x, y)}"/>' for x, y in line)
            ways.append(f'<way id="{wid}">{refs}<tag k="type" v="line_thin"/></way>')
        for k in range(N_LANES + 1):
            sub = "emergency_lane" if k == N_LANES else "highway"
            rels.append(
                f'<relation id="{len(rels) + 1}">'
                f'<member type="way" role="left" ref="{way_ids[(side, i, k)]}"/>'
                f'<member type="way" role="right" ref="{way_ids[(side, i, k + 1)]}"/>'
                f'<tag k="type" v="lanelet"/><tag k="subtype" v="{sub}"/></relation>'
            )
    path = folder / "motorway.osm"
    path.write_text(f"<osm version='0.6'>{''.join(nodes + ways + rels)}</osm>")
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        inputs = {
            "opendrive": (opendrive(folder), None),
            "commonroad": (commonroad(folder), None),
            "lanelet2": (lanelet2(folder), ORIGIN),
        }
        print(
            f"10 km motorway, both directions, {N_LANES} lanes + shoulder each; target {TARGET_S} s"
        )
        for name, (path, origin) in inputs.items():
            best = np.inf
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                lane_map = read_map(path, origin=origin)
                write_lanes(lane_map, folder / f"{name}.geojson")
                best = min(best, time.perf_counter() - t0)
            key = "opendrive" if name == "opendrive" else "lanelets"
            pieces = sum(len(lane.extras[key]) for lane in lane_map)
            print(
                f"{name:>10}: {best:6.2f} s  ({path.stat().st_size / 1e6:5.1f} MB, {pieces} pieces "
                f"-> {len(lane_map)} lanes on {len(lane_map.road_names)} roads, "
                f"{lane_map.lengths.sum() / 1000:.1f} lane-km)  {best / TARGET_S:.2f} x target"
            )


if __name__ == "__main__":
    main()
