"""CommonRoad lanelet networks: the NGSIM US-101 excerpt against its shared lane map, chaining,
topology, kinds, a reversed map and bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from roadwatch.config import load_config
from roadwatch.errors import InputError
from roadwatch.io.inputs import read_recording
from roadwatch.io.lanes import read_lanes
from roadwatch.io.maps import read_map, sniff_map
from roadwatch.road.checks import check_map

DATA = Path(__file__).resolve().parents[1] / "data" / "maps"
US101_6 = DATA / "USA_US101-6_1_T-1.lanelets.xml"


def test_ngsim_lanelets_match_the_shared_lane_map(shared_data: Path) -> None:
    converted = read_map(US101_6)
    shared = read_lanes(shared_data / "ngsim" / "USA_US101-6_1_T-1" / "lanes.geojson")
    assert converted.lane_ids == shared.lane_ids == ("26", "23", "20", "17", "14")
    for got, want in zip(converted, shared, strict=True):
        assert (got.width, got.kind, got.road) == (want.width, want.kind, want.road)
        assert dict(got.extras) == dict(want.extras)  # lanelets, width_min, width_max
        # the shared file rounds coordinates to 0.1 mm
        assert np.abs(got.xy - want.xy).max() <= 5.1e-5
    # adjacency from adjacentLeft / adjacentRight (drivingDir same), kept as lane ids
    assert [(lane.left, lane.right) for lane in converted] == [
        (None, "23"),
        ("26", "20"),
        ("23", "17"),
        ("20", "14"),
        ("17", None),
    ]


def test_ngsim_map_fits_its_recording(shared_data: Path) -> None:
    rec = read_recording(shared_data / "ngsim" / "USA_US101-6_1_T-1" / "tracks.csv")
    check = check_map(read_map(US101_6), rec, load_config())
    assert check.detections == 1750
    assert check.share_on_lane >= 0.99
    assert check.vehicles >= 29  # every car moves; lane changers count on each lane
    assert check.share_with >= 0.99
    assert check.warnings == ()


def _reversed_xml(text: str) -> str:
    """The same lanelets driven the other way: each bound's points reversed, left <-> right."""
    import xml.etree.ElementTree as ET

    root = ET.fromstring(text)
    for lanelet in root.iter("lanelet"):
        left, right = lanelet.find("leftBound"), lanelet.find("rightBound")
        for bound in (left, right):
            points = bound.findall("point")
            for p in points:
                bound.remove(p)
            for i, p in enumerate(reversed(points)):
                bound.insert(i, p)
        left.tag, right.tag = "rightBound", "leftBound"
        for adj in lanelet.findall("adjacentLeft") + lanelet.findall("adjacentRight"):
            adj.tag = "adjacentRight" if adj.tag == "adjacentLeft" else "adjacentLeft"
    return ET.tostring(root, encoding="unicode")


def test_reversed_map_gives_one_warning_per_lane(tmp_path: Path, shared_data: Path) -> None:
    path = tmp_path / "reversed.xml"
    path.write_text(_reversed_xml(US101_6.read_text()))
    reversed_map = read_map(path)
    forward = read_map(US101_6)
    for rev, fwd in zip(reversed_map, forward, strict=True):
        np.testing.assert_allclose(rev.xy, fwd.xy[::-1], atol=1e-9)
    rec = read_recording(shared_data / "ngsim" / "USA_US101-6_1_T-1" / "tracks.csv")
    check = check_map(reversed_map, rec, load_config())
    assert check.share_with == 0.0
    assert check.warnings == tuple(
        f"lane {i}: 100 % of moving vehicles drive against its direction; is the map reversed?"
        for i in ("26", "23", "20", "17", "14")
    )


def _lanelet(lid: int, y0: float, x0: float, x1: float, *, extra: str = "", w: float = 3.5) -> str:
    """A straight lanelet along +x from x0 to x1 whose right bound is y = y0 (left: y0 + w)."""
    xs = np.linspace(x0, x1, 3)

    def bound(y: float) -> str:
        return "".join(f"<point><x>{x}</x><y>{y}</y></point>" for x in xs)

    return (
        f'<lanelet id="{lid}"><leftBound>{bound(y0 + w)}</leftBound>'
        f"<rightBound>{bound(y0)}</rightBound>{extra}</lanelet>"
    )


