"""The live driver: one frame at a time, bounded memory, bounded delay.

Each pushed frame goes through the same kinematics window and features as the batch driver, then
through the same rule stages (:mod:`roadwatch.pipeline.stages`), each with its live state: O(1)
per live track (a slot of one :class:`~roadwatch.pipeline.stages.TrackTable`: its last
``max_samples`` samples, the state of each run, the last time it moved fast, ...). A track unseen
for longer than :attr:`Config.max_lookback_s` is forgotten (its slot reused), so memory depends on
the number of live tracks, not on the length of the stream. No decision waits for a track to
end: every event is raised at the frame where its condition (with its bounded hold or horizon)
is met.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from typing import Any

import numpy as np

from roadwatch.classes import DEFAULT_SIZE_TABLE, class_codes
from roadwatch.config import Config, load_config
from roadwatch.errors import InputError
from roadwatch.events import Event
from roadwatch.pipeline.events import Update
from roadwatch.pipeline.stages import (
    LiveRows,
    TrackTable,
    final_events,
    jams,
    pairs,
    speeding,
    stops,
    tracks,
)
from roadwatch.pipeline.stages import conflicts as conflicts_stage
from roadwatch.pipeline.stages import wrong_way as ww_stage
from roadwatch.recording import Recording
from roadwatch.road.kinematics import KinematicsState
from roadwatch.road.lanes import LaneMap
from roadwatch.rules.features import Frames, compute_features
from roadwatch.rules.ssm import Conflict

#: Initial number of track slots (grows by doubling).
INITIAL_SLOTS = 64
#: The layout of a detector's state: a pickled detector of another layout cannot go on (a
#: checkpoint of an older roadwatch; the service then starts an empty one).
STATE_LAYOUT = 3


class StreamDetector:
    """Live detector: :meth:`push` one frame at a time, then :meth:`finish`.

    ``push`` returns the changes of that frame as :class:`~roadwatch.pipeline.events.Update`
    values, one per event changed, each with its kind and reason: an event ``raised`` (its
    ``status`` ``candidate``, or ``confirmed`` when confirmed at once), ``confirmed``,
    ``updated`` (new details of an open event), ``withdrawn`` or ``ended`` (its final
    ``end_time``). ``finish`` closes everything and returns all events of the stream in their final form —
    the same list :func:`roadwatch.pipeline.batch.detect_batch` gives for the recording.
    """

    def __init__(self, lanes: LaneMap, config: Config | None = None) -> None:
        self.lanes = lanes
        self.cfg = cfg = config if config is not None else load_config()
        self.state_layout = STATE_LAYOUT
        self.retention_s = cfg.max_lookback_s
        self._slot_of: dict[str, int] = {}
        self._names: list[str | None] = [None] * INITIAL_SLOTS
        self._free: list[int] = list(range(INITIAL_SLOTS - 1, -1, -1))
        table = self._table = TrackTable(INITIAL_SLOTS)
        table.add([("last_seen", "f8", -np.inf), ("seg_t", "f8", -np.inf)])
        self._kin = table.member(KinematicsState(cfg.kinematics, INITIAL_SLOTS))
        self._pairs = pairs.Live(lanes, cfg, table)
        wrong_way = ww_stage.Live(lanes, cfg, table)
        self._tracks = tracks.Live(lanes, cfg, table, wrong_way, self._pairs.acc, self._slot_of)
        self._jams = jams.Live(lanes, cfg)
        #: conflicts (surrogate safety measures), taken with :meth:`take_conflicts`, and the
        #: near-miss hits
        self._conflicts = conflicts_stage.Live(lanes, cfg, table)
        #: the rule stages, in their order (see :mod:`roadwatch.pipeline.stages`)
        self._stages = (
            self._conflicts,
            self._pairs,
            wrong_way,
            stops.Live(lanes, cfg, table, self._names),
            speeding.Live(cfg),
            self._tracks,
            self._jams,
        )
        table.build()
        self._final: list[Event] = []
        #: the last pushed frame's rows with every stage's signals (for inspection)
        self.last_rows: LiveRows | None = None
        self._last_t = -np.inf
        self._last_prune = -np.inf
        self._finished = False

    # -------------------------------------------------------------------- slots
    @property
    def n_live_tracks(self) -> int:
        """Tracks currently held in memory."""
        return len(self._slot_of)

    def _slots(self, ids: Sequence[str]) -> np.ndarray:
        slot_of = self._slot_of
        out = np.empty(len(ids), dtype=np.int64)
        fresh = []
        for k, name in enumerate(ids):
            s = slot_of.get(name)
            if s is None:
                if not self._free:
                    old = self._table.capacity
                    self._table.grow()
                    self._free.extend(range(self._table.capacity - 1, old - 1, -1))
                    self._names.extend([None] * (self._table.capacity - len(self._names)))
                s = self._free.pop()
                slot_of[name] = s
                self._names[s] = name
                fresh.append(s)
            out[k] = s
        if fresh:
            self._table.reset(np.array(fresh, dtype=np.int64))
        return out

    def _prune(self, t: float) -> list[Update]:
        """Forget tracks unseen for longer than the retention; close their open events."""
        seen = self._table.data["last_seen"]
        stale = np.flatnonzero((t - seen > self.retention_s) & np.isfinite(seen))
        if not len(stale):
            return []
        out = self._tracks.close(stale)
        for s in stale.tolist():
            name = self._names[s]
            if name is not None:
                del self._slot_of[name]
                self._tracks.forget(name)
                self._names[s] = None
            self._free.append(s)
        self._table.reset(stale)
        return out

    # -------------------------------------------------------------------- push
    def push(
        self,
        frame_time: float,
        track_id: Sequence[Any] | np.ndarray,
        x: np.ndarray,
        y: np.ndarray,
        *,
        cls: np.ndarray | Sequence[str] | None = None,
        timestamp: np.ndarray | None = None,
        yaw: np.ndarray | None = None,
        length: np.ndarray | None = None,
        width: np.ndarray | None = None,
        vx: np.ndarray | None = None,
        vy: np.ndarray | None = None,
        score: np.ndarray | None = None,
    ) -> list[Update]:
        """Feed one frame: the detections seen at ``frame_time`` (s, strictly increasing).

        ``track_id`` one id per detection (distinct); ``x, y`` m in the map frame; optional per
        detection: ``cls`` (class names or :data:`~roadwatch.classes.CLASS_NAMES` codes, default
        CAR), ``timestamp`` (s, default ``frame_time``), ``yaw`` rad, ``length``/``width`` m
        (default: class sizes), ``vx, vy`` m/s (NaN: estimate), ``score`` 0..1 (detections
        below ``input.min_score`` are ignored; NaN: always used). Returns this frame's updates
        (see the class docstring).
        """
        if self._finished:
            raise RuntimeError("push() after finish()")
        t = float(frame_time)
        if not np.isfinite(t) or t <= self._last_t:
            raise InputError(
                f"frame time {frame_time!r} is not after the previous {self._last_t!r}",
                field="timestamp",
            )
        self._last_t = t
        if score is not None:
            keep = ~(np.asarray(score, dtype=np.float64) < self.cfg.input.min_score)
            if not keep.all():
                sel = np.flatnonzero(keep)

                def pick(v: Any) -> Any:
                    return None if v is None else np.asarray(v)[sel]

                track_id, x, y = pick(track_id), pick(x), pick(y)
                cls, timestamp, yaw = pick(cls), pick(timestamp), pick(yaw)
                length, width, vx, vy = pick(length), pick(width), pick(vx), pick(vy)
        if isinstance(track_id, np.ndarray) and track_id.dtype.kind == "U":
            ids = track_id.tolist()  # str already (a faster path than str() of each)
        else:
            ids = [str(v) for v in track_id]
        n = len(ids)
        updates: list[Update] = []
        if t - self._last_prune >= self.retention_s:
            updates += self._prune(t)
            self._last_prune = t
        if n == 0:  # nothing seen: like a frame absent from the recording, it decides nothing
            return updates
        if len(set(ids)) != n:
            raise InputError(f"a track id appears twice in the frame at {t}", field="track_id")
        xs = np.ascontiguousarray(x, dtype=np.float64)
        ys = np.ascontiguousarray(y, dtype=np.float64)
        if cls is None:
            codes = np.zeros(n, dtype=np.int8)
        else:
            arr = np.asarray(cls)
            codes = arr.astype(np.int8) if arr.dtype.kind in "iu" else class_codes(arr)
        ts = np.full(n, t) if timestamp is None else np.asarray(timestamp, dtype=np.float64)

        def col(v: np.ndarray | None) -> np.ndarray:
            return np.ascontiguousarray(v, dtype=np.float64)

        length_ = DEFAULT_SIZE_TABLE[codes, 0] if length is None else col(length)
        width_ = DEFAULT_SIZE_TABLE[codes, 1] if width is None else col(width)
        yaw_ = np.full(n, np.nan) if yaw is None else col(yaw)
        slots = self._slots(ids)
        self._table.data["last_seen"][slots] = t
        kin = self._kin.update(slots, ts, xs, ys, vx, vy)
        fr = Frames(
            fkey=np.zeros(n, dtype=np.int64),
            t=np.full(n, t),
            cls=codes,
            x=kin.x,
            y=kin.y,
            yaw=yaw_,
            length=length_,
            width=width_,
            vx=kin.vx,
            vy=kin.vy,
            speed=kin.speed,
            accel=kin.accel,
            segment_start=kin.segment_start,
            given_v=kin.given,
        )
        seg_t = self._table.data["seg_t"]
        seg_t[slots[kin.segment_start]] = t
        rows = LiveRows(
            t=t, slots=slots, names=np.asarray(ids, dtype=object),
            feat=compute_features(fr, self.lanes, self.cfg), segment_age=t - seg_t[slots],
        )  # fmt: skip
        for stage in self._stages:
            updates += stage.step(rows)
        self.last_rows = rows
        return updates

    # -------------------------------------------------------------------- end
    def finish(self) -> list[Event]:
        """End of input: close all open events; returns every event of the stream (final)."""
        if not self._finished:
            self._finished = True
            self._final = (
                self._tracks.finish() + self._jams.finish() + self._pairs.finish(self._last_t)
            )
            self._conflicts.finish()
        return final_events(self._final, self.cfg)

    def take_conflicts(self) -> list[Conflict]:
        """The conflicts (:class:`~roadwatch.rules.ssm.Conflict`) whose encounters ended since
        the last call, in the order they ended: an encounter ends ``safety.encounter_gap_s``
        after its pair was last seen (and once its PET is known); after :meth:`finish`, the
        rest. Sorted by time, all of them are those
        :func:`roadwatch.pipeline.stages.conflicts.conflicts` gives for the recording."""
        return self._conflicts.take()


def iter_frames(rec: Recording) -> Iterator[tuple[float, dict[str, np.ndarray]]]:
    """``(frame_time, columns)`` of each frame of a recording, as :meth:`StreamDetector.push`
    takes them (rows of a frame in track order)."""
    names = rec.track_names
    given_v = np.isfinite(rec.vx) & np.isfinite(rec.vy)
    has_v = bool(given_v.any())
    has_yaw = bool(np.isfinite(rec.yaw).any())
    has_score = bool(np.isfinite(rec.score).any())
    for _, t, rows in rec.iter_frames():
        cols: dict[str, np.ndarray] = {
            "track_id": names[rec.track[rows]],
            "x": rec.x[rows],
            "y": rec.y[rows],
            "cls": rec.cls[rows],
            "timestamp": rec.timestamp[rows],
            "length": rec.length[rows],
            "width": rec.width[rows],
        }
        if has_yaw:
            cols["yaw"] = rec.yaw[rows]
        if has_v:
            cols["vx"] = rec.vx[rows]
            cols["vy"] = rec.vy[rows]
        if has_score:
            cols["score"] = rec.score[rows]
        yield t, cols


#: Frames between two ``progress`` calls of :func:`run_stream`.
PROGRESS_EVERY = 256


def run_stream(
    rec: Recording,
    lanes: LaneMap,
    config: Config | None = None,
    on_update: Callable[[float, list[Update]], None] | None = None,
    progress: Callable[[float], None] | None = None,
) -> list[Event]:
    """Feed a recording frame by frame into a :class:`StreamDetector`; returns the final events.
    ``on_update(frame_time, updates)`` is called for frames with updates, ``progress(fraction)``
    every :data:`PROGRESS_EVERY` frames."""
    det = StreamDetector(lanes, config)
    n = max(rec.n_frames, 1)
    for k, (t, cols) in enumerate(iter_frames(rec)):
        ids = cols.pop("track_id")
        up = det.push(t, ids, cols.pop("x"), cols.pop("y"), **cols)
        if up and on_update is not None:
            on_update(t, up)
        if progress is not None and k % PROGRESS_EVERY == 0:
            progress(k / n)
    return det.finish()
