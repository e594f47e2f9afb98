"""The batch driver: the whole recording at once, vectorised across frames.

Kinematics per track (:func:`~roadwatch.road.kinematics.track_kinematics`), features for all
rows at once (:func:`~roadwatch.rules.features.compute_features`, frames kept apart by their
frame index), then the rule stages (:mod:`roadwatch.pipeline.stages`) over all rows: runs per
track or carriageway with :func:`~roadwatch.rules.temporal.runs`, run events with
:func:`~roadwatch.pipeline.events.batch_run_events`, the sparse pair hits through the same
:class:`~roadwatch.pipeline.events.PairAssembler` as the stream, stepped only on frames where
something can change. The result equals :func:`roadwatch.pipeline.stream.run_stream`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from roadwatch.config import Config
from roadwatch.errors import InputError
from roadwatch.events import Event
from roadwatch.pipeline.stages import (
    BatchRows,
    conflicts,
    final_events,
    jams,
    pairs,
    segment_age,
    speeding,
    stops,
    tracks,
    wrong_way,
)
from roadwatch.recording import Recording
from roadwatch.road.checks import MapCheck, check_located
from roadwatch.road.kinematics import track_kinematics
from roadwatch.road.lanes import LaneMap
from roadwatch.rules.features import Features, Frames, compute_features

#: The rule stages' batch functions, in their order (see :mod:`roadwatch.pipeline.stages`).
STAGES: tuple[Callable[[BatchRows], list[Event]], ...] = (
    conflicts.batch,
    pairs.batch,
    wrong_way.batch,
    stops.batch,
    speeding.batch,
    tracks.batch,
    jams.batch,
)
#: Share of ``progress`` reached once the features are computed.
FEATURES_DONE = 0.4


def usable_rows(rec: Recording, cfg: Config) -> Recording:
    """The detections the detector uses: score >= ``input.min_score`` or no score."""
    keep = ~(rec.score < cfg.input.min_score)
    return rec if keep.all() else rec.take(np.flatnonzero(keep))


def frame_index(rec: Recording) -> np.ndarray:
    """Per row: the position of its frame in ``rec.frame_ids``; checks each track's frames rise."""
    fi = np.searchsorted(rec.frame_ids, rec.frame).astype(np.int64)
    same = rec.track[1:] == rec.track[:-1]
    bad = np.flatnonzero(same & (fi[1:] <= fi[:-1]))
    if bad.size:
        r = int(bad[0]) + 1
        raise InputError(
            f"track {rec.track_names[rec.track[r]]} appears twice in frame "
            f"{int(rec.frame[r])} or its frames run against its timestamps",
            source=rec.source,
            field="frame",
        )
    return fi


def recording_features(rec: Recording, lanes: LaneMap, cfg: Config) -> tuple[Features, np.ndarray]:
    """Features of every row (recording order) and the per-row frame index."""
    fi = frame_index(rec)
    ft = rec.frame_times[fi]
    kin = track_kinematics(
        rec.timestamp, rec.x, rec.y, rec.track_start, cfg.kinematics, rec.vx, rec.vy
    )
    fr = Frames(
        fkey=fi,
        t=ft,
        cls=rec.cls,
        x=kin.x,
        y=kin.y,
        yaw=rec.yaw,
        length=rec.length,
        width=rec.width,
        vx=kin.vx,
        vy=kin.vy,
        speed=kin.speed,
        accel=kin.accel,
        segment_start=kin.segment_start,
        given_v=kin.given,
    )
    return compute_features(fr, lanes, cfg), fi


def detect_batch(
    rec: Recording,
    lanes: LaneMap,
    cfg: Config,
    progress: Callable[[float], None] | None = None,
) -> list[Event]:
    """All events of a recording (see the module docstring); ``progress(fraction)`` is called
    as the stages complete."""
    _, events = run_stages(rec, lanes, cfg, progress)
    return final_events(events, cfg)


def detect_and_check(
    rec: Recording,
    lanes: LaneMap,
    cfg: Config,
    progress: Callable[[float], None] | None = None,
) -> tuple[list[Event], MapCheck]:
    """:func:`detect_batch` and the check of the lane map against the detections it used
    (:func:`roadwatch.road.checks.check_map`) from the same features: every detection placed on
    the map and its kinematics computed once."""
    rows, events = run_stages(rec, lanes, cfg, progress)
    fr = rows.feat.frames
    check = check_located(
        lanes, rows.rec.track, rows.feat.lane, rows.feat.heading, fr.vx, fr.vy, fr.speed, cfg
    )
    return final_events(events, cfg), check


def run_stages(
    rec: Recording,
    lanes: LaneMap,
    cfg: Config,
    progress: Callable[[float], None] | None = None,
) -> tuple[BatchRows, list[Event]]:
    """The rule stages over a recording's usable rows: the rows with every stage's signals, and
    the stages' events before the final joins (:func:`~roadwatch.pipeline.stages.final_events`).
    """
    end_time = float(rec.frame_times[-1]) if len(rec.frame_times) else -np.inf
    rec = usable_rows(rec, cfg)
    feat, fi = recording_features(rec, lanes, cfg)
    if progress is not None:
        progress(FEATURES_DONE)
    rows = BatchRows(rec=rec, feat=feat, fi=fi, lanes=lanes, cfg=cfg, end_time=end_time)
    rows.segment_age = segment_age(feat.frames.t, feat.frames.segment_start)
    events: list[Event] = []
    for k, stage in enumerate(STAGES, 1):
        events += stage(rows)
        if progress is not None:
            progress(FEATURES_DONE + (1.0 - FEATURES_DONE) * k / len(STAGES))
    return rows, events