def _scenario(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "scenario.xml"
    path.write_text(
        f'<?xml version="1.0"?>\n<commonRoad commonRoadVersion="2020a">{body}</commonRoad>'
    )
    return path


def _planning_problem(*lanelet_refs: int) -> str:
    """A planning problem whose goal region names lanelets by reference, as the public
    NGSIM-based CommonRoad benchmark scenarios do."""
    refs = "".join(f'<lanelet ref="{r}"/>' for r in lanelet_refs)
    return (
        '<planningProblem id="900"><initialState><position><point><x>5</x><y>1.75</y></point>'
        "</position><time><exact>0</exact></time></initialState>"
        f"<goalState><position>{refs}</position><time><intervalStart>0</intervalStart>"
        "<intervalEnd>50</intervalEnd></time></goalState></planningProblem>"
    )


@pytest.mark.parametrize("wrapped", [False, True])
def test_planning_problem_lanelet_refs_are_not_lanelets(tmp_path: Path, wrapped: bool) -> None:
    lanes = _lanelet(1, 0, 0, 100, extra='<successor ref="2"/>') + _lanelet(2, 0, 100, 200)
    if wrapped:
        lanes = f"<laneletNetwork>{lanes}</laneletNetwork>"
    lane_map = read_map(_scenario(tmp_path, lanes + _planning_problem(2, 1)))
    assert lane_map.lane_ids == ("1-2",)
    assert lane_map.lane(0).length == 200.0
    assert lane_map.lane(0).extras["lanelets"] == [1, 2]


def test_chains_one_to_one_successors_and_keeps_splits(tmp_path: Path) -> None:
    body = (
        _lanelet(
            1, 0, 0, 100, extra='<successor ref="2"/><adjacentLeft ref="4" drivingDir="same"/>'
        )
        + _lanelet(2, 0, 100, 200, extra='<successor ref="3"/>')
        + _lanelet(3, 0, 200, 300, extra='<successor ref="5"/><successor ref="6"/>')
        + _lanelet(4, 3.5, 0, 100, extra='<adjacentRight ref="1" drivingDir="same"/>', w=3.0)
        + _lanelet(5, 0, 300, 400)
        + _lanelet(6, -3.5, 300, 400, extra="<laneletType>exitRamp</laneletType>")
        + _lanelet(
            7, -7.0, 0, 100, extra="<laneletType>shoulder</laneletType><speedLimit>25</speedLimit>"
        )
        + _lanelet(8, -20.0, 0, 100, extra="<laneletType>sidewalk</laneletType>")
        + _lanelet(9, 40.0, 0, 100, extra='<trafficSignRef ref="70"/><trafficSignRef ref="71"/>')
        + '<trafficSign id="70"><trafficSignElement><trafficSignID>274</trafficSignID>'
        "<additionalValue>33.3333</additionalValue></trafficSignElement></trafficSign>"
        '<trafficSign id="71"><trafficSignElement><trafficSignID>274</trafficSignID>'
        "<additionalValue>27.7778</additionalValue></trafficSignElement></trafficSign>"
    )
    lane_map = read_map(_scenario(tmp_path, body))
    assert lane_map.lane_ids == ("1-2-3", "4", "5", "6", "7", "9")
    # two speed signs (120 and 100 km/h in m/s) on lanelet 9: the lower holds
    assert lane_map.lane(5).speed_limit == 100.0
    main = lane_map.lane(0)
    assert main.extras["lanelets"] == [1, 2, 3]
    assert main.xy[0].tolist() == [0.0, 1.75] and main.xy[-1].tolist() == [300.0, 1.75]
    assert main.length == 300.0 and main.width == 3.5
    assert main.successors == ("5", "6") and main.left == "4"
    assert lane_map.lane(1).right == "1-2-3" and lane_map.lane(1).width == 3.0
    assert lane_map.kinds == ("driving", "driving", "driving", "ramp", "shoulder", "driving")
    assert lane_map.lane(4).speed_limit == 90.0  # 25 m/s
    # 1-2-3, 4, 5, 6 are linked; the shoulder 7 and lanelet 9 have no link: roads of their own
    assert lane_map.roads == ("R1", "R1", "R1", "R1", "R2", "R3")
    assert lane_map.successor_index[0] == (2, 3) and lane_map.predecessor_index[3] == (0,)


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ("", "no lanes"),
        (
            '<lanelet id="9"><leftBound><point><x>0</x><y>0</y></point><point><x>1</x><y>0</y></point></leftBound></lanelet>',
            "lanelet 9: rightBound missing",
        ),
        (
            _lanelet(3, 0, 0, 10).replace("<x>5.0</x>", "<x>five</x>"),
            "lanelet 3: a bound point has no numeric x",
        ),
        ("<lanelet", "not well-formed"),
        (_lanelet(5, 0, 0, 10, extra="<speedLimit>fast</speedLimit>"), "lanelet 5: speed 'fast'"),
    ],
)
def test_bad_input_is_one_line(tmp_path: Path, body: str, message: str) -> None:
    with pytest.raises(InputError, match=message) as err:
        read_map(_scenario(tmp_path, body))
    assert "\n" not in str(err.value)


@pytest.mark.parametrize(
    ("text", "fmt"),
    [
        ('<?xml version="1.0"?>\n<!-- a comment -->\n<commonRoad>', "commonroad"),
        ("<?xml version='1.0'?><OpenDRIVE><header/>", "opendrive"),
        ("<osm version='0.6' generator='lanelet2'>", "lanelet2"),
        ('\n {"type": "FeatureCollection"', "geojson"),
    ],
)
def test_format_is_told_by_content(tmp_path: Path, text: str, fmt: str) -> None:
    path = tmp_path / "map.txt"  # the suffix says nothing
    path.write_text(text)
    assert sniff_map(path) == fmt


@pytest.mark.parametrize(
    ("text", "message"), [("", "empty"), ("<svg/>", "XML root <svg>"), ("x,y\n", "not a map")]
)
def test_unknown_content_is_refused(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "map.xml"
    path.write_text(text)
    with pytest.raises(InputError, match=message):
        sniff_map(path)
