"""OpenDRIVE through netconvert: the simulator's road written as OpenDRIVE, a curved motorway
against its hand-made lane map (same events on the same recording), lane types, georeference."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from roadwatch.config import load_config
from roadwatch.errors import InputError
from roadwatch.events import Event
from roadwatch.io.inputs import read_recording
from roadwatch.io.maps import read_map
from roadwatch.pipeline.detect import detect
from roadwatch.recording import Recording
from roadwatch.road.checks import check_map
from roadwatch.road.lanes import Lane, LaneMap
from roadwatch.sim.network import RoadSpec, write_network
from roadwatch.sim.run import sumo_available
from roadwatch.sumo import sumo_home

pytestmark = [
    pytest.mark.sim,
    pytest.mark.skipif(not sumo_available(), reason="SUMO (roadwatch[sim]) is not installed"),
]

DEMO = Path(__file__).resolve().parents[2] / "src" / "roadwatch" / "examples" / "demo"
#: m: the curved road's radius (a left-hand bend of 76 degrees over 2 km).
RADIUS = 1500.0


def _netconvert(*args: object) -> None:
    cmd = [str(sumo_home() / "bin" / "netconvert"), *map(str, args), "--no-warnings", "true"]
    subprocess.run(cmd, check=True, capture_output=True)


def _to_opendrive(net: Path) -> Path:
    xodr = net.with_name("road.xodr")
    _netconvert("-s", net, "--opendrive-output", xodr, "--precision", 4)
    return xodr


def _counted(events: list[Event], lane_map: LaneMap, reference: LaneMap) -> list[tuple]:
    """Counted events with the lane named by the reference map's lane at the same place."""
    rename = {}
    for lane in lane_map:
        x, y = lane.point_at(lane.length / 2.0)
        rename[lane.lane_id] = reference.lane_ids[reference.locate(x, y).lane[0]]
    return [
        (e.type, e.status, e.track_ids, e.start_time, e.detected_time, rename.get(e.lane_id),
         round(e.x, 1), round(e.y, 1))
        for e in events
        if e.counts
    ]  # fmt: skip


def test_simulator_road_as_opendrive_is_the_same_lane_map(tmp_path: Path) -> None:
    spec = RoadSpec()
    xodr = _to_opendrive(write_network(spec, tmp_path, sumo_home() / "bin" / "netconvert"))
    lane_map = read_map(xodr)
    want = spec.lane_map()  # lanes "1".."3" and the shoulder, 130 km/h, y = 1.75 ... 12.875
    assert lane_map.road_names == ("R1",)
    assert lane_map.kinds == ("shoulder", "driving", "driving", "driving")
    for lane, ref in zip(
        lane_map, [want.lane(3), want.lane(0), want.lane(1), want.lane(2)], strict=True
    ):
        assert lane.width == ref.width and lane.speed_limit == 130.0
        assert np.abs(lane.xy - ref.xy[:1]).max(axis=0)[1] <= 1e-3  # constant y
        assert lane.xy[0, 0] == 0.0 and lane.xy[-1, 0] == 2000.0
        # four OpenDRIVE roads and the three junction roads between them, chained into one lane
        assert len(lane.extras["opendrive"]) == 7
    assert [(lane.left, lane.right) for lane in lane_map] == [
        ("53_-3", None), ("53_-2", "53_-4"), ("53_-1", "53_-3"), (None, "53_-2"),
    ]  # fmt: skip


def test_simulated_scenario_gives_the_same_events_with_the_opendrive_map(tmp_path: Path) -> None:
    spec = RoadSpec()
    lane_map = read_map(
        _to_opendrive(write_network(spec, tmp_path, sumo_home() / "bin" / "netconvert"))
    )
    rec = read_recording(DEMO / "tracks.parquet")  # crash_and_breakdown, simulated
    cfg = load_config()
    hand = spec.lane_map()
    want = _counted(detect(rec, hand, cfg), hand, hand)
    assert {e[0] for e in want} >= {"accident", "breakdown", "standing_shoulder"}
    assert _counted(detect(rec, lane_map, cfg), lane_map, hand) == want
    check = check_map(lane_map, rec, cfg)
    assert check.share_on_lane >= 0.99 and check.share_with >= 0.99 and check.warnings == ()


