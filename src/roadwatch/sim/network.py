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

``ramp_end_m`` adds an **on-ramp** (the ``on_ramp`` and ``breakdown_ramp`` kinds): a one-lane
ramp (:data:`RAMP_EDGE`) joins at the FOV's start into an acceleration lane that takes the
shoulder's place up to ``ramp_end_m`` and then ends (SUMO: lane 0 of the ``fov`` edge, open to
all traffic; the shoulder beyond it, lane 0 of :data:`MERGED_EDGE`, is not, so its vehicles
must change into lane "1" before the end, and wait there for a gap). Lane index
:attr:`RoadSpec.ramp_index` (``n_lanes + 1``), id :data:`RAMP_LANE_ID` in the lane map.

``radius_m`` / ``heading_deg`` bend the road (SUMO still runs the straight one; positions,
headings, velocities and the lane map are bent by :mod:`roadwatch.sim.geometry`).

Units: metres, km/h for the speed limit (SUMO gets m/s).
"""

from __future__ import annotations

import math
import subprocess
from dataclasses import dataclass, replace
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from roadwatch.road.lanes import LaneMap, straight_road
from roadwatch.sim.geometry import MAX_TURN_RAD, Bend, bend_of

#: km/h -> m/s.
KMH = 1.0 / 3.6
#: SUMO vehicle classes allowed on the hard shoulder (broken-down vehicles are switched to one).
SHOULDER_ALLOW = "emergency authority"
#: Edge ids in travel direction: upstream, field of view, downstream, tail.
EDGE_IDS: tuple[str, ...] = ("up", "fov", "down", "tail")
#: The on-ramp (``ramp_end_m``): the ramp's edge, the FOV's edge after the acceleration lane's
#: end, and the acceleration lane's id in the lane map.
RAMP_EDGE = "ramp"
MERGED_EDGE = "fov_b"
RAMP_LANE_ID = "ramp"
#: Prefix of the SUMO ids of the vehicles that enter from the on-ramp (their flows' ids).
RAMP_PREFIX = "ramp_"
#: m: the ramp's edge: its length, and how far right of the carriageway it starts.
RAMP_LENGTH_M = 250.0
RAMP_OFFSET_M = 30.0
#: m/s: speed limit of the ramp (50 km/h; the acceleration lane has the carriageway's).
RAMP_SPEED_MPS = 50.0 / 3.6
#: m: an acceleration lane is at least this long, and ends at least this far before the FOV's end.
MIN_RAMP_M = 100.0
RAMP_END_BEFORE_FOV_END_M = 50.0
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
    ramp_end_m: float = 0.0

    def __post_init__(self) -> None:
        if not 2 <= self.n_lanes <= 4:
            raise ValueError(f"n_lanes must be 2..4, got {self.n_lanes}")
        if not 0.0 < self.fov_start_m < self.fov_end_m < self.jam_node_x < self.length_m:
            raise ValueError("need 0 < fov_start < fov_end < fov_end + jam_head < length")
        problem = geometry_problem(self.radius_m, self.heading_deg, self.fov_length_m)
        if problem:
            raise ValueError(problem[1])
        if self.ramp_end_m and not (
            self.fov_start_m + MIN_RAMP_M
            <= self.ramp_end_m
            <= self.fov_end_m - RAMP_END_BEFORE_FOV_END_M
        ):
            raise ValueError(
                f"ramp_end_m must be {MIN_RAMP_M:g} m past the FOV's start and "
                f"{RAMP_END_BEFORE_FOV_END_M:g} m before its end, got {self.ramp_end_m:g}"
            )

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
        span = (self.fov_start_m, self.fov_end_m, self.length_m)
        default_span = (d.fov_start_m, d.fov_end_m, d.length_m)
        return self.bend is None and not self.ramp_end_m and span == default_span

    def geometry_dict(self) -> dict[str, float]:
        """The geometry ``meta.json`` records for a road other than the default one."""
        return {
            "n_lanes": self.n_lanes,
            "radius_m": self.radius_m,
            "heading_deg": self.heading_deg,
            "fov_start_m": self.fov_start_m,
            "fov_end_m": self.fov_end_m,
            "length_m": self.length_m,
            **({"ramp_end_m": self.ramp_end_m} if self.ramp_end_m else {}),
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
        """x of the nodes that cut the carriageway into :attr:`edge_ids` (the FOV's start and
        end, the jam node; with an on-ramp also the acceleration lane's end)."""
        ramp = (self.ramp_end_m,) if self.ramp_end_m else ()
        return (0.0, self.fov_start_m, *ramp, self.fov_end_m, self.jam_node_x, self.length_m)

    @property
    def edge_ids(self) -> tuple[str, ...]:
        """The carriageway's SUMO edges in travel direction: :data:`EDGE_IDS`, with an on-ramp
        the FOV's edge cut at the acceleration lane's end (``fov``, then :data:`MERGED_EDGE`)."""
        if not self.ramp_end_m:
            return EDGE_IDS
        return (EDGE_IDS[0], EDGE_IDS[1], MERGED_EDGE, *EDGE_IDS[2:])

    @property
    def edges(self) -> dict[str, tuple[float, float]]:
        """Each carriageway edge's x range, m (straight frame)."""
        x = self.node_x
        return {e: (x[i], x[i + 1]) for i, e in enumerate(self.edge_ids)}

    @property
    def ramp_index(self) -> int:
        """The lane index of the acceleration lane (``n_lanes + 1``; -1 without an on-ramp)."""
        return self.n_lanes + 1 if self.ramp_end_m else -1

    def lane_centre_y(self, index: int) -> float:
        """y of the centreline of SUMO lane ``index`` (0 = shoulder, k = lane "k"; the
        acceleration lane, :attr:`ramp_index`, lies where the shoulder does), m."""
        if index in (0, self.ramp_index):
            return self.shoulder_width_m / 2.0
        return self.shoulder_width_m + (index - 0.5) * self.lane_width_m

    def lane_id(self, index: int) -> str:
        """Lane-map id of lane ``index``."""
        if index == 0:
            return "shoulder"
        return RAMP_LANE_ID if index == self.ramp_index else str(index)

    def lane_map(self) -> LaneMap:
        """The carriageway as a lane map: the geometry SUMO builds from :func:`write_network`,
        bent by :attr:`bend`."""
        straight = self.straight_lane_map()
        bend = self.bend
        return straight if bend is None else bend.lane_map(straight)

    def straight_lane_map(self) -> LaneMap:
        """The carriageway as a lane map in SUMO's straight frame. With an on-ramp the
        shoulder starts at the acceleration lane's end, and the acceleration lane (kind
        ``ramp``, no successor) runs from the FOV's start to there: its neighbour at the end,
        lane "1", goes on, so the map knows it merges into lane "1"."""
        road = straight_road(
            n_lanes=self.n_lanes,
            lane_width=self.lane_width_m,
            length=self.length_m,
            shoulder_width=self.shoulder_width_m,
            speed_limit=self.speed_limit_kmh,
        )
        if not self.ramp_end_m:
            return road
        y = self.shoulder_width_m / 2.0
        cut = {
            "shoulder": ("shoulder", (self.ramp_end_m, self.length_m)),
            RAMP_LANE_ID: ("ramp", (self.fov_start_m, self.ramp_end_m)),
        }
        driving = [ln for ln in road if ln.kind != "shoulder"]
        shoulder = next(ln for ln in road if ln.kind == "shoulder")
        pieces = [
            replace(shoulder, lane_id=lane_id, kind=kind, xy=np.array([[x0, y], [x1, y]]))
            for lane_id, (kind, (x0, x1)) in cut.items()
        ]
        return LaneMap([*driving, *pieces])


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
        kind = "traffic_light" if (jam_light and x == spec.jam_node_x) else "priority"
        extra = f' tl="{JAM_TLS}"' if kind == "traffic_light" else ""
        nodes.append(f'  <node id="n{i}" x="{x:.3f}" y="{top:.3f}" type="{kind}"{extra}/>')
    driving = "".join(
        f'    <lane index="{k}" width="{spec.lane_width_m:.3f}"/>\n'
        for k in range(1, spec.n_lanes + 1)
    )
    shoulder = (
        f'    <lane index="0" allow="{SHOULDER_ALLOW}" width="{spec.shoulder_width_m:.3f}"/>\n'
    )
    accel = f'    <lane index="0" width="{spec.shoulder_width_m:.3f}"/>\n'  # open to all
    speed = spec.speed_limit_kmh * KMH
    edges = []
    for i, eid in enumerate(spec.edge_ids):
        first = accel if (spec.ramp_end_m and eid == EDGE_IDS[1]) else shoulder
        edges.append(
            f'  <edge id="{eid}" from="n{i}" to="n{i + 1}" priority="10" '
            f'numLanes="{spec.n_lanes + 1}" speed="{speed:.4f}" spreadType="right">\n'
            f"{first}{driving}  </edge>"
        )
    if spec.ramp_end_m:
        _ramp_xml(spec, nodes, edges)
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


def _ramp_xml(spec: RoadSpec, nodes: list[str], edges: list[str]) -> None:
    """The on-ramp's node and edge (appended): a straight one-lane ramp from
    :data:`RAMP_OFFSET_M` right of the carriageway, :data:`RAMP_LENGTH_M` before the FOV, to the
    acceleration lane's start (its shape ends there, where the edge enters the junction)."""
    x1, y1 = spec.fov_start_m, spec.lane_centre_y(spec.ramp_index)
    dx = math.sqrt(RAMP_LENGTH_M**2 - (RAMP_OFFSET_M + y1) ** 2)
    x0, y0 = x1 - dx, -RAMP_OFFSET_M
    nodes.append(f'  <node id="r0" x="{x0:.3f}" y="{y0:.3f}" type="priority"/>')
    edges.append(
        f'  <edge id="{RAMP_EDGE}" from="r0" to="n1" priority="1" numLanes="1" '
        f'speed="{RAMP_SPEED_MPS:.4f}" spreadType="center" width="{spec.shoulder_width_m:.3f}" '
        f'shape="{x0:.3f},{y0:.3f} {x1:.3f},{y1:.3f}"/>'
    )


def connections_xml(spec: RoadSpec) -> str | None:
    """SUMO plain-XML connections at the on-ramp's junction (``None`` without one): lane k of
    the upstream edge into lane k of ``fov`` (the shoulder into the acceleration lane), and the
    ramp into the acceleration lane, not yielding; netconvert's guess elsewhere."""
    if not spec.ramp_end_m:
        return None
    up, fov = EDGE_IDS[0], EDGE_IDS[1]
    rows = [
        f'  <connection from="{up}" to="{fov}" fromLane="{k}" toLane="{k}"/>'
        for k in range(spec.n_lanes + 1)
    ]
    # pass: the ramp's vehicles do not yield to the carriageway's at the junction (they merge
    # later, by a lane change off the acceleration lane; a yield at the ramp's end would be
    # for every lane of the carriageway, SUMO's conflict there being per edge)
    rows.append(
        f'  <connection from="{RAMP_EDGE}" to="{fov}" fromLane="0" toLane="0" pass="true"/>'
    )
    return "<connections>\n" + "\n".join(rows) + "\n</connections>\n"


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
    ]
    connections = connections_xml(spec)
    if connections is not None:
        (folder / "road.con.xml").write_text(connections)
        cmd += ["--connection-files", str(folder / "road.con.xml")]
    cmd += [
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
