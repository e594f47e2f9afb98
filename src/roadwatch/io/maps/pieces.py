"""Lane pieces of an HD map chained into the lanes of a :class:`~roadwatch.road.lanes.LaneMap`.

Every HD-map format cuts a lane into pieces (CommonRoad and Lanelet2 lanelets, the lanes of SUMO
edges and junctions). A :class:`Piece` is one of them: its centreline in the direction of travel,
its width at each vertex, its kind, speed limit and links. :func:`lanes_from_pieces` joins a
piece to its successor where the link is one to one (the piece has exactly that successor, the
successor exactly that predecessor) and kind and speed limit agree; each chain is one lane:

* centreline: the pieces' centrelines concatenated (a repeated joint vertex is skipped);
* ``width``: the mean of the vertex widths (m), with ``width_min`` / ``width_max`` kept as extra
  properties, and the pieces' source ids as the extra property named by ``pieces_key``;
* the lane id from the chain (a repeated one gets ``.2``, ``.3``, …: an OpenDRIVE lane whose lane
  sections are not chained, e.g. where the speed limit changes);
* ``successors``: the lanes that begin with a successor piece of the last piece;
  ``left`` / ``right``: the lane holding most of the pieces' left (right) neighbours;
* ``road``: lanes connected through successor or same-direction adjacency links form one
  carriageway, named ``R1``, ``R2``, … in map order.

:func:`centreline` makes a centreline from a left and a right bound.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from roadwatch.errors import InputError
from roadwatch.road.georef import Georeference
from roadwatch.road.lanes import Lane, LaneMap

#: Decimals of the width properties written (mm).
WIDTH_DECIMALS = 3


@dataclass(frozen=True, eq=False)
class Piece:
    """One lane piece: ``xy`` (n, 2) m in the direction of travel, ``widths`` (n,) m per vertex.

    ``piece_id`` unique within the map; ``ref`` the id as the source spells it (kept in the lane's
    extras); ``successors`` / ``left`` / ``right`` piece ids (references to pieces that are not
    in the map are ignored: lanes of kinds roadwatch does not keep).
    """

    piece_id: str
    xy: np.ndarray
    widths: np.ndarray
    kind: str
    ref: Any = None
    speed_limit: float | None = None
    successors: tuple[str, ...] = ()
    left: str | None = None
    right: str | None = None
    extras: Mapping[str, Any] = field(default_factory=dict)


def centreline(left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centreline (n, 2) and widths (n,) in m between two bounds running the same way.

    Bounds with equally many vertices are paired vertex by vertex (CommonRoad's rule); otherwise
    both are sampled at the union of their relative arc-length positions and paired there.
    """
    left, right = paired(left, right)
    return (left + right) / 2.0, np.hypot(*(left - right).T)


