"""Fixtures of the report tests: a small site and a recording with known speeds."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from report_helpers import DURATION_S, HZ, LANE_Y, LENGTH_M, LIMIT_KMH, MOVER_SPEED, QUEUE_X

from roadwatch.recording import Recording
from roadwatch.road.lanes import Lane, LaneMap


@pytest.fixture
def site() -> LaneMap:
    return LaneMap(
        Lane(lane_id=k, width=3.75, speed_limit=LIMIT_KMH, xy=[[0.0, y], [LENGTH_M, y]])
        for k, y in LANE_Y.items()
    )


@pytest.fixture
def queue_rec() -> Recording:
    """The standing queue in lane 1 and the constant-speed car in lane 2, 60 s at 10 Hz."""
    t = np.arange(round(DURATION_S * HZ)) / HZ
    ts, ids, xs, ys = [], [], [], []
    for k, x in enumerate(QUEUE_X):
        ts.append(t)
        ids.append(np.full(t.size, f"q{k}"))
        xs.append(np.full(t.size, x))
        ys.append(np.full(t.size, LANE_Y["1"]))
    ts.append(t)
    ids.append(np.full(t.size, "mover"))
    xs.append(MOVER_SPEED * t)
    ys.append(np.full(t.size, LANE_Y["2"]))
    return Recording.from_columns(
        np.concatenate(ts),
        np.concatenate(ids),
        np.concatenate(xs),
        np.concatenate(ys),
        yaw=np.zeros(sum(map(len, ts))),
        source="queue.parquet",
    )
