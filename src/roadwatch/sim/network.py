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

For ``unmapped_beside`` two roads the lane map leaves out run beside the inner lane, against
its direction (from ``x = length`` to ``x = 0``): a slip road in a median of
:data:`BESIDE_MEDIAN_M` (its centreline :data:`SLIP_OFFSET_M` outside the inner lane's edge,
except where it sweeps across that edge, see :func:`slip_shape`) and beyond it the two lanes of
the opposite carriageway.

``radius_m`` / ``heading_deg`` bend the road (SUMO still runs the straight one; positions,
headings, velocities and the lane map are bent by :mod:`roadwatch.sim.geometry`).

Units: metres, km/h for the speed limit (SUMO gets m/s).
"""

from __future__ import annotations

import math
import subprocess
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

from roadwatch.road.lanes import LaneMap, straight_road
from roadwatch.sim.geometry import MAX_TURN_RAD, Bend, bend_of

#: km/h -> m/s.
KMH = 1.0 / 3.6
#: SUMO vehicle classes allowed on the hard shoulder (broken-down vehicles are switched to one).
SHOULDER_ALLOW = "emergency authority"
#: Edge ids in travel direction: upstream, field of view, downstream, tail.
EDGE_IDS: tuple[str, ...] = ("up", "fov", "down", "tail")
#: Id of the wrong-way edge and of the traffic light at the jam node.
WRONG_WAY_EDGE = "ww"
JAM_TLS = "jam_head"
#: Ids of the unmapped roads of ``unmapped_beside``: the opposite carriageway and the slip road.
OPPOSITE_EDGE = "opp"
SLIP_EDGE = "slip"
#: Prefix of the SUMO ids of the vehicles on the unmapped roads (their flows' ids).
UNMAPPED_PREFIX = "um_"
#: m: gap between the inner lane's edge and the opposite carriageway (the slip road runs in it).
BESIDE_MEDIAN_M = 6.0
#: m: the slip road's centreline lies this far outside the inner lane's edge (where it does not
#: sweep across it).
SLIP_OFFSET_M = 2.25
#: Lanes of the opposite carriageway.
OPPOSITE_LANES = 2
#: m/s: speed limit of the slip road (its vehicles slow down to turn off: 40 km/h).
SLIP_SPEED_MPS = 40.0 / 3.6
#: m: vertex spacing of the slip road's shape where it sweeps across the edge.
SLIP_STEP_M = 2.0
#: Field-of-view limits: length (m) of the FOV, smallest |radius| (m) of a bend, and the road
#: beyond the FOV's end (m) when :meth:`RoadSpec.with_fov` sizes it.
MAX_FOV_M = 1000.0
MIN_FOV_M = 50.0
MIN_RADIUS_M = 200.0
MAX_RADIUS_M = 50_000.0
ROAD_AFTER_FOV_M = 600.0


@dataclass(frozen=True)
class RoadSpec:
    """The carriageway and the sensors' field of view (all in m, speed limit in km/h).

    ``fov_start_m``..``fov_end_m`` is the stretch of road (x) the roadside sensors see;
    ``jam_head_m`` how far past the FOV the jam scenario's queue head (a traffic light) stands.
    ``radius_m`` bends the road around the FOV (> 0 left, < 0 right, 0 straight; |radius| at
    least :data:`MIN_RADIUS_M`, and the FOV at most half a circle), ``heading_deg`` is the
    direction of travel at the FOV's middle (degrees counter-clockwise from +x); both 0: the
    straight road along +x, untransformed.
    """

    n_lanes: int = 3
    lane_width_m: float = 3.75
    shoulder_width_m: float = 3.5
    length_m: float = 2000.0
    speed_limit_kmh: float = 130.0
    fov_start_m: float = 1000.0
    fov_end_m: float = 1400.0
    jam_head_m: float = 60.0
    radius_m: float = 0.0
    heading_deg: float = 0.0

    def __post_init__(self) -> None:
        if not 2 <= self.n_lanes <= 4:
            raise ValueError(f"n_lanes must be 2..4, got {self.n_lanes}")
        if not 0.0 < self.fov_start_m < self.fov_end_m < self.jam_node_x < self.length_m:
            raise ValueError("need 0 < fov_start < fov_end < fov_end + jam_head < length")
        problem = geometry_problem(self.radius_m, self.heading_deg, self.fov_length_m)
        if problem:
            raise ValueError(problem[1])

    @classmethod
    def with_fov(cls, fov_length_m: float, **fields: float) -> RoadSpec:
        """A road whose FOV is ``fov_length_m`` long from the default start, the road
        :data:`ROAD_AFTER_FOV_M` beyond it (400 m: the default road exactly)."""
        start = cls.fov_start_m
        end = start + float(fov_length_m)
        return cls(fov_end_m=end, length_m=end + ROAD_AFTER_FOV_M, **fields)  # type: ignore[arg-type]

    @property
    def fov_length_m(self) -> float:
        """Length of the field of view along the road, m."""
        return self.fov_end_m - self.fov_start_m

    @property
    def bend(self) -> Bend | None:
        """The bend transform of the road (``None``: straight along +x)."""
        return bend_of(
            radius_m=self.radius_m,
            heading_deg=self.heading_deg,
            fov=(self.fov_start_m, self.fov_end_m),
            ref_y=self.total_width_m / 2.0,
            length_m=self.length_m,
        )

    @property
    def is_default_geometry(self) -> bool:
        """Straight along +x with the default FOV and length (``meta.json`` records no road)."""
        d = RoadSpec(n_lanes=self.n_lanes)
        return self.bend is None and (self.fov_start_m, self.fov_end_m, self.length_m) == (
            d.fov_start_m,
            d.fov_end_m,
            d.length_m,
        )

    def geometry_dict(self) -> dict[str, float]:
        """The geometry ``meta.json`` records for a road other than the default one."""
        return {
            "n_lanes": self.n_lanes,
            "radius_m": self.radius_m,
            "heading_deg": self.heading_deg,
            "fov_start_m": self.fov_start_m,
            "fov_end_m": self.fov_end_m,
            "length_m": self.length_m,
        }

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
        """The carriageway as a lane map: the geometry SUMO builds from :func:`write_network`,
        bent by :attr:`bend`."""
        straight = self.straight_lane_map()
        bend = self.bend
        return straight if bend is None else bend.lane_map(straight)

    def straight_lane_map(self) -> LaneMap:
        """The carriageway as a lane map in SUMO's straight frame."""
        return straight_road(
            n_lanes=self.n_lanes,
            lane_width=self.lane_width_m,
            length=self.length_m,
            shoulder_width=self.shoulder_width_m,
            speed_limit=self.speed_limit_kmh,
        )


