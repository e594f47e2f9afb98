"""The simulated motorway: one straight carriageway along +x, as SUMO network and as lane map.

The carriageway has ``n_lanes`` driving lanes (3.75 m) and a hard shoulder (3.5 m) on the right.
It is cut into four SUMO edges at the sensor's field of view (FOV), so that scenarios can address
"the lane inside the FOV" by edge, and at a junction a little downstream of the FOV that carries a
traffic light in the ``jam`` scenario only (the head of the queue, out of the sensors' sight).

Geometry agrees with :func:`roadwatch.road.lanes.straight_road`: the outer (right) edge of the
shoulder lies on ``y = 0``, lanes ``"1"`` (right) … ``"n"`` (left) above it, travel along +x.
SUMO lane index 0 is the shoulder, index ``k`` is lane ``"k"``. For ``wrong_way`` a separate
one-lane edge runs from ``x = length`` back to ``x = 0`` on the centreline of the inner lane
``"n"``: the wrong-way driver uses it, on top of the carriageway.

Units: metres, km/h for the speed limit (SUMO gets m/s).
"""

from __future__ import annotations

import subprocess
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

from roadwatch.road.lanes import LaneMap, straight_road

#: km/h -> m/s.
KMH = 1.0 / 3.6
#: SUMO vehicle classes allowed on the hard shoulder (broken-down vehicles are switched to one).
SHOULDER_ALLOW = "emergency authority"
#: Edge ids in travel direction: upstream, field of view, downstream, tail.
EDGE_IDS: tuple[str, ...] = ("up", "fov", "down", "tail")
#: Id of the wrong-way edge and of the traffic light at the jam node.
WRONG_WAY_EDGE = "ww"
JAM_TLS = "jam_head"


@dataclass(frozen=True)
class RoadSpec:
    """The carriageway and the sensors' field of view (all in m, speed limit in km/h).

    ``fov_start_m``..``fov_end_m`` is the stretch of road (x) the roadside sensors see;
    ``jam_head_m`` how far past the FOV the jam scenario's queue head (a traffic light) stands.
    """

    n_lanes: int = 3
    lane_width_m: float = 3.75
    shoulder_width_m: float = 3.5
    length_m: float = 2000.0
    speed_limit_kmh: float = 130.0
    fov_start_m: float = 1000.0
    fov_end_m: float = 1400.0
    jam_head_m: float = 60.0

    def __post_init__(self) -> None:
        if not 2 <= self.n_lanes <= 4:
            raise ValueError(f"n_lanes must be 2..4, got {self.n_lanes}")
        if not 0.0 < self.fov_start_m < self.fov_end_m < self.jam_node_x < self.length_m:
            raise ValueError("need 0 < fov_start < fov_end < fov_end + jam_head < length")

    @property
    def total_width_m(self) -> float:
        """Width of the carriageway including the shoulder, m."""
        return self.shoulder_width_m + self.n_lanes * self.lane_width_m

    @property
    def jam_node_x(self) -> float:
        return self.fov_end_m + self.jam_head_m

    @property
    def node_x(self) -> tuple[float, ...]:
        """x of the five nodes that cut the carriageway into :data:`EDGE_IDS`."""
        return (0.0, self.fov_start_m, self.fov_end_m, self.jam_node_x, self.length_m)

    def lane_centre_y(self, index: int) -> float:
        """y of the centreline of SUMO lane ``index`` (0 = shoulder, k = lane "k"), m."""
        if index == 0:
            return self.shoulder_width_m / 2.0
        return self.shoulder_width_m + (index - 0.5) * self.lane_width_m

    def lane_id(self, index: int) -> str:
        """Lane-map id of SUMO lane ``index``."""
        return "shoulder" if index == 0 else str(index)

    def lane_map(self) -> LaneMap:
        """The carriageway as a lane map (the geometry SUMO builds from :func:`write_network`)."""
        return straight_road(
            n_lanes=self.n_lanes,
            lane_width=self.lane_width_m,
            length=self.length_m,
            shoulder_width=self.shoulder_width_m,
            speed_limit=self.speed_limit_kmh,
        )


def plain_xml(spec: RoadSpec, *, jam_light: bool, wrong_way: bool) -> tuple[str, str]:
    """SUMO plain-XML ``(nodes, edges)`` documents for the carriageway."""
    top = spec.total_width_m  # SUMO lays lanes to the right of the node line
    nodes = []
    for i, x in enumerate(spec.node_x):
        kind = "traffic_light" if (jam_light and i == 3) else "priority"
        extra = f' tl="{JAM_TLS}"' if kind == "traffic_light" else ""
        nodes.append(f'  <node id="n{i}" x="{x:.3f}" y="{top:.3f}" type="{kind}"{extra}/>')
    lanes_xml = (
        f'    <lane index="0" allow="{SHOULDER_ALLOW}" width="{spec.shoulder_width_m:.3f}"/>\n'
        + "".join(
            f'    <lane index="{k}" width="{spec.lane_width_m:.3f}"/>\n'
            for k in range(1, spec.n_lanes + 1)
        )
    )
    speed = spec.speed_limit_kmh * KMH
    edges = []
    for i, eid in enumerate(EDGE_IDS):
        edges.append(
            f'  <edge id="{eid}" from="n{i}" to="n{i + 1}" priority="10" '
            f'numLanes="{spec.n_lanes + 1}" speed="{speed:.4f}" spreadType="right">\n'
            f"{lanes_xml}  </edge>"
        )
    if wrong_way:
        y = spec.lane_centre_y(spec.n_lanes)
        nodes.append(f'  <node id="w0" x="{spec.length_m:.3f}" y="{y:.3f}" type="priority"/>')
        nodes.append(f'  <node id="w1" x="0.000" y="{y:.3f}" type="priority"/>')
        edges.append(
            f'  <edge id="{WRONG_WAY_EDGE}" from="w0" to="w1" priority="1" numLanes="1" '
            f'speed="{speed:.4f}" spreadType="center" width="{spec.lane_width_m:.3f}"/>'
        )
    return (
        "<nodes>\n" + "\n".join(nodes) + "\n</nodes>\n",
        "<edges>\n" + "\n".join(edges) + "\n</edges>\n",
    )


def write_network(
    spec: RoadSpec,
    folder: Path,
    netconvert: Path,
    *,
    jam_light: bool = False,
    wrong_way: bool = False,
) -> Path:
    """Write the plain XML into ``folder`` and build ``net.net.xml`` with ``netconvert``."""
    nodes, edges = plain_xml(spec, jam_light=jam_light, wrong_way=wrong_way)
    (folder / "road.nod.xml").write_text(nodes)
    (folder / "road.edg.xml").write_text(edges)
    net = folder / "net.net.xml"
    cmd = [
        str(netconvert),
        "--node-files",
        str(folder / "road.nod.xml"),
        "--edge-files",
        str(folder / "road.edg.xml"),
        "--output-file",
        str(net),
        "--no-turnarounds",
        "true",
        "--offset.disable-normalization",
        "true",
        "--no-warnings",
        "true",
        "--xml-validation",
        "never",
    ]
    done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if done.returncode != 0 or not net.exists():
        raise RuntimeError(f"netconvert failed: {done.stderr.strip()[-2000:]}")
    return net


def xml_attr(value: object) -> str:
    """An XML attribute value, quoted."""
    return quoteattr(str(value))