def paired(left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The two bounds with equally many vertices, paired as :func:`centreline` pairs them."""
    left = np.asarray(left, dtype=np.float64)
    right = np.asarray(right, dtype=np.float64)
    if len(left) != len(right):
        params = np.union1d(_relative_arc(left), _relative_arc(right))
        left, right = _sample(left, params), _sample(right, params)
    return left, right


def _relative_arc(xy: np.ndarray) -> np.ndarray:
    cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    return cum / cum[-1] if cum[-1] > 0 else np.linspace(0.0, 1.0, len(xy))


def _sample(xy: np.ndarray, params: np.ndarray) -> np.ndarray:
    at = _relative_arc(xy)
    return np.stack([np.interp(params, at, xy[:, 0]), np.interp(params, at, xy[:, 1])], axis=1)


def lanes_from_pieces(
    pieces: Sequence[Piece],
    *,
    source: str,
    lane_id: Callable[[list[Piece]], str] | None = None,
    pieces_key: str = "lanelets",
    georef: Georeference | None = None,
) -> LaneMap:
    """Chain ``pieces`` into lanes (module docstring) and build the :class:`LaneMap`.

    ``lane_id`` names a lane from its chain of pieces (default: the piece ids joined with
    ``-``); ``pieces_key`` is the extra property that lists the pieces' ``ref``. Raises
    :class:`InputError` for a map without pieces.
    """
    if not pieces:
        raise InputError("map has no lanes of a kind roadwatch keeps", source=source)
    by_id = {p.piece_id: p for p in pieces}
    succ = {p.piece_id: [s for s in p.successors if s in by_id] for p in pieces}
    pred: dict[str, list[str]] = {p.piece_id: [] for p in pieces}
    for pid, nexts in succ.items():
        for s in nexts:
            pred[s].append(pid)

    def continues(a: Piece, b_id: str) -> bool:
        b = by_id[b_id]
        return pred[b_id] == [a.piece_id] and b.kind == a.kind and b.speed_limit == a.speed_limit

    nxt = {pid: s[0] for pid, s in succ.items() if len(s) == 1 and continues(by_id[pid], s[0])}
    has_prev = set(nxt.values())
    heads = [p.piece_id for p in pieces if p.piece_id not in has_prev]
    chains: list[list[Piece]] = []
    seen: set[str] = set()
    for start in heads + [p.piece_id for p in pieces]:  # the second pass picks up rings
        if start in seen:
            continue
        chain, pid = [], start
        while pid is not None and pid not in seen:
            seen.add(pid)
            chain.append(by_id[pid])
            pid = nxt.get(pid)
        chains.append(chain)
    ids = _unique(
        ["-".join(p.piece_id for p in c) if lane_id is None else lane_id(c) for c in chains]
    )
    lane_of = {p.piece_id: i for i, c in enumerate(chains) for p in c}
    roads = _roads(chains, lane_of, succ)
    lanes = []
    for i, chain in enumerate(chains):
        xy = np.concatenate([p.xy for p in chain])
        widths = np.concatenate([p.widths for p in chain])
        head = chain[0]
        extras = {
            pieces_key: [p.ref for p in chain],
            "width_min": round(float(widths.min()), WIDTH_DECIMALS),
            "width_max": round(float(widths.max()), WIDTH_DECIMALS),
        }
        for p in chain:
            extras.update(p.extras)
        sides = [_side(chain, lane_of, i, side) for side in ("left", "right")]
        try:
            lanes.append(
                Lane(
                    lane_id=ids[i],
                    width=round(float(widths.mean()), WIDTH_DECIMALS),
                    kind=head.kind,
                    road=roads[i],
                    speed_limit=head.speed_limit,
                    xy=xy,
                    extras=extras,
                    successors=tuple(
                        dict.fromkeys(ids[lane_of[s]] for s in succ[chain[-1].piece_id])
                    ),
                    left=None if sides[0] is None else ids[sides[0]],
                    right=None if sides[1] is None else ids[sides[1]],
                )
            )
        except InputError as err:
            raise InputError(
                f"lane {ids[i]}: {err.reason}", source=source, field=err.field
            ) from None
    return LaneMap(lanes, georef=georef)


def _unique(ids: list[str]) -> list[str]:
    """Ids made unique: a repeated id gets ``.2``, ``.3``, … in map order."""
    seen: Counter[str] = Counter()
    out = []
    for lane_id in ids:
        seen[lane_id] += 1
        out.append(lane_id if seen[lane_id] == 1 else f"{lane_id}.{seen[lane_id]}")
    return out


def _side(chain: list[Piece], lane_of: dict[str, int], own: int, side: str) -> int | None:
    votes = Counter(
        lane_of[ref]
        for p in chain
        if (ref := getattr(p, side)) is not None and ref in lane_of and lane_of[ref] != own
    )
    return votes.most_common(1)[0][0] if votes else None


def _roads(
    chains: list[list[Piece]], lane_of: dict[str, int], succ: dict[str, list[str]]
) -> list[str]:
    parent = list(range(len(chains)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i, chain in enumerate(chains):
        for p in chain:
            links = [*succ[p.piece_id], p.left, p.right]
            for ref in links:
                if ref is not None and ref in lane_of:
                    parent[root(lane_of[ref])] = root(i)
    names: dict[int, str] = {}
    return [names.setdefault(root(i), f"R{len(names) + 1}") for i in range(len(chains))]
