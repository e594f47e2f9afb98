"""Near misses: the conflicts (:mod:`roadwatch.pipeline.stages.conflicts`) whose smoothed TTC
falls to ``near_miss.ttc_s`` while closing at ``near_miss.min_closing_mps`` or more, the
follower a vehicle at ``near_miss.min_speed_kmh`` or more and the leader not driving against the
lane (a head-on conflict is the ``wrong_way`` event). This module holds the per-row part of
that condition; the TTC is the conflicts stage's, so both drivers and the conflicts table share
one definition (docs/safety.md).

Whether there was contact is decided over time by :class:`roadwatch.pipeline.events.PairAssembler`
(a near miss is withdrawn when an accident involving either vehicle is raised). Units: s, m/s.
"""

from __future__ import annotations

import numpy as np

from roadwatch.config import NearMissConfig
from roadwatch.rules.features import Features

KMH = 3.6  # km/h per m/s
#: m/s: a leader moving against the lane faster than this is a wrong-way driver (a head-on
#: conflict is the ``wrong_way`` event, not a near miss).
AGAINST_LANE_MPS = 1.0


def eligible(feat: Features, cfg: NearMissConfig) -> np.ndarray:
    """Per row: it may be the follower of a near miss: a vehicle with a leader, driving at
    ``min_speed_kmh`` or more, the leader not driving against the lane."""
    ctx = feat.ctx
    return (
        (ctx.leader >= 0)
        & (feat.v_along[np.maximum(ctx.leader, 0)] >= -AGAINST_LANE_MPS)
        & (feat.frames.speed * KMH >= cfg.min_speed_kmh)
        & feat.is_vehicle
    )
