"""Small recordings with known speeds for the report tests, and reading figure pixels."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from matplotlib.backends.backend_agg import FigureCanvasAgg

from roadwatch.recording import Recording
from roadwatch.road.lanes import Lane, LaneMap

#: The test site: two 1000 m lanes along +x, 100 km/h.
LANE_Y = {"1": 0.0, "2": 3.75}
LENGTH_M = 1000.0
LIMIT_KMH = 100.0
HZ = 10.0
DURATION_S = 60.0
#: Standing queue in lane 1: five cars at these x (m) for the whole recording.
QUEUE_X = (500.0, 508.0, 516.0, 524.0, 532.0)
#: One car in lane 2 at constant speed (m/s) from x = 0.
MOVER_SPEED = 20.0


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


def pixel(fig, ax, x: float, y: float) -> np.ndarray:
    """RGB (0..255) of the rendered figure at data point ``(x, y)`` of ``ax``."""
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    img = np.asarray(canvas.buffer_rgba())
    px, py = ax.transData.transform((x, y))
    h = img.shape[0]
    return img[round(h - py), round(px), :3].astype(int)


def rgb(colour) -> np.ndarray:
    from matplotlib.colors import to_rgb

    return np.round(np.array(to_rgb(colour)) * 255).astype(int)
