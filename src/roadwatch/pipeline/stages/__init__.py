"""The rule stages: one module per rule family, each with its vectorised batch function and its
live state class side by side, so a rule is written once and both drivers run it.

=================  ==========================================================================
stage              what it decides
=================  ==========================================================================
:mod:`.conflicts`  encounters and their surrogate safety measures; the near-miss hits (frames
                   of an encounter with a short smoothed TTC) as their windows complete
:mod:`.pairs`      accidents and near misses (pair hits through the incident assemblers);
                   which vehicles are at an accident's scene
:mod:`.wrong_way`  wrong-way drivers: the held and latched condition, continuations
:mod:`.stops`      standing vehicles, on the shoulder, breakdowns: stopped state, stitched
                   stops, explained (queued, blocked) stops, the breakdown latch
:mod:`.speeding`   speeding and pedestrians on the road (per-row conditions)
:mod:`.tracks`     the events of all per-track rules above: runs, holds, raise and end
:mod:`.jams`       traffic jams per carriageway and their live queue updates
=================  ==========================================================================

The stages run in this order over one :class:`BatchRows` (the batch driver: every row of a
recording) or one :class:`LiveRows` (the live driver: the rows of one frame); each reads what the
stages before it left there (``in_accident``, ``preds``, ``queued``, ...) and adds its own. The
live per-track state of all stages is one structured array, :class:`TrackTable`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from roadwatch.config import Config
from roadwatch.events import Event
from roadwatch.pipeline.causes import link_causes
from roadwatch.pipeline.events import NearMisses, sort_events
from roadwatch.pipeline.stitch import merge_continued
from roadwatch.recording import Recording
from roadwatch.road.lanes import LaneMap
from roadwatch.rules.features import Features

#: Row indices -> track names (object array).
NameOf = Callable[[np.ndarray], np.ndarray]


@dataclass(eq=False)
class Signals:
    """What the stages tell the later ones, per row (filled in stage order)."""

    #: s since the row's kinematic track segment began (the driver)
    segment_age: np.ndarray = field(default_factory=lambda: np.empty(0))
    #: the near-miss hits (conflicts; batch: of the whole recording, each with the frame at which
    #: it is known; live: those known at this frame)
    near_misses: NearMisses | None = None
    #: the row's vehicle is one of an accident in progress (pairs)
    member: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=bool))
    #: ... or is within ``accident.scene_radius_m`` of one (pairs; stops extend it over stitches)
    in_accident: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=bool))
    #: caught driving the wrong way in this track segment (wrong_way)
    ww_latched: np.ndarray | None = None
    #: per per-track rule type: its per-row condition (wrong_way, stops, speeding)
    preds: dict[str, np.ndarray] = field(default_factory=dict)
    #: per rule type whose event starts elsewhere than its run: the start time per row (s)
    origins: dict[str, np.ndarray] = field(default_factory=dict)
    #: standing-run start per row, continued stops from their predecessor's (s; stops)
    stand_start: np.ndarray = field(default_factory=lambda: np.empty(0))
    #: the row is standing and queued in a driving lane (stops; counted by jams)
    queued: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=bool))
    #: (road, time s) samples -> the time of the latest head exit on a lane of that road at or
    #: before it, -inf none (stops: blocked points; a closure holds a jam, jams)
    latest_exit: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None


@dataclass(eq=False)
class BatchRows(Signals):
    """The batch driver's rows: a whole recording (rows sorted by track, time) with its features
    and frame index."""

    rec: Recording = field(default=None)  # type: ignore[assignment]
    feat: Features = field(default=None)  # type: ignore[assignment]
    fi: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int64))
    lanes: LaneMap = field(default=None)  # type: ignore[assignment]
    cfg: Config = field(default=None)  # type: ignore[assignment]
    #: time of the recording's last frame (s)
    end_time: float = -np.inf
    #: confirmed accidents' places and end times (x m, y m, s; pairs)
    sites: list[tuple[float, float, float]] = field(default_factory=list)
    #: per row, the track code (into ``rec.track_names``) whose stop it continues, -1 none
    link: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int64))

    def name_of(self, rows: np.ndarray) -> np.ndarray:
        return self.rec.track_names[self.rec.track[rows]]


@dataclass(eq=False)
class LiveRows(Signals):
    """The live driver's rows: one frame at ``t`` (s), its detections' track slots and names."""

    t: float = -np.inf
    slots: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int64))
    names: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=object))
    feat: Features = field(default=None)  # type: ignore[assignment]
    #: the rows at the scene of an accident that ended at most ``breakdown.after_accident_s``
    #: ago (pairs)
    after: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=bool))

    def name_of(self, rows: np.ndarray) -> np.ndarray:
        return self.names[rows]


class SlotState(Protocol):
    """Per-slot live state kept outside the table (run states, kinematics windows, open
    events); a ``reset(slots)`` method, where it has one, forgets fresh slots."""

    def grow(self, capacity: int) -> None: ...


class TrackTable:
    """The live per-track state of all stages: one structured array, one record per slot (a
    live track), plus the per-slot objects (:class:`SlotState`) grown and reset with it.

    A stage declares its columns with :meth:`add` (name, dtype, value of a fresh slot) before
    :meth:`build`; it reads and writes ``table.data[name][slots]`` (``data`` is replaced when the
    table grows: never keep a reference to it)."""

    def __init__(self, capacity: int) -> None:
        self.capacity = capacity
        self._fields: list[tuple[str, Any, Any]] = []
        self._members: list[SlotState] = []
        self._blank: np.ndarray | None = None
        self.data: np.ndarray = np.empty(0)

    def add(self, columns: Sequence[tuple[str, Any, Any]]) -> None:
        """Columns ``(name, dtype, fresh value)``; a dtype may be a shape tuple ``(dtype,
        shape)`` or a structured dtype."""
        if self._blank is not None:
            raise RuntimeError("TrackTable.add() after build()")
        self._fields.extend(columns)

    def member(self, obj: SlotState) -> Any:
        """Grow ``obj`` (sized for :attr:`capacity`) with the table, and reset its fresh slots
        where it has a ``reset``; returns it."""
        self._members.append(obj)
        return obj

    def build(self) -> None:
        dtype = np.dtype([(name, dt) for name, dt, _ in self._fields])
        blank = np.zeros(1, dtype=dtype)
        for name, _, fresh in self._fields:
            blank[name] = fresh
        self._blank = blank
        self.data = np.repeat(blank, self.capacity)

    def grow(self) -> None:
        """Double the capacity."""
        assert self._blank is not None
        extra = self.capacity
        self.capacity *= 2
        self.data = np.concatenate([self.data, np.repeat(self._blank, extra)])
        for m in self._members:
            m.grow(self.capacity)

    def reset(self, slots: np.ndarray) -> None:
        """``slots`` hold fresh tracks."""
        self.data[slots] = self._blank
        for m in self._members:
            if hasattr(m, "reset"):
                m.reset(slots)


def segment_age(t: np.ndarray, segment_start: np.ndarray) -> np.ndarray:
    """Per row (sorted by track, time): s since its track segment began (frame times ``t``)."""
    idx = np.arange(len(t))
    return t - t[np.maximum.accumulate(np.where(segment_start, idx, 0))]


def join_stops(events: Sequence[Event], cfg: Config) -> list[Event]:
    """:func:`~roadwatch.pipeline.stitch.merge_continued` with the config's rejoin times
    (``breakdown.rejoin_s``, ``standing.rejoin_s``) and radius (``standing.stitch_radius_m``)."""
    st = cfg.standing
    return merge_continued(events, cfg.breakdown.rejoin_s, st.stitch_radius_m, st.rejoin_s)


def final_events(events: Sequence[Event], cfg: Config) -> list[Event]:
    """The stages' final events as both drivers return them: continued stops and wrong-way
    drivers joined (:func:`~roadwatch.pipeline.stitch.merge_continued`), causes linked
    (:func:`~roadwatch.pipeline.causes.link_causes`), sorted."""
    joined = join_stops(events, cfg)
    return sort_events(link_causes(joined, cfg.traffic_jam.cause_radius_m))
