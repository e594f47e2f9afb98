from __future__ import annotations

import numpy as np
import pytest
from report_helpers import DURATION_S, LENGTH_M, LIMIT_KMH, MOVER_SPEED, QUEUE_X, pixel, rgb

from roadwatch.config import load_config
from roadwatch.events import Event
from roadwatch.report.data import lane_positions
from roadwatch.report.style import NO_DATA_COLOUR, speed_cmap
from roadwatch.report.timespace import speed_grids, time_space_diagram


@pytest.fixture
def cfg():
    return load_config("default")


def test_grid_holds_the_known_speeds(queue_rec, site, cfg):
    grids = speed_grids(queue_rec, site, lane_positions(queue_rec, site, cfg))
    assert [g.lane_id for g in grids] == ["1", "2"]
    g1, g2 = grids
    # 600 frames at 0.1 s: one column per frame; 1000 m in 120 rows of 8.33 m
    cell_m = LENGTH_M / 120
    assert g1.speed_kmh.shape == (120, 600)
    assert g1.t_edges[0] == 0.0 and g1.t_edges[-1] == pytest.approx(60.0)
    row = int(516.0 // cell_m)
    assert np.nanmax(np.abs(g1.speed_kmh[row])) == pytest.approx(0.0, abs=1e-9)
    assert np.isnan(g1.speed_kmh[int(100 // cell_m)]).all()  # nobody at s = 100 m in lane 1
    # the mover at t = 25 s is at 500 m, at 72 km/h
    col = round(25.0 / 0.1)
    row2 = int(MOVER_SPEED * g2.t_edges[col] // cell_m)
    cells = g2.speed_kmh[row2 - 1 : row2 + 2, col]
    assert np.nanmean(cells) == pytest.approx(MOVER_SPEED * 3.6, abs=0.01)


def test_diagram_colours_the_queue_red_and_empty_road_grey(queue_rec, site, cfg):
    ev = Event(
        type="standing_vehicle",
        track_ids=("q4",),
        start_time=0.0,
        end_time=59.9,
        x=QUEUE_X[-1],
        y=0.0,
        detected_time=20.0,
        lane_id="1",
    )
    fig = time_space_diagram(queue_rec, site, [ev], cfg)
    ax1, ax2 = fig.axes[:2]
    assert ax1.get_xlim() == pytest.approx((0.0, DURATION_S))
    assert ax1.get_ylim() == pytest.approx((0.0, LENGTH_M))
    standing = np.round(np.array(speed_cmap()(0.0)[:3]) * 255).astype(int)
    assert np.abs(pixel(fig, ax1, 45.0, 516.0) - standing).max() <= 2
    assert np.abs(pixel(fig, ax1, 45.0, 200.0) - rgb(NO_DATA_COLOUR)).max() <= 2
    # the colour bar spans 0..the speed limit
    assert fig.axes[-1].get_ylim() == pytest.approx((0.0, LIMIT_KMH))
    # the event: start circle and detected triangle at its place along lane 1, not in lane 2
    marks = [(tuple(ln.get_xdata()), tuple(ln.get_ydata())) for ln in ax1.lines]
    assert ((0.0,), (QUEUE_X[-1],)) in marks and ((20.0,), (QUEUE_X[-1],)) in marks
    assert not ax2.lines


def test_diagram_shows_only_the_stretch_with_detections(queue_rec, site, cfg):
    queue_only = queue_rec.take(np.flatnonzero(queue_rec.track_id != "mover"))
    ax = time_space_diagram(queue_only, site, [], cfg).axes[0]
    span = QUEUE_X[-1] - QUEUE_X[0]  # centres 500..532 m, padded by 5 % of that
    assert ax.get_ylim() == pytest.approx((QUEUE_X[0] - 0.05 * span, QUEUE_X[-1] + 0.05 * span))