def geometry_problem(
    radius_m: float, heading_deg: float, fov_length_m: float
) -> tuple[str, str] | None:
    """What is wrong with a road's geometry: ``(option, message)`` (option ``radius``,
    ``heading`` or ``fov-length``), or ``None``."""
    for name, value in (
        ("radius", radius_m),
        ("heading", heading_deg),
        ("fov-length", fov_length_m),
    ):
        if not math.isfinite(value):
            return name, f"{name} must be a finite number, got {value!r}"
    if not MIN_FOV_M <= fov_length_m <= MAX_FOV_M:
        return (
            "fov-length",
            f"FOV length must be {MIN_FOV_M:g}..{MAX_FOV_M:g} m, got {fov_length_m:g}",
        )
    if radius_m != 0.0 and not MIN_RADIUS_M <= abs(radius_m) <= MAX_RADIUS_M:
        return "radius", (
            f"radius must be 0 (straight) or {MIN_RADIUS_M:g}..{MAX_RADIUS_M:g} m in size "
            f"(negative: a right-hand bend), got {radius_m:g}"
        )
    if radius_m != 0.0 and fov_length_m > MAX_TURN_RAD * abs(radius_m):
        return "radius", (
            f"a FOV of {fov_length_m:g} m is more than half a circle of radius {abs(radius_m):g} m"
        )
    if not -360.0 <= heading_deg <= 360.0:
        return "heading", f"heading must be -360..360 degrees, got {heading_deg:g}"
    return None


