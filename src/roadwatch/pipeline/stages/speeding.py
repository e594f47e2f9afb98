"""Speeding and pedestrians on the road: per-row conditions
(:func:`roadwatch.rules.traffic.speeding`, :func:`~roadwatch.rules.traffic.pedestrian_on_road`)
with no state of their own; their runs, holds and events are those of
:mod:`~roadwatch.pipeline.stages.tracks`. Batch and live evaluate the same function."""

from __future__ import annotations

import numpy as np

from roadwatch.config import Config
from roadwatch.events import Event
from roadwatch.pipeline.events import Update
from roadwatch.pipeline.stages import BatchRows, LiveRows
from roadwatch.rules import traffic as tr_rules
from roadwatch.rules.features import Features


def predicates(feat: Features, cfg: Config) -> dict[str, np.ndarray]:
    """Per-row conditions of the enabled rules of this stage."""
    out: dict[str, np.ndarray] = {}
    if cfg.speeding.enabled:
        out["speeding"] = tr_rules.speeding(feat, cfg.speeding)
    if cfg.pedestrian.enabled:
        out["pedestrian_on_road"] = tr_rules.pedestrian_on_road(feat, cfg.pedestrian)
    return out


def batch(rows: BatchRows) -> list[Event]:
    """Sets this stage's conditions in ``rows.preds``."""
    rows.preds.update(predicates(rows.feat, rows.cfg))
    return []


class Live:
    """The live stage: the same conditions, frame by frame (no state)."""

    def __init__(self, cfg: Config) -> None:
        self.cfg = cfg

    def step(self, rows: LiveRows) -> list[Update]:
        rows.preds.update(predicates(rows.feat, self.cfg))
        return []
