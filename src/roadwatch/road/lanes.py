"""Lane maps: lane centrelines, and the vectorised assignment of points to lanes.

A :class:`LaneMap` holds :class:`Lane` records (contract section 2): a centreline polyline in the
direction of travel, a width, a kind (``driving``, ``shoulder``, ``ramp``) and the carriageway
(``road``) it belongs to. :meth:`LaneMap.locate` assigns any batch of points to lanes:

* a point belongs to the lane whose centreline is **nearest** (Euclidean distance to the polyline),
  among the lanes whose centreline lies within half the lane width of the point;
* a point whose foot point falls beyond the first or last vertex of a lane (by more than
  :data:`END_TOLERANCE_M`) is not on that lane;
* ``s`` is the arc length (m) of the foot point from the lane's first vertex, ``d`` the signed
  lateral offset (m), **positive to the left** of the direction of travel, ``heading`` the lane's
  direction (rad, counter-clockwise from +x) at the foot point; off every lane: ``lane = -1`` and
  NaN.

Units: metres, radians, km/h for speed limits. The map frame is the metric frame of the
trajectories (not WGS84).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, overload

import numpy as np
from numba import njit

from roadwatch.errors import InputError
from roadwatch.road.georef import Georeference

#: Lane kinds in code order: ``LaneMap.kind_codes`` are indices into this tuple.
KIND_NAMES: tuple[str, ...] = ("driving", "shoulder", "ramp")
KIND_CODE: dict[str, int] = {name: i for i, name in enumerate(KIND_NAMES)}
KIND_DRIVING, KIND_SHOULDER, KIND_RAMP = 0, 1, 2
#: Road (carriageway) id of lanes that give none.
DEFAULT_ROAD = "main"
#: Kind of lanes that give none.
DEFAULT_KIND = "driving"

#: m: how far a foot point may lie before the first / after the last vertex and still count as on
#: the lane (rounding of coordinates at lane ends).
END_TOLERANCE_M = 1e-3
#: m: slack added to half the lane width in the on-lane test (floating-point rounding only).
WIDTH_TOLERANCE_M = 1e-9
#: m: how far beyond a lane's edge :meth:`LaneMap.neighbours` probes for the adjacent lane.
NEIGHBOUR_PROBE_M = 0.25
#: m: a lane merges into a neighbour (:attr:`LaneMap.merge_targets`) that runs on at least this
#: far beyond its end; its neighbours are looked for this far before its end.
MERGE_CONTINUES_M = 20.0
MERGE_PROBE_BACK_M = 1.0
#: Fractions of a lane's length at which :meth:`LaneMap.neighbours` probes (without ``s``).
NEIGHBOUR_SAMPLES: tuple[float, ...] = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)
#: Grid cells at most for the dense cell table of the spatial index; larger maps use a sorted
#: table of occupied cells instead.
DENSE_GRID_MAX_CELLS = 1 << 22
#: m: grid cell size of the spatial index is this many times the largest lane width ...
GRID_CELL_PER_WIDTH = 1.0
#: m: ... but at least this.
GRID_CELL_MIN_M = 0.5


def _ref(value: Any, name: str) -> str:
    """A lane id referenced by ``name`` (a string or an integer, kept as a string)."""
    if isinstance(value, bool) or not isinstance(value, (str, int, np.integer)) or not str(value):
        raise InputError(f"{name} must hold lane ids, got {value!r}", field=name)
    return str(value)


def _as_xy(xy: Any) -> np.ndarray:
    arr = np.array(xy, dtype=np.float64, copy=True)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise InputError(
            f"centreline must be a list of [x, y] vertices, got shape {arr.shape}", field="geometry"
        )
    return arr


@dataclass(frozen=True, eq=False, kw_only=True)
class Lane:
    """One lane: centreline ``xy`` ((n, 2) float64, m) ordered in the direction of travel.

    ``width`` m (> 0), ``kind`` one of :data:`KIND_NAMES`, ``road`` the carriageway id (lanes of
    one driving direction share it), ``speed_limit`` km/h or ``None``, ``extras`` any further
    GeoJSON properties (kept for writing back). Topology, kept as data where the source map has
    it: ``successors`` the ids of the lanes this one runs into at its last vertex, ``left`` /
    ``right`` the id of the adjacent lane on that side running the same way (or ``None``).
    Construction validates and raises :class:`~roadwatch.errors.InputError` naming the field
    (``lane_id``, ``width``, ``kind``, ``road``, ``speed_limit``, ``geometry``, ``successors``,
    ``left``, ``right``). Consecutive repeated vertices are allowed (they
    are skipped in the geometry); at least two distinct vertices are required.
    """

    lane_id: str
    width: float
    kind: str = DEFAULT_KIND
    road: str = DEFAULT_ROAD
    speed_limit: float | None = None
    xy: np.ndarray = None  # type: ignore[assignment]  # required; validated below
    extras: Mapping[str, Any] = field(default_factory=dict)
    successors: tuple[str, ...] = ()
    left: str | None = None
    right: str | None = None
    _pts: np.ndarray = field(init=False, repr=False)
    _cum: np.ndarray = field(init=False, repr=False)
    _dirs: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        lane_id = self.lane_id
        if isinstance(lane_id, bool) or not isinstance(lane_id, (str, int, np.integer)):
            raise InputError(
                f"lane id must be a string or an integer, got {lane_id!r}", field="lane_id"
            )
        lane_id = str(lane_id)
        if not lane_id.strip():
            raise InputError("lane id is empty", field="lane_id")
        width = self.width
        if isinstance(width, bool) or not isinstance(width, (int, float, np.number)):
            raise InputError(f"width must be a number in metres, got {width!r}", field="width")
        width = float(width)
        if not np.isfinite(width) or width <= 0.0:
            raise InputError(f"width must be positive and finite, got {width!r}", field="width")
        kind = self.kind
        if not isinstance(kind, str) or kind.strip().lower() not in KIND_CODE:
            raise InputError(
                f"unknown lane kind {kind!r} (expected one of {', '.join(KIND_NAMES)})",
                field="kind",
            )
        kind = kind.strip().lower()
        road = self.road
        if isinstance(road, bool) or not isinstance(road, (str, int, np.integer)) or not str(road):
            raise InputError(f"road must be a non-empty string, got {road!r}", field="road")
        road = str(road)
        limit = self.speed_limit
        if limit is not None:
            if isinstance(limit, bool) or not isinstance(limit, (int, float, np.number)):
                raise InputError(
                    f"speed limit must be a number in km/h, got {limit!r}", field="speed_limit"
                )
            limit = float(limit)
            if not np.isfinite(limit) or limit <= 0.0:
                raise InputError(
                    f"speed limit must be positive, got {limit!r}", field="speed_limit"
                )
        if self.xy is None:
            raise InputError("centreline missing", field="geometry")
        try:
            xy = _as_xy(self.xy)
        except (TypeError, ValueError) as err:
            if isinstance(err, InputError):
                raise
            raise InputError(
                "centreline must be a list of [x, y] number pairs", field="geometry"
            ) from None
        if not np.isfinite(xy).all():
            raise InputError("centreline has a NaN or infinite coordinate", field="geometry")
        keep = np.ones(len(xy), dtype=bool)
        keep[1:] = np.any(xy[1:] != xy[:-1], axis=1)
        pts = xy[keep]
        if len(pts) < 2:
            raise InputError(
                "centreline needs at least two distinct vertices (degenerate line)",
                field="geometry",
            )
        xy.flags.writeable = False
        successors = tuple(_ref(v, "successors") for v in self.successors)
        left = None if self.left is None else _ref(self.left, "left")
        right = None if self.right is None else _ref(self.right, "right")
        pts = np.ascontiguousarray(pts)
        pts.flags.writeable = False
        seg = np.diff(pts, axis=0)
        seglen = np.hypot(seg[:, 0], seg[:, 1])
        dirs = seg / seglen[:, None]
        dirs.flags.writeable = False
        cum = np.concatenate([[0.0], np.cumsum(seglen)])
        cum.flags.writeable = False
        for name, value in (
            ("lane_id", lane_id),
            ("width", width),
            ("kind", kind),
            ("road", road),
            ("speed_limit", limit),
            ("xy", xy),
            ("extras", dict(self.extras)),
            ("successors", successors),
            ("left", left),
            ("right", right),
            ("_pts", pts),
            ("_cum", cum),
            ("_dirs", dirs),
        ):
            object.__setattr__(self, name, value)

    @property
    def length(self) -> float:
        """Length of the centreline in m."""
        return float(self._cum[-1])

    @property
    def kind_code(self) -> int:
        """Index of ``kind`` in :data:`KIND_NAMES`."""
        return KIND_CODE[self.kind]

    def _segment_of(self, s: np.ndarray) -> np.ndarray:
        k = np.searchsorted(self._cum, s, side="right") - 1
        return np.clip(k, 0, len(self._dirs) - 1)

    def point_at(
        self, s: float | np.ndarray, d: float | np.ndarray = 0.0
    ) -> tuple[np.ndarray, np.ndarray]:
        """Map point ``(x, y)`` (m) at arc length ``s`` (m) and lateral offset ``d`` (m, + left).

        Vectorised over ``s`` and ``d`` (broadcast). ``s`` outside ``[0, length]`` extends the
        first / last segment in a straight line. The offset is taken along the normal of the
        segment that contains ``s``.
        """
        s_arr, d_arr = np.broadcast_arrays(
            np.asarray(s, dtype=np.float64), np.asarray(d, dtype=np.float64)
        )
        k = self._segment_of(s_arr)
        u = self._dirs[k]
        along = s_arr - self._cum[k]
        base = self._pts[k]
        x = base[..., 0] + along * u[..., 0] - d_arr * u[..., 1]
        y = base[..., 1] + along * u[..., 1] + d_arr * u[..., 0]
        return x, y

    def heading_at(self, s: float | np.ndarray) -> np.ndarray:
        """Direction of travel (rad, counter-clockwise from +x) at arc length ``s`` (m)."""
        k = self._segment_of(np.asarray(s, dtype=np.float64))
        u = self._dirs[k]
        return np.arctan2(u[..., 1], u[..., 0])

    def with_changes(self, **changes: Any) -> Lane:
        """A copy with some fields replaced (validated again)."""
        values: dict[str, Any] = {
            "lane_id": self.lane_id,
            "width": self.width,
            "kind": self.kind,
            "road": self.road,
            "speed_limit": self.speed_limit,
            "xy": self.xy,
            "extras": self.extras,
            "successors": self.successors,
            "left": self.left,
            "right": self.right,
        }
        values.update(changes)
        return Lane(**values)


@dataclass(frozen=True, eq=False, kw_only=True)
class LaneLocation:
    """Where points lie on a lane map; all arrays have one entry per point.

    ``lane`` int32 index into the map's lanes, ``-1`` off every lane; ``s`` m along the lane
    from its first vertex; ``d`` m signed lateral offset from the centreline, positive to the left
    of the direction of travel; ``heading`` rad (counter-clockwise from +x) of the lane at the foot
    point. ``s``, ``d`` and ``heading`` are NaN off-lane.
    """

    lane: np.ndarray
    s: np.ndarray
    d: np.ndarray
    heading: np.ndarray

    @property
    def on_lane(self) -> np.ndarray:
        """Boolean array: the point lies on some lane."""
        return self.lane >= 0

    def __len__(self) -> int:
        return len(self.lane)


@dataclass(frozen=True, kw_only=True)
class _Segments:
    """All non-degenerate centreline segments of a map, concatenated, plus a uniform grid index."""

    ax: np.ndarray
    ay: np.ndarray
    ux: np.ndarray
    uy: np.ndarray
    length: np.ndarray
    s0: np.ndarray
    lane: np.ndarray
    half_width: np.ndarray
    heading: np.ndarray
    first: np.ndarray
    last: np.ndarray
    # grid
    x0: float
    y0: float
    cell: float
    nx: int
    ny: int
    dense: bool
    keys: np.ndarray  # occupied cell keys (sparse) or empty (dense)
    offsets: np.ndarray  # CSR offsets into cand, per dense cell or per occupied key
    cand: np.ndarray  # segment indices


def _build_segments(lanes: Sequence[Lane], margin: float) -> _Segments:
    parts = []
    for i, lane in enumerate(lanes):
        pts = lane._pts
        n = len(pts) - 1
        seglen = np.diff(lane._cum)
        parts.append(
            (
                pts[:-1, 0],
                pts[:-1, 1],
                lane._dirs[:, 0],
                lane._dirs[:, 1],
                seglen,
                lane._cum[:-1],
                np.full(n, i, dtype=np.int32),
                np.full(n, lane.width / 2.0),
                np.arange(n) == 0,
                np.arange(n) == n - 1,
            )
        )
    cols = [np.concatenate(c) for c in zip(*parts, strict=True)]
    ax, ay, ux, uy, length, s0, lane_of, half, first, last = cols
    heading = np.arctan2(uy, ux)
    bx, by = ax + ux * length, ay + uy * length
    pad = half + margin + END_TOLERANCE_M + WIDTH_TOLERANCE_M
    max_width = max(lane.width for lane in lanes)
    cell = max(GRID_CELL_PER_WIDTH * max_width, GRID_CELL_MIN_M)
    x0 = float(min(ax.min(), bx.min()) - pad.max() - cell)
    y0 = float(min(ay.min(), by.min()) - pad.max() - cell)
    x1 = float(max(ax.max(), bx.max()) + pad.max() + cell)
    y1 = float(max(ay.max(), by.max()) + pad.max() + cell)
    nx = int(np.ceil((x1 - x0) / cell)) + 1
    ny = int(np.ceil((y1 - y0) / cell)) + 1
    # Split every segment into pieces no longer than one cell, so that a long diagonal segment
    # registers only in the cells along it, not in its whole bounding box.
    pieces = np.maximum(np.ceil(length / cell).astype(np.int64), 1)
    seg_of_piece = np.repeat(np.arange(len(ax)), pieces)
    first_piece = np.cumsum(pieces) - pieces
    k = np.arange(len(seg_of_piece)) - np.repeat(first_piece, pieces)
    frac0 = k / pieces[seg_of_piece]
    frac1 = (k + 1) / pieces[seg_of_piece]
    px0 = ax[seg_of_piece] + (bx - ax)[seg_of_piece] * frac0
    py0 = ay[seg_of_piece] + (by - ay)[seg_of_piece] * frac0
    px1 = ax[seg_of_piece] + (bx - ax)[seg_of_piece] * frac1
    py1 = ay[seg_of_piece] + (by - ay)[seg_of_piece] * frac1
    ppad = pad[seg_of_piece]
    ix0 = np.floor((np.minimum(px0, px1) - ppad - x0) / cell).astype(np.int64)
    ix1 = np.floor((np.maximum(px0, px1) + ppad - x0) / cell).astype(np.int64)
    iy0 = np.floor((np.minimum(py0, py1) - ppad - y0) / cell).astype(np.int64)
    iy1 = np.floor((np.maximum(py0, py1) + ppad - y0) / cell).astype(np.int64)
    wx = ix1 - ix0 + 1
    wy = iy1 - iy0 + 1
    ncell = wx * wy
    piece_rep = np.repeat(np.arange(len(ix0)), ncell)
    local = np.arange(len(piece_rep)) - np.repeat(np.cumsum(ncell) - ncell, ncell)
    cx = ix0[piece_rep] + local // wy[piece_rep]
    cy = iy0[piece_rep] + local % wy[piece_rep]
    key = cx * ny + cy
    nseg = len(ax)
    pair = np.unique(key * nseg + seg_of_piece[piece_rep])
    key = pair // nseg
    cand = (pair % nseg).astype(np.int32)
    dense = nx * ny <= DENSE_GRID_MAX_CELLS
    if dense:
        counts = np.bincount(key, minlength=nx * ny)
        keys = np.empty(0, dtype=np.int64)
    else:
        keys, counts = np.unique(key, return_counts=True)
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    return _Segments(
        ax=ax,
        ay=ay,
        ux=ux,
        uy=uy,
        length=length,
        s0=s0,
        lane=lane_of,
        half_width=half,
        heading=heading,
        first=first,
        last=last,
        x0=x0,
        y0=y0,
        cell=cell,
        nx=nx,
        ny=ny,
        dense=dense,
        keys=keys,
        offsets=offsets,
        cand=cand,
    )


@njit(cache=True)
def _locate_points(
    x,
    y,
    ax,
    ay,
    ux,
    uy,
    length,
    s0,
    seg_lane,
    half_width,
    heading,
    first,
    last,
    slack,
    end_tol,
    x0,
    y0,
    cell,
    nx,
    ny,
    dense,
    keys,
    offsets,
    cand,
    lane_out,
    s_out,
    d_out,
    heading_out,
):  # pragma: no cover - compiled
    """:meth:`LaneMap.locate` for every point (one compiled loop, any number of points): the
    point's grid cell holds, sorted by segment id (so lane by lane), every segment near enough
    to matter. Per lane the nearest segment (the first at the minimum) decides whether the point
    is on it; of the lanes it is on, the nearest wins (the first at the minimum)."""
    for i in range(len(x)):
        fx = (x[i] - x0) / cell
        fy = (y[i] - y0) / cell
        if not (fx >= 0 and fx < nx and fy >= 0 and fy < ny):  # also NaN
            continue
        key = int(fx) * ny + int(fy)
        if dense:
            lo, hi = offsets[key], offsets[key + 1]
        else:
            p = np.searchsorted(keys, key)
            if p >= len(keys) or keys[p] != key:
                continue
            lo, hi = offsets[p], offsets[p + 1]
        best_d2 = np.inf
        best = -1
        best_tc = 0.0
        cur = -1
        g_d2 = np.inf
        g_seg = -1
        g_t = g_tc = 0.0
        for c in range(lo, hi + 1):
            seg = cand[c] if c < hi else -1
            ln = seg_lane[seg] if seg >= 0 else -1
            if ln != cur:  # close the previous lane's group
                if g_seg >= 0:
                    lim = half_width[g_seg] + slack
                    ok = g_d2 <= lim * lim
                    ok = ok and not (first[g_seg] and g_t < -end_tol)
                    ok = ok and not (last[g_seg] and g_t > length[g_seg] + end_tol)
                    if ok and g_d2 < best_d2:
                        best_d2, best, best_tc = g_d2, g_seg, g_tc
                cur = ln
                g_d2 = np.inf
                g_seg = -1
            if seg < 0:
                break
            rx = x[i] - ax[seg]
            ry = y[i] - ay[seg]
            t = rx * ux[seg] + ry * uy[seg]
            tc = min(max(t, 0.0), length[seg])
            ex = rx - tc * ux[seg]
            ey = ry - tc * uy[seg]
            d2 = ex * ex + ey * ey
            if d2 < g_d2:
                g_d2, g_seg, g_t, g_tc = d2, seg, t, tc
        if best < 0:
            continue
        lane_out[i] = seg_lane[best]
        s_out[i] = s0[best] + best_tc
        dist = np.sqrt(best_d2)
        rx = x[i] - ax[best]
        ry = y[i] - ay[best]
        cross = ux[best] * ry - uy[best] * rx  # > 0: left of the direction of travel
        d_out[i] = -dist if cross < 0.0 else dist
        heading_out[i] = heading[best]


class LaneMap:
    """An immutable set of lanes with per-lane arrays and vectorised point location.

    Per-lane attributes (index ``i`` = position in ``lanes``): ``lane_ids`` (tuple of str),
    ``kinds`` (tuple of str), ``kind_codes`` (int8 into :data:`KIND_NAMES`), ``is_driving``,
    ``is_shoulder``, ``is_ramp`` (bool arrays), ``roads`` (tuple of str, the road of each lane),
    ``road_index`` (int32 into ``road_names``, the distinct roads in order of first appearance),
    ``widths`` (m), ``speed_limits`` (km/h, NaN where none), ``lengths`` (m). ``georef`` (a
    :class:`~roadwatch.road.georef.Georeference` or ``None``) says where the metric frame is on
    Earth. Successor and adjacency references must name lanes of the map.
    """

    def __init__(self, lanes: Iterable[Lane], georef: Georeference | None = None) -> None:
        lanes = tuple(lanes)
        if not lanes:
            raise InputError("lane map has no lanes", field="features")
        seen: dict[str, int] = {}
        for i, lane in enumerate(lanes):
            if not isinstance(lane, Lane):
                raise TypeError(f"lanes[{i}] is not a Lane: {type(lane).__name__}")
            if lane.lane_id in seen:
                raise InputError(
                    f"duplicate lane id {lane.lane_id!r} (also lane {seen[lane.lane_id]})",
                    field="lane_id",
                    row=i,
                )
            seen[lane.lane_id] = i
        for i, lane in enumerate(lanes):
            refs = [("successors", r) for r in lane.successors]
            for name, ref in (*refs, ("left", lane.left), ("right", lane.right)):
                if ref is not None and ref not in seen:
                    raise InputError(f"{name}: no lane {ref!r}", field=name, row=i)
        self.georef = georef
        self._lanes = lanes
        self._index = seen
        self.lane_ids: tuple[str, ...] = tuple(lane.lane_id for lane in lanes)
        self.kinds: tuple[str, ...] = tuple(lane.kind for lane in lanes)
        self.kind_codes = _frozen(np.array([KIND_CODE[k] for k in self.kinds], dtype=np.int8))
        self.is_driving = _frozen(self.kind_codes == KIND_DRIVING)
        self.is_shoulder = _frozen(self.kind_codes == KIND_SHOULDER)
        self.is_ramp = _frozen(self.kind_codes == KIND_RAMP)
        self.roads: tuple[str, ...] = tuple(lane.road for lane in lanes)
        self.road_names: tuple[str, ...] = tuple(dict.fromkeys(self.roads))
        road_code = {r: i for i, r in enumerate(self.road_names)}
        self.road_index = _frozen(np.array([road_code[r] for r in self.roads], dtype=np.int32))
        self.widths = _frozen(np.array([lane.width for lane in lanes], dtype=np.float64))
        self.speed_limits = _frozen(
            np.array(
                [np.nan if lane.speed_limit is None else lane.speed_limit for lane in lanes],
                dtype=np.float64,
            )
        )
        self.lengths = _frozen(np.array([lane.length for lane in lanes], dtype=np.float64))
        self._indexes: dict[float, _Segments] = {}

    # -- container -------------------------------------------------------------------------

    @property
    def lanes(self) -> tuple[Lane, ...]:
        """The lanes, in map order."""
        return self._lanes

    def __len__(self) -> int:
        return len(self._lanes)

    def __iter__(self) -> Iterator[Lane]:
        return iter(self._lanes)

    def __getitem__(self, i: int) -> Lane:
        return self._lanes[i]

    def __repr__(self) -> str:
        return f"LaneMap({len(self)} lanes, roads {list(self.road_names)})"

    def lane(self, i: int) -> Lane:
        """The lane at index ``i``."""
        return self._lanes[i]

    def index_of(self, lane_id: str | int) -> int:
        """Index of the lane with this id (``KeyError`` if there is none)."""
        try:
            return self._index[str(lane_id)]
        except KeyError:
            raise KeyError(f"no lane with id {lane_id!r}") from None

    def lane_id_array(self) -> np.ndarray:
        """Lane ids as a numpy object array (index it with ``LaneLocation.lane`` where on-lane)."""
        return np.array(self.lane_ids, dtype=object)

    def ids_of(self, lane: np.ndarray | LaneLocation) -> np.ndarray:
        """Lane ids (object array) for lane indices or a :class:`LaneLocation`; ``None`` off-lane."""
        index = lane.lane if isinstance(lane, LaneLocation) else np.asarray(lane)
        ids = np.array((*self.lane_ids, None), dtype=object)
        return ids[np.where(index >= 0, index, len(self.lane_ids))]

    @cached_property
    def bounds(self) -> tuple[float, float, float, float]:
        """``(min_x, min_y, max_x, max_y)`` m: a box holding every point that can be on a lane.

        It is the box of all centreline vertices, each padded by half its lane's width.
        """
        lo = np.min([lane.xy.min(axis=0) - lane.width / 2.0 for lane in self._lanes], axis=0)
        hi = np.max([lane.xy.max(axis=0) + lane.width / 2.0 for lane in self._lanes], axis=0)
        return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])

    def lanes_of_road(self, road: str) -> np.ndarray:
        """Indices of the lanes of one road (carriageway)."""
        return np.flatnonzero(np.asarray(self.roads, dtype=object) == road)

    @cached_property
    def successor_index(self) -> tuple[tuple[int, ...], ...]:
        """Per lane the indices of its successor lanes (from ``Lane.successors``)."""
        return tuple(tuple(self._index[r] for r in lane.successors) for lane in self._lanes)

    @cached_property
    def predecessor_index(self) -> tuple[tuple[int, ...], ...]:
        """Per lane the indices of the lanes that have it as a successor."""
        preds: list[list[int]] = [[] for _ in self._lanes]
        for i, succ in enumerate(self.successor_index):
            for j in succ:
                preds[j].append(i)
        return tuple(tuple(p) for p in preds)

    # -- location --------------------------------------------------------------------------

    def _grid(self, margin: float) -> _Segments:
        index = self._indexes.get(margin)
        if index is None:
            index = self._indexes[margin] = _build_segments(self._lanes, margin)
        return index

    def locate(
        self, x: np.ndarray | float, y: np.ndarray | float, *, margin: float = 0.0
    ) -> LaneLocation:
        """Assign points (m, map frame) to lanes; vectorised over any number of points.

        The rule (see the module docstring): nearest centreline among the lanes within half
        their width of the point and not beyond their ends. NaN points are off-lane.
        ``margin`` (m, >= 0) widens every lane by that much on each side (the contract rule is
        ``margin=0``; a small margin closes slivers between lanes whose widths are averages).
        """
        margin = float(margin)
        if not margin >= 0.0:
            raise ValueError(f"margin must be >= 0 m, got {margin!r}")
        g = self._grid(margin)
        x = np.ascontiguousarray(x, dtype=np.float64).ravel()
        y = np.ascontiguousarray(y, dtype=np.float64).ravel()
        if x.shape != y.shape:
            raise ValueError(f"x and y differ in length ({len(x)} != {len(y)})")
        n = len(x)
        lane = np.full(n, -1, dtype=np.int32)
        s = np.full(n, np.nan)
        d = np.full(n, np.nan)
        heading = np.full(n, np.nan)
        _locate_points(
            x, y, g.ax, g.ay, g.ux, g.uy, g.length, g.s0, g.lane, g.half_width, g.heading,
            g.first, g.last, margin + WIDTH_TOLERANCE_M, END_TOLERANCE_M, g.x0, g.y0, g.cell,
            g.nx, g.ny, g.dense, g.keys, g.offsets, g.cand, lane, s, d, heading,
        )  # fmt: skip
        return LaneLocation(lane=lane, s=s, d=d, heading=heading)

    # -- neighbours ------------------------------------------------------------------------

    @overload
    def neighbours(self, i: int, s: None = None) -> tuple[int, int]: ...

    @overload
    def neighbours(self, i: int, s: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...

    def neighbours(
        self, i: int, s: float | np.ndarray | None = None
    ) -> tuple[int, int] | tuple[np.ndarray, np.ndarray]:
        """Left and right neighbour lane of lane ``i`` on the same road (index, or -1 for none).

        Probes just beyond each edge (:data:`NEIGHBOUR_PROBE_M`) and takes the lane found there if
        it is on the same road and runs the same way. Without ``s`` the answer is the lane found
        most often at the arc lengths :data:`NEIGHBOUR_SAMPLES` of the lane (an int pair); with
        ``s`` (m, array) it is per arc length (a pair of int32 arrays).
        """
        lane = self._lanes[i]
        if s is None:
            probe_s = np.asarray(NEIGHBOUR_SAMPLES) * lane.length
        else:
            probe_s = np.asarray(s, dtype=np.float64)
        offset = lane.width / 2.0 + NEIGHBOUR_PROBE_M
        counted: list[int] = []
        per_s: list[np.ndarray] = []
        for side in (1.0, -1.0):
            px, py = lane.point_at(probe_s, side * offset)
            where = self.locate(px, py)
            j = where.lane.reshape(np.shape(probe_s))
            own_heading = lane.heading_at(probe_s)
            same_way = np.cos(where.heading.reshape(np.shape(probe_s)) - own_heading) > 0.0
            ok = (j >= 0) & (j != i) & same_way
            ok &= self.road_index[np.maximum(j, 0)] == self.road_index[i]
            j = np.where(ok, j, -1).astype(np.int32)
            if s is None:
                valid = j[j >= 0]
                counted.append(int(np.bincount(valid).argmax()) if len(valid) else -1)
            else:
                per_s.append(j)
        if s is None:
            return counted[0], counted[1]
        return per_s[0], per_s[1]

    @cached_property
    def neighbour_table(self) -> np.ndarray:
        """(n_lanes, 2) int32: left and right neighbour of every lane (see :meth:`neighbours`)."""
        table = np.array([self.neighbours(i) for i in range(len(self))], dtype=np.int32)
        table.flags.writeable = False
        return table

    @cached_property
    def merge_targets(self) -> np.ndarray:
        """(n_lanes,) int32: the lane each lane merges into at its end (-1: none) — a lane
        without successors whose left (else right) neighbour at its end runs on for at least
        :data:`MERGE_CONTINUES_M` beyond it: an acceleration lane that ends beside the
        carriageway (parallel or tapering). A lane ending at a joint (its neighbours end there
        too) or at the edge of the map merges into nothing."""
        out = np.full(len(self), -1, dtype=np.int32)
        for i, lane in enumerate(self._lanes):
            if lane.successors or lane.length <= MERGE_PROBE_BACK_M:
                continue
            at = np.array([lane.length - MERGE_PROBE_BACK_M])
            offset = lane.width / 2.0 + NEIGHBOUR_PROBE_M
            for side, j_arr in zip((1.0, -1.0), self.neighbours(i, at), strict=True):
                j = int(j_arr[0])
                if j < 0:
                    continue
                px, py = lane.point_at(at, side * offset)
                s_j = float(self.locate(px, py).s[0])  # where beside the end the neighbour is
                if self._lanes[j].length - s_j >= MERGE_CONTINUES_M + MERGE_PROBE_BACK_M:
                    out[i] = j
                    break
        out.flags.writeable = False
        return out

    @cached_property
    def open_ends(self) -> np.ndarray:
        """(n_lanes, 2) bool: the lane's start / end opens onto unmapped space — no lane of the
        map lies :data:`NEIGHBOUR_PROBE_M` beyond it on its centreline (a lane continued by
        another, e.g. at a segment joint, has no open end there)."""
        out = np.zeros((len(self), 2), dtype=bool)
        for i, lane in enumerate(self._lanes):
            px, py = lane.point_at(np.array([-NEIGHBOUR_PROBE_M, lane.length + NEIGHBOUR_PROBE_M]))
            out[i] = self.locate(px, py).lane < 0
        out.flags.writeable = False
        return out


def _frozen(arr: np.ndarray) -> np.ndarray:
    arr.flags.writeable = False
    return arr


def straight_road(
    n_lanes: int = 3,
    lane_width: float = 3.75,
    length: float = 1000.0,
    shoulder_width: float = 3.5,
    heading: float = 0.0,
    origin: tuple[float, float] = (0.0, 0.0),
    road: str = "main",
    speed_limit: float | None = 130.0,
    both_directions: bool = False,
) -> LaneMap:
    """A straight motorway carriageway: ``n_lanes`` driving lanes and a hard shoulder on the right.

    Geometry: the carriageway runs from ``origin`` (m) along ``heading`` (rad, counter-clockwise
    from +x) for ``length`` m. ``origin`` is on the **outer (right) edge** of the hard shoulder,
    so the lanes lie to the left of the line through ``origin`` along ``heading``: the shoulder
    (id ``"shoulder"``, width ``shoulder_width``; omitted when ``shoulder_width`` is 0) at
    lateral offset ``shoulder_width / 2``, then lanes ``"1"`` (the outer, right-hand driving lane)
    to ``"n"`` (the inner, left-hand one), each ``lane_width`` wide. Lanes are listed ``"1"`` …
    ``"n"``, then ``"shoulder"``.

    ``both_directions=True`` adds the opposite carriageway, mirrored about the left edge of the
    first one (no median gap): its lanes run against ``heading``, its shoulder on its own right
    (the far side). The roads are then ``"<road>_a"`` (along ``heading``) and ``"<road>_b"``
    (against it); lane ids of the second carriageway get the suffix ``"_b"`` (``"1_b"`` …,
    ``"shoulder_b"``), those of the first stay ``"1"`` … ``"shoulder"``. ``speed_limit`` km/h
    applies to every lane (``None``: no limit).
    """
    if int(n_lanes) != n_lanes or n_lanes < 1:
        raise ValueError(f"n_lanes must be a positive integer, got {n_lanes!r}")
    if not lane_width > 0 or not length > 0 or not shoulder_width >= 0:
        raise ValueError("lane_width and length must be positive, shoulder_width non-negative")
    n_lanes = int(n_lanes)
    ox, oy = float(origin[0]), float(origin[1])
    ux, uy = np.cos(heading), np.sin(heading)
    nx, ny = -uy, ux  # left normal of the travel direction
    total = shoulder_width + n_lanes * lane_width

    def carriageway(suffix: str, road_id: str, reverse: bool) -> list[Lane]:
        specs: list[tuple[str, str, float, float]] = []  # id, kind, width, offset to the left
        for k in range(n_lanes):
            specs.append(
                (str(k + 1), "driving", lane_width, shoulder_width + (k + 0.5) * lane_width)
            )
        if shoulder_width > 0:
            specs.append(("shoulder", "shoulder", shoulder_width, shoulder_width / 2.0))
        lanes = []
        for lane_id, kind, width, off in specs:
            if reverse:
                off = 2.0 * total - off
            start = np.array([ox + off * nx, oy + off * ny])
            end = start + length * np.array([ux, uy])
            xy = np.stack([end, start]) if reverse else np.stack([start, end])
            lanes.append(
                Lane(
                    lane_id=lane_id + suffix,
                    width=width,
                    kind=kind,
                    road=road_id,
                    speed_limit=speed_limit,
                    xy=xy,
                )
            )
        return lanes

    if not both_directions:
        return LaneMap(carriageway("", road, reverse=False))
    return LaneMap(
        carriageway("", f"{road}_a", reverse=False) + carriageway("_b", f"{road}_b", reverse=True)
    )
