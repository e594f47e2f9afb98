"""The conflicts of a whole recording (surrogate safety measures; docs/safety.md): its usable
detections, their features, and the conflicts stage's batch function
(:func:`roadwatch.pipeline.stages.conflicts.conflicts`), whose definitions and arithmetic
(:mod:`roadwatch.rules.ssm`) the live driver shares."""

from __future__ import annotations

from roadwatch.config import Config
from roadwatch.pipeline.batch import recording_features, usable_rows
from roadwatch.pipeline.stages.conflicts import conflicts
from roadwatch.recording import Recording
from roadwatch.road.lanes import LaneMap
from roadwatch.rules.ssm import Conflict


def recording_conflicts(rec: Recording, lanes: LaneMap, cfg: Config) -> list[Conflict]:
    """The conflicts of a whole recording: its usable detections (``input.min_score``), their
    features, :func:`~roadwatch.pipeline.stages.conflicts.conflicts` with ``cfg.safety``."""
    rec = usable_rows(rec, cfg)
    feat, _ = recording_features(rec, lanes, cfg)
    return conflicts(feat, rec, cfg.safety)
