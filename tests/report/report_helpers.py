"""Constants of the report tests' small site and recording, and reading figure pixels."""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg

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
