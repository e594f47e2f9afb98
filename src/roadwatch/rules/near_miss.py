"""Near misses: a short time-to-collision to the leader without contact (per-row predicate).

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


def near_miss(feat: Features, cfg: NearMissConfig) -> np.ndarray:
    """Per row: TTC to the leader at most ``ttc_s`` while closing at ``min_closing_mps`` or more
    and driving at ``min_speed_kmh`` or more, the leader not driving against the lane."""
    ctx = feat.ctx
    lead_along = feat.v_along[np.maximum(ctx.leader, 0)]
    return (
        (ctx.leader >= 0)
        & (lead_along >= -AGAINST_LANE_MPS)
        & (ctx.ttc_s <= cfg.ttc_s)
        & (ctx.closing_mps >= cfg.min_closing_mps)
        & (feat.frames.speed * KMH >= cfg.min_speed_kmh)
        & feat.is_vehicle
    )