def slip_shape(spec: RoadSpec, sweeps: list[dict[str, float]]) -> list[tuple[float, float]]:
    """The slip road's centreline (straight frame, in its direction of travel: from
    ``x = length`` to 0). Each sweep (``x`` m where it starts, ``depth`` m its centreline reaches
    inside the inner lane's edge, ``width`` m its extent along the road) is a raised-cosine
    swing from :data:`SLIP_OFFSET_M` outside the edge to ``depth`` inside and back."""
    edge = spec.total_width_m
    out_y = edge + SLIP_OFFSET_M
    pts = [(spec.length_m, out_y)]
    for sw in sorted(sweeps, key=lambda s: -s["x"]):
        x0, w, amp = sw["x"], sw["width"], SLIP_OFFSET_M + sw["depth"]
        n = max(2, math.ceil(w / SLIP_STEP_M))
        for k in range(n + 1):
            u = k / n
            pts.append((x0 - u * w, out_y - amp * 0.5 * (1.0 - math.cos(2.0 * math.pi * u))))
    pts.append((0.0, out_y))
    return pts


def plain_xml(
    spec: RoadSpec,
    *,
    jam_light: bool,
    wrong_way: bool,
    sweeps: list[dict[str, float]] | None = None,
) -> tuple[str, str]:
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
    if sweeps is not None:
        _beside_xml(spec, sweeps, nodes, edges)
    return (
        "<nodes>\n" + "\n".join(nodes) + "\n</nodes>\n",
        "<edges>\n" + "\n".join(edges) + "\n</edges>\n",
    )


def _beside_xml(
    spec: RoadSpec, sweeps: list[dict[str, float]], nodes: list[str], edges: list[str]
) -> None:
    """The unmapped roads of ``unmapped_beside`` (nodes and edges appended)."""
    edge_y = spec.total_width_m
    opp_y = edge_y + BESIDE_MEDIAN_M  # the node line: SUMO lays the lanes to its right (+y)
    shape = slip_shape(spec, sweeps)
    (sx0, sy0), (sx1, sy1) = shape[0], shape[-1]
    nodes += [
        f'  <node id="o0" x="{spec.length_m:.3f}" y="{opp_y:.3f}" type="priority"/>',
        f'  <node id="o1" x="0.000" y="{opp_y:.3f}" type="priority"/>',
        f'  <node id="s0" x="{sx0:.3f}" y="{sy0:.3f}" type="priority"/>',
        f'  <node id="s1" x="{sx1:.3f}" y="{sy1:.3f}" type="priority"/>',
    ]
    slip_speed = SLIP_SPEED_MPS
    speed = spec.speed_limit_kmh * KMH
    coords = " ".join(f"{x:.3f},{y:.3f}" for x, y in shape)
    edges += [
        f'  <edge id="{OPPOSITE_EDGE}" from="o0" to="o1" priority="10" '
        f'numLanes="{OPPOSITE_LANES}" speed="{speed:.4f}" spreadType="right" '
        f'width="{spec.lane_width_m:.3f}"/>',
        f'  <edge id="{SLIP_EDGE}" from="s0" to="s1" priority="1" numLanes="1" '
        f'speed="{slip_speed:.4f}" spreadType="center" width="{spec.lane_width_m:.3f}" '
        f'shape="{coords}"/>',
    ]


def write_network(
    spec: RoadSpec,
    folder: Path,
    netconvert: Path,
    *,
    jam_light: bool = False,
    wrong_way: bool = False,
    sweeps: list[dict[str, float]] | None = None,
) -> Path:
    """Write the plain XML into ``folder`` and build ``net.net.xml`` with ``netconvert``
    (``sweeps``: add the unmapped roads of ``unmapped_beside``, see :func:`slip_shape`)."""
    nodes, edges = plain_xml(spec, jam_light=jam_light, wrong_way=wrong_way, sweeps=sweeps)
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