def _bend(s: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Straight-road frame (s along, d to the left of the shoulder's outer edge) onto the arc."""
    theta = s / RADIUS
    return (RADIUS - d) * np.sin(theta), RADIUS - (RADIUS - d) * np.cos(theta)


def _curved_road(tmp_path: Path, spec: RoadSpec) -> tuple[LaneMap, Path]:
    """The hand-made lane map of the bend, and the same road as SUMO plain XML -> OpenDRIVE."""
    total = spec.total_width_m
    cuts = [0.0, 1200.0, spec.length_m]  # a junction inside the field of view
    nodes = [
        f'<node id="n{i}" x="{float(x):.4f}" y="{float(y):.4f}"/>'
        for i, (x, y) in enumerate(zip(*_bend(np.array(cuts), np.full(3, total)), strict=True))
    ]
    lanes_xml = '<lane index="0" allow="emergency authority" width="3.5"/>' + "".join(
        f'<lane index="{k}" width="3.75"/>' for k in range(1, spec.n_lanes + 1)
    )
    edges = []
    for i in range(2):
        s = np.linspace(cuts[i], cuts[i + 1], int(cuts[i + 1] - cuts[i]) + 1)  # every 1 m
        x, y = _bend(s, np.full(len(s), total))  # the edge line is the carriageway's left edge
        shape = " ".join(f"{a:.4f},{b:.4f}" for a, b in zip(x, y, strict=True))
        edges.append(
            f'<edge id="e{i}" from="n{i}" to="n{i + 1}" numLanes="{spec.n_lanes + 1}" '
            f'speed="36.1111" spreadType="right" shape="{shape}">{lanes_xml}</edge>'
        )
    (tmp_path / "c.nod.xml").write_text("<nodes>" + "".join(nodes) + "</nodes>")
    (tmp_path / "c.edg.xml").write_text("<edges>" + "".join(edges) + "</edges>")
    net = tmp_path / "c.net.xml"
    _netconvert("-n", tmp_path / "c.nod.xml", "-e", tmp_path / "c.edg.xml", "-o", net,
                "--offset.disable-normalization", "true", "--precision", 4)  # fmt: skip
    hand = []
    for k in range(spec.n_lanes + 1):
        s = np.linspace(0.0, spec.length_m, int(spec.length_m / 2.0) + 1)  # a vertex every 2 m
        x, y = _bend(s, np.full(len(s), spec.lane_centre_y(k)))
        hand.append(
            Lane(lane_id=spec.lane_id(k), width=3.5 if k == 0 else 3.75,
                 kind="shoulder" if k == 0 else "driving", speed_limit=130.0,
                 xy=np.stack([x, y], axis=1))
        )  # fmt: skip
    return LaneMap(hand), _to_opendrive(net)


def test_curved_motorway_from_opendrive_gives_the_same_events(tmp_path: Path) -> None:
    spec = RoadSpec()
    hand, xodr = _curved_road(tmp_path, spec)
    converted = read_map(xodr)
    assert len(converted) == 4 and converted.road_names == ("R1",)
    for lane in converted:  # every vertex within 1 mm of the hand-made centreline
        where = hand.locate(lane.xy[:, 0], lane.xy[:, 1])
        assert hand.lane_ids[where.lane[0]] in {"shoulder", "1", "2", "3"}
        assert np.abs(where.d).max() <= 1e-3
    # the simulated recording bent onto the curve: positions, headings and velocities
    rec = read_recording(DEMO / "tracks.parquet")
    theta = rec.x / RADIUS
    x, y = _bend(rec.x, rec.y)
    scale = (RADIUS - rec.y) / RADIUS
    c, s = np.cos(theta), np.sin(theta)
    bent = Recording.from_columns(
        rec.timestamp, rec.track_id, x, y, classes=rec.class_name, yaw=rec.yaw + theta,
        length=rec.length, width=rec.width, height=rec.height,
        vx=(rec.vx * c - rec.vy * s) * scale, vy=(rec.vx * s + rec.vy * c) * scale,
    )  # fmt: skip
    cfg = load_config()
    want = _counted(detect(bent, hand, cfg), hand, hand)
    assert {e[0] for e in want} >= {"accident", "breakdown", "standing_shoulder"}
    assert _counted(detect(bent, converted, cfg), converted, hand) == want
    check = check_map(converted, bent, cfg)
    assert check.share_on_lane >= 0.99 and check.share_with >= 0.99 and check.warnings == ()


XODR = """<?xml version="1.0" standalone="yes"?>
<OpenDRIVE>
  <header revMajor="1" revMinor="6" name="t">
    <geoReference><![CDATA[+proj=utm +zone=32 +ellps=WGS84 +datum=WGS84 +units=m +no_defs]]></geoReference>
    <offset x="690000.0" y="5336000.0" z="0" hdg="0"/>
  </header>
  <road name="r" length="200" id="7" junction="-1">
    <link/>
    <planView><geometry s="0" x="0" y="0" hdg="0" length="200"><line/></geometry></planView>
    <lanes><laneSection s="0">
      <left>
        <lane id="2" type="onRamp" level="false"><link/><width sOffset="0" a="3.5" b="0" c="0" d="0"/></lane>
        <lane id="1" type="driving" level="false"><link/><width sOffset="0" a="3.5" b="0" c="0" d="0"/>
          <speed sOffset="0" max="27.78" unit="m/s"/></lane>
      </left>
      <center><lane id="0" type="none" level="false"/></center>
      <right>
        <lane id="-1" type="driving" level="false"><link/><width sOffset="0" a="3.75" b="0" c="0" d="0"/>
          <speed sOffset="0" max="33.33" unit="m/s"/></lane>
        <lane id="-2" type="stop" level="false"><link/><width sOffset="0" a="3.0" b="0" c="0" d="0"/></lane>
        <lane id="-3" type="border" level="false"><link/><width sOffset="0" a="0.5" b="0" c="0" d="0"/></lane>
        <lane id="-4" type="sidewalk" level="false"><link/><width sOffset="0" a="2.0" b="0" c="0" d="0"/></lane>
      </right>
    </laneSection></lanes>
  </road>
</OpenDRIVE>
"""


def test_lane_types_speeds_directions_and_georeference(tmp_path: Path) -> None:
    path = tmp_path / "road.xodr"
    path.write_text(XODR)
    lane_map = read_map(path)
    # border and sidewalk dropped; the hard shoulder ("stop") kept; left lanes run against s
    assert lane_map.lane_ids == ("7_-2", "7_-1", "7_2", "7_1")
    assert lane_map.kinds == ("shoulder", "driving", "ramp", "driving")
    assert [lane.width for lane in lane_map] == [3.0, 3.75, 3.5, 3.5]
    # 33.33 m/s = 120 km/h, 27.78 m/s = 100 km/h; no <speed>: no limit
    assert [lane.speed_limit for lane in lane_map] == [None, 120.0, None, 100.0]
    centre_y = [lane.xy[0, 1] for lane in lane_map]
    assert centre_y == pytest.approx([-5.25, -1.875, 5.25, 1.75], abs=1e-4)
    assert lane_map.lane(1).xy[-1, 0] > lane_map.lane(1).xy[0, 0]  # right lanes along +s
    assert lane_map.lane(3).xy[-1, 0] < lane_map.lane(3).xy[0, 0]  # left lanes against it
    assert lane_map.roads == ("R1", "R1", "R2", "R2")
    ref = lane_map.georef
    assert (ref.origin_x, ref.origin_y) == (690000.0, 5336000.0)
    lat, lon = ref.to_wgs84(0.0, 0.0)  # UTM 32N 690000 E, 5336000 N: near Munich
    assert 48.0 < lat < 48.3 and 11.5 < lon < 11.6


def test_lane_sections_with_other_speeds_are_lanes_of_their_own(tmp_path: Path) -> None:
    """A second lane section from s = 100 m at 80 km/h: the driving lane -1 is two lanes (the
    speed changes), named 7_-1 and 7_-1.2, the first running into the second."""
    section = XODR[XODR.index("<laneSection") : XODR.index("</laneSection>") + 14]
    second = section.replace('s="0"', 's="100"').replace('max="33.33"', 'max="22.22"')
    path = tmp_path / "two.xodr"
    path.write_text(XODR.replace(section, section + second))
    lane_map = read_map(path)
    first = lane_map.lane(lane_map.index_of("7_-1"))
    later = lane_map.lane(lane_map.index_of("7_-1.2"))
    assert (first.speed_limit, later.speed_limit) == (120.0, 80.0)  # 22.22 m/s = 80 km/h
    assert first.successors == ("7_-1.2",)
    assert first.length + later.length == pytest.approx(200.0, abs=0.5)
    assert first.xy[-1] == pytest.approx(later.xy[0], abs=0.5)


def _only_sidewalks(text: str) -> str:
    for kind in ("driving", "stop", "onRamp"):
        text = text.replace(f'type="{kind}"', 'type="sidewalk"')
    return text


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (_only_sidewalks(XODR), "no driving, ramp or shoulder lanes"),
        ('<OpenDRIVE><header revMajor="1" revMinor="4"/></OpenDRIVE>', "netconvert .*No nodes"),
        ("<OpenDRIVE><header/></OpenDRIVE>", "netconvert cannot read .*'revMajor' is missing"),
        ("<OpenDRIVE><header>", "not well-formed"),
        (XODR.replace("+proj=utm +zone=32", "+proj=longlat"), "not projected"),
    ],
)
def test_bad_opendrive_is_one_line(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.xodr"
    path.write_text(text)
    with pytest.raises(InputError, match=message) as err:
        read_map(path)
    assert "\n" not in str(err.value)


def test_real_motorway_from_esmini() -> None:
    """e6mini.xodr (esmini, MPL 2.0): a curved 1.46 km motorway drawn with paramPoly3 curves."""
    path = Path(__file__).resolve().parents[1] / "data" / "maps" / "e6mini.xodr"
    lane_map = read_map(path)
    # right lanes -2..-4 driving, -5 the hard shoulder ("stop"); the same on the left; borders
    # (-1, -6, -7, 1, 6, 7) dropped
    assert lane_map.lane_ids == ("0_-5", "0_-4", "0_-3", "0_-2", "0_5", "0_4", "0_3", "0_2")
    assert lane_map.kinds == ("shoulder", "driving", "driving", "driving") * 2
    assert [lane.width for lane in lane_map] == [2.85, 3.9, 3.5, 3.65] * 2
    assert lane_map.roads == ("R1",) * 4 + ("R2",) * 4
    assert np.isnan(lane_map.speed_limits).all()  # the file has no <speed>
    # lane centres: 2.6 m border, then the lanes: 4.425, 8.0, 11.7, 15.075 m right of the
    # reference line, which starts at (0, 0) heading north
    starts = [lane_map.lane(i).xy[0, 0] for i in range(4)]
    assert starts == pytest.approx([15.075, 11.7, 8.0, 4.425], abs=0.06)
    # the road turns right by 1.5674 - 1.3750 = 0.1924 rad over its 1464.43 m: a lane d metres
    # right of the reference line is d * 0.1924 m shorter, one left of it that much longer
    offsets = np.array([15.075, 11.7, 8.0, 4.425])
    want = np.concatenate([1464.434 - 0.1924 * offsets, 1464.434 + 0.1924 * offsets])
    np.testing.assert_allclose(lane_map.lengths, want, atol=0.02)
    # neighbours: the carriageway's lanes side by side, the two directions apart
    assert lane_map.lane(3).left is None and lane_map.lane(3).right == "0_-3"
    assert lane_map.lane(7).left is None and lane_map.lane(7).right == "0_3"
    # its geoReference is UTM 32 with a geoid grid that is not installed: the grid (vertical
    # only) is dropped, the horizontal CRS kept
    assert "+zone=32" in lane_map.georef.crs and "geoidgrids" not in lane_map.georef.crs
    lat, lon = lane_map.georef.to_wgs84(500_000.0, 6_400_000.0)  # UTM 32's central meridian, 9 E
    assert float(lon) == pytest.approx(9.0, abs=1e-9) and 57.0 < float(lat) < 58.0
