"""Lanelet2 OSM maps: the simulator's road drawn as lanelets with bounds in either direction,
both projectors (UTM with an origin, local x/y tags), the recording on it, and bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from roadwatch.config import load_config
from roadwatch.errors import InputError
from roadwatch.io.inputs import read_recording
from roadwatch.io.maps import read_map
from roadwatch.road.checks import check_map
from roadwatch.road.georef import Georeference

DEMO = Path(__file__).resolve().parents[2] / "src" / "roadwatch" / "examples" / "demo"
#: The demo road: boundaries (m, y) from the shoulder's outer edge to the inner edge.
EDGES = (0.0, 3.5, 7.25, 11.0, 14.75)
CUT = 1000.0  # each lane is two lanelets, 0..1000 and 1000..2000 m
ORIGIN = (48.25, 11.65)


def _osm(path: Path, *, projector: str, seed: int = 0, drop: str | None = None) -> Path:
    """The demo road as Lanelet2: boundary ways every 100 m, each drawn in a random direction."""
    rng = np.random.default_rng(seed)
    ref = Georeference.utm(*ORIGIN)
    nodes: dict[tuple[float, float], int] = {}
    node_xml, way_xml, rel_xml = [], [], []

    def node(x: float, y: float) -> int:
        if (x, y) not in nodes:
            nid = nodes[(x, y)] = len(nodes) + 1
            lat, lon = ref.to_wgs84(x, y)
            tags = (
                f'<tag k="local_x" v="{x}"/><tag k="local_y" v="{y}"/>'
                if projector == "local"
                else ""
            )
            node_xml.append(
                f'<node id="{nid}" lat="{float(lat):.10f}" lon="{float(lon):.10f}">{tags}</node>'
            )
        return nodes[(x, y)]

    ways = {}
    for k, y in enumerate(EDGES):
        for part, (x0, x1) in enumerate([(0.0, CUT), (CUT, 2000.0)]):
            xs = np.linspace(x0, x1, 11)
            if rng.random() < 0.5:
                xs = xs[::-1]
            wid = 1000 + 10 * k + part
            refs = "".join(f'<nd ref="{node(float(x), y)}"/>' for x in xs)
            way_xml.append(f'<way id="{wid}">{refs}<tag k="type" v="line_thin"/></way>')
            ways[(k, part)] = wid
    for k in range(4):  # k = 0 shoulder, 1..3 lanes "1".."3"; left bound = the edge above
        for part in range(2):
            left, right = ways[(k + 1, part)], ways[(k, part)]
            sub = "emergency_lane" if k == 0 else "highway"
            members = f'<member type="way" role="left" ref="{left}"/>'
            if drop != "right":
                members += f'<member type="way" role="right" ref="{right}"/>'
            rel_xml.append(
                f'<relation id="{100 + 10 * k + part}">{members}<tag k="type" v="lanelet"/>'
                f'<tag k="subtype" v="{sub}"/><tag k="speed_limit" v="130 km/h"/></relation>'
            )
    # a footpath beyond the shoulder: dropped
    rel_xml.append(
        f'<relation id="900"><member type="way" role="left" ref="{ways[(0, 0)]}"/>'
        f'<member type="way" role="right" ref="{ways[(1, 0)]}"/><tag k="type" v="lanelet"/>'
        '<tag k="subtype" v="walkway"/></relation>'
    )
    path.write_text(
        "<?xml version='1.0' encoding='UTF-8'?>\n<osm version='0.6' generator='lanelet2'>"
        + "".join(node_xml + way_xml + rel_xml)
        + "</osm>"
    )
    return path


@pytest.mark.parametrize(("projector", "origin"), [("utm", ORIGIN), ("local", None)])
def test_lanelets_become_the_demo_lanes_with_traffic(
    tmp_path: Path, projector: str, origin: tuple[float, float] | None
) -> None:
    lane_map = read_map(_osm(tmp_path / "road.osm", projector=projector), origin=origin)
    assert lane_map.lane_ids == ("100-101", "110-111", "120-121", "130-131")
    assert lane_map.kinds == ("shoulder", "driving", "driving", "driving")
    assert lane_map.road_names == ("R1",)
    for lane, y in zip(lane_map, (1.75, 5.375, 9.125, 12.875), strict=True):
        # driving along +x whatever the ways' direction; mm from the projection round trip
        assert lane.xy[0] == pytest.approx([0.0, y], abs=2e-3)
        assert lane.xy[-1] == pytest.approx([2000.0, y], abs=2e-3)
        assert lane.speed_limit == 130.0
    assert [lane.width for lane in lane_map] == [3.5, 3.75, 3.75, 3.75]
    assert [(lane.left, lane.right) for lane in lane_map] == [
        ("110-111", None), ("120-121", "100-101"), ("130-131", "110-111"), (None, "120-121"),
    ]  # fmt: skip
    if projector == "utm":
        assert lane_map.georef == Georeference.utm(*ORIGIN)
        assert lane_map.georef.crs == "EPSG:32632"
    else:
        assert lane_map.georef is None
    rec = read_recording(DEMO / "tracks.parquet")
    check = check_map(lane_map, rec, load_config())
    assert check.share_on_lane >= 0.99 and check.share_with >= 0.99
    assert check.warnings == ()


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_direction_does_not_depend_on_the_way_order(tmp_path: Path, seed: int) -> None:
    lane_map = read_map(_osm(tmp_path / "road.osm", projector="local", seed=seed))
    assert all(lane.xy[-1, 0] - lane.xy[0, 0] == pytest.approx(2000.0) for lane in lane_map)


@pytest.mark.parametrize(
    ("projector", "drop", "message"),
    [
        ("utm", None, "needs a projector"),
        ("local", "right", "lanelet 100: no right bound"),
    ],
)
def test_bad_input(tmp_path: Path, projector: str, drop: str | None, message: str) -> None:
    path = _osm(tmp_path / "road.osm", projector=projector, drop=drop)
    with pytest.raises(InputError, match=message):
        read_map(path)


def test_map_without_lanelets_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "empty.osm"
    path.write_text("<osm version='0.6'><node id='1' lat='0' lon='0'/></osm>")
    with pytest.raises(InputError, match="no lanelets"):
        read_map(path)


def test_real_map_agrees_with_lanelet2() -> None:
    """Lanelet2's own example map, read by the lanelet2 library as the reference: every road
    lanelet's centre lies on a converted lane that runs the same way as lanelet2's centreline."""
    lanelet2 = pytest.importorskip("lanelet2")
    from lanelet2.io import Origin
    from lanelet2.projection import UtmProjector

    path = Path(__file__).resolve().parents[1] / "data" / "maps" / "mapping_example.osm"
    reference, errors = lanelet2.io.loadRobust(str(path), UtmProjector(Origin(49.0, 8.4)))
    assert errors == []
    lane_map = read_map(path, origin=(49.0, 8.4))
    assert lane_map.georef == Georeference.utm(49.0, 8.4)
    kept = {ref for lane in lane_map for ref in lane.extras["lanelets"]}
    roads = [ll for ll in reference.laneletLayer if ll.attributes["subtype"] in ("road", "highway")]
    others = [ll for ll in reference.laneletLayer if ll not in roads]
    assert {ll.id for ll in roads} == kept  # 345 road lanelets kept
    assert not kept & {ll.id for ll in others}  # bicycle lanes, crosswalks, walkways, rails
    for ll in roads:
        c = np.array([[p.x, p.y] for p in ll.centerline])
        k = min(len(c) // 2, len(c) - 2)
        mid, step = (c[k] + c[k + 1]) / 2.0, c[k + 1] - c[k]
        where = lane_map.locate([mid[0]], [mid[1]], margin=0.05)
        assert where.lane[0] >= 0, ll.id
        assert np.cos(np.arctan2(step[1], step[0]) - where.heading[0]) > 0.0, ll.id
