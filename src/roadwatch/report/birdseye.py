"""The bird's-eye snapshot at an event: the lanes and shoulder around its place, every box of the
frame nearest the event's detection time with its id and speed (km/h), the participants outlined
in red, the queue behind it (slow vehicles upstream in its lane) outlined in orange, and the
event's place as a star. Boxes are filled on the report's speed scale.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Polygon as PolygonPatch
from shapely.geometry import LineString, box

from roadwatch.config import Config
from roadwatch.events import Event
from roadwatch.recording import Recording
from roadwatch.report.data import (
    KMH,
    LanePositions,
    event_time,
    lane_positions,
    locate_event,
    speed_max_kmh,
)
from roadwatch.report.style import (
    FIGURE_WIDTH_IN,
    LANE_COLOURS,
    PARTICIPANT_COLOUR,
    QUEUE_COLOUR,
    event_colour,
    new_figure,
    speed_cmap,
    speed_norm,
)
from roadwatch.road.lanes import LaneMap

#: m: the snapshot shows the event's place ± this along x.
HALF_SPAN_M = 45.0
#: m: how far upstream of the event the queue behind it is looked for.
QUEUE_LOOKBACK_M = 300.0
#: Inches of figure height besides the map (titles, axis labels).
EXTRA_HEIGHT_IN = 1.2


def box_corners(x: float, y: float, yaw: float, length: float, width: float) -> np.ndarray:
    """The four corners ((4, 2), m) of a box centred at ``(x, y)`` with heading ``yaw`` (rad)."""
    c, s = np.cos(yaw), np.sin(yaw)
    hl, hw = length / 2.0, width / 2.0
    local = np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw]])
    return local @ np.array([[c, s], [-s, c]]) + np.array([x, y])


def snapshot_frame(rec: Recording, time_s: float) -> int:
    """Position (in ``rec.frame_ids``) of the frame nearest ``time_s``."""
    return int(np.argmin(np.abs(rec.frame_times - time_s)))


def queue_rows(
    rows: np.ndarray, pos: LanePositions, lane: int, s_event: float, slow_mps: float
) -> np.ndarray:
    """The rows of one frame that queue behind an event: in its lane, upstream of its place by
    at most :data:`QUEUE_LOOKBACK_M`, slower than ``slow_mps``."""
    if lane < 0:
        return rows[:0]
    s = pos.s[rows]
    keep = (
        (pos.lane[rows] == lane)
        & (s < s_event)
        & (s >= s_event - QUEUE_LOOKBACK_M)
        & (pos.speed[rows] < slow_mps)
    )
    return rows[keep]


def birdseye_snapshot(
    rec: Recording,
    lanes: LaneMap,
    event: Event,
    cfg: Config,
    *,
    pos: LanePositions | None = None,
    time_s: float | None = None,
    half_span_m: float = HALF_SPAN_M,
) -> Figure:
    """The snapshot (see the module docstring) at ``time_s`` (default: the event's detection
    time) of the window ``event.x ± half_span_m``."""
    pos = pos if pos is not None else lane_positions(rec, lanes, cfg)
    t = event_time(event) if time_s is None else float(time_s)
    k = snapshot_frame(rec, t)
    rows = rec.frame_rows(k)
    x_lo, x_hi = event.x - half_span_m, event.x + half_span_m
    _, y_lo, _, y_hi = lanes.bounds
    rows = rows[(rec.x[rows] >= x_lo) & (rec.x[rows] <= x_hi)]
    fig = new_figure(FIGURE_WIDTH_IN * (y_hi - y_lo) / (x_hi - x_lo) + EXTRA_HEIGHT_IN)
    ax = fig.subplots()
    view = box(x_lo, y_lo, x_hi, y_hi)
    for lane in lanes:
        shape = LineString(lane.xy).buffer(lane.width / 2.0, cap_style="flat").intersection(view)
        for part in getattr(shape, "geoms", [shape]):
            if part.is_empty or part.geom_type != "Polygon":
                continue
            ax.add_patch(
                PolygonPatch(
                    np.asarray(part.exterior.coords),
                    facecolor=LANE_COLOURS.get(lane.kind, LANE_COLOURS["driving"]),
                    edgecolor="white",
                    lw=1.0,
                    hatch="//" if lane.kind == "shoulder" else None,
                    zorder=0,
                )
            )
    cmap, norm = speed_cmap(), speed_norm(speed_max_kmh(lanes))
    lane_i, s_event = locate_event(event, lanes, cfg)
    slow = cfg.traffic_jam.speed_kmh / KMH
    queue = set(queue_rows(rows, pos, lane_i, s_event, slow).tolist())
    involved = set(event.track_ids)
    names = rec.track_id
    for r in rows.tolist():
        speed = pos.speed[r]
        yaw = rec.yaw[r]
        if not np.isfinite(yaw):
            yaw = 0.0
        face = cmap(norm(speed * KMH)) if np.isfinite(speed) else "white"
        edge, lw = "black", 0.6
        if names[r] in involved:
            edge, lw = PARTICIPANT_COLOUR, 2.5
        elif r in queue:
            edge, lw = QUEUE_COLOUR, 2.0
        corners = box_corners(rec.x[r], rec.y[r], yaw, rec.length[r], rec.width[r])
        ax.add_patch(PolygonPatch(corners, facecolor=face, edgecolor=edge, lw=lw, zorder=2))
        label = f"{names[r]}\n{speed * KMH:.0f}" if np.isfinite(speed) else str(names[r])
        ax.annotate(
            label,
            (rec.x[r], rec.y[r] + rec.width[r] / 2.0),
            xytext=(0, 2),
            textcoords="offset points",
            ha="center",
            va="bottom",
            fontsize=6,
            zorder=3,
        )
    ax.plot(event.x, event.y, "*", ms=16, color=event_colour(event.type), mec="black", zorder=4)
    ax.set_xlim(x_lo, x_hi)
    ax.set_ylim(y_lo, y_hi)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(
        f"{event.type.replace('_', ' ')} at t = {rec.frame_times[k]:.1f} s (id / km/h; red: "
        "participants, orange: queue behind)",
        fontsize=9,
    )
    return fig
