"""The time-space diagram: per lane, distance along the lane (m) against time (s), each cell
coloured by the mean speed of the detections in it, with the events marked.

Cells are a regular grid (a detection fills the cells its length covers): :data:`MAX_TIME_BINS` columns at most (never narrower than one frame
interval) and :data:`MAX_SPACE_BINS` rows at most (never shorter than :data:`MIN_SPACE_BIN_M`),
so a 15-minute recording draws as fast as a 3-minute one. A standing queue is a horizontal dark
red band, a shock wave a slanted edge between green and red, a crash the start of a band that
does not end.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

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
    NO_DATA_COLOUR,
    TIMESPACE_ROW_IN,
    event_colour,
    new_figure,
    speed_cmap,
    speed_norm,
)
from roadwatch.road.lanes import LaneMap

#: Grid columns (time) at most (no more than the axes' width in pixels, so none is dropped).
MAX_TIME_BINS = 600
#: Grid rows (distance along the lane) at most (no more than a lane row's height in pixels),
#: and their least height (m).
MAX_SPACE_BINS = 120
MIN_SPACE_BIN_M = 2.0
#: Share of the covered stretch added above and below it.
Y_PAD = 0.05
#: Inches of figure height besides the lane rows (colour bar, titles).
EXTRA_HEIGHT_IN = 1.0


@dataclass(frozen=True, eq=False)
class SpeedGrid:
    """Mean speed per cell of one lane: ``speed_kmh[i, j]`` over ``s_edges[i]..s_edges[i+1]`` m and
    ``t_edges[j]..t_edges[j+1]`` s; NaN where no detection fell."""

    lane_id: str
    t_edges: np.ndarray
    s_edges: np.ndarray
    speed_kmh: np.ndarray


def speed_grids(
    rec: Recording,
    lanes: LaneMap,
    pos: LanePositions,
    *,
    max_time_bins: int = MAX_TIME_BINS,
    max_space_bins: int = MAX_SPACE_BINS,
) -> list[SpeedGrid]:
    """One :class:`SpeedGrid` per lane of the map (map order), over the recording's time span."""
    t0, t1 = float(rec.timestamp.min()), float(rec.timestamp.max())
    dt_frame = rec.frame_rate().median_dt_s
    dt_frame = dt_frame if np.isfinite(dt_frame) and dt_frame > 0 else 1.0
    span = t1 - t0 + dt_frame  # each frame stands for [t, t + dt)
    n_t = max(1, min(max_time_bins, round(span / dt_frame)))
    t_edges = np.linspace(t0, t0 + span, n_t + 1)
    ok = (pos.lane >= 0) & np.isfinite(pos.speed)
    col_all = np.clip(((rec.timestamp - t0) / span * n_t).astype(np.int64), 0, n_t - 1)
    out = []
    for i, lane in enumerate(lanes):
        length = lane.length
        n_s = max(1, min(max_space_bins, int(length // MIN_SPACE_BIN_M)))
        s_edges = np.linspace(0.0, length, n_s + 1)
        rows = np.flatnonzero(ok & (pos.lane == i))
        # a vehicle fills the cells its length covers, so a single car never falls between rows
        half = rec.length[rows] / 2.0
        lo = np.clip(((pos.s[rows] - half) / length * n_s).astype(np.int64), 0, n_s - 1)
        hi = np.clip(((pos.s[rows] + half) / length * n_s).astype(np.int64), 0, n_s - 1)
        counts = hi - lo + 1
        rows = np.repeat(rows, counts)
        row = np.repeat(lo, counts) + (
            np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        )
        cell = row * n_t + col_all[rows]
        total = np.bincount(cell, weights=pos.speed[rows] * KMH, minlength=n_s * n_t)
        count = np.bincount(cell, minlength=n_s * n_t)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.where(count > 0, total / np.maximum(count, 1), np.nan)
        out.append(SpeedGrid(lane.lane_id, t_edges, s_edges, mean.reshape(n_s, n_t)))
    return out


def _covered(pos: LanePositions, lanes: LaneMap) -> tuple[float, float]:
    """The stretch along the lanes (m) that holds detections, padded by :data:`Y_PAD`; the
    whole lanes when none is on a lane (a sensor sees only part of a long map)."""
    top = float(np.max(lanes.lengths))
    s = pos.s[pos.lane >= 0]
    if not s.size:
        return 0.0, top
    lo, hi = float(s.min()), float(s.max())
    pad = Y_PAD * max(hi - lo, MIN_SPACE_BIN_M)
    return max(0.0, lo - pad), min(top, hi + pad)


def time_space_diagram(
    rec: Recording,
    lanes: LaneMap,
    events: Sequence[Event],
    cfg: Config,
    *,
    pos: LanePositions | None = None,
    lane_ids: Sequence[str] | None = None,
) -> Figure:
    """The time-space diagram of ``rec`` (one row of axes per lane, ``lane_ids`` or every lane
    of the map in map order; the shoulder included) with the counted events marked: a circle
    at (start, place), a triangle at (detected, place), a line between them. ``pos``: the
    recording's :func:`~roadwatch.report.data.lane_positions` if already computed."""
    pos = pos if pos is not None else lane_positions(rec, lanes, cfg)
    grids = speed_grids(rec, lanes, pos)
    if lane_ids is not None:
        wanted = [str(x) for x in lane_ids]
        grids = [g for g in grids if g.lane_id in wanted]
    vmax = speed_max_kmh(lanes)
    cmap = speed_cmap().with_extremes(bad=NO_DATA_COLOUR)
    norm = speed_norm(vmax)
    fig = new_figure(TIMESPACE_ROW_IN * len(grids) + EXTRA_HEIGHT_IN)
    axes = fig.subplots(len(grids), 1, sharex=True, squeeze=False)[:, 0]
    located = [(e, *locate_event(e, lanes, cfg)) for e in events if e.counts]
    image = None
    for ax, g in zip(axes, grids, strict=True):
        image = ax.imshow(
            g.speed_kmh,
            origin="lower",
            aspect="auto",
            interpolation="nearest",
            cmap=cmap,
            norm=norm,
            extent=(g.t_edges[0], g.t_edges[-1], g.s_edges[0], g.s_edges[-1]),
        )
        ax.set_ylabel(f"lane {g.lane_id}\ns (m)")
        li = lanes.index_of(g.lane_id)
        for e, lane, s in located:
            if lane != li:
                continue
            colour = event_colour(e.type)
            t_det = event_time(e)
            ax.plot([e.start_time, t_det], [s, s], color=colour, lw=1.5)
            ax.plot(e.start_time, s, "o", mfc="none", mec=colour, mew=2, ms=8)
            ax.plot(t_det, s, "^", color=colour, mec="black", ms=8)
            ax.annotate(
                e.type.replace("_", " "),
                (t_det, s),
                xytext=(6, 4),
                textcoords="offset points",
                fontsize=8,
                color=colour,
                bbox={"boxstyle": "round,pad=0.15", "fc": "white", "alpha": 0.8, "lw": 0},
            )
    lo, hi = _covered(pos, lanes)
    for ax in axes:
        ax.set_ylim(lo, hi)
    axes[-1].set_xlabel("time (s)")
    axes[0].set_title(f"time-space diagram: {Path(rec.source).name}", fontsize=10)
    if image is not None:
        fig.colorbar(image, ax=list(axes), label="speed (km/h)", shrink=0.9)
    return fig
