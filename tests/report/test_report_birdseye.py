from __future__ import annotations

import numpy as np
import pytest
from report_helpers import QUEUE_X, pixel

from roadwatch.config import load_config
from roadwatch.events import Event
from roadwatch.report.birdseye import (
    HALF_SPAN_M,
    birdseye_snapshot,
    box_corners,
    queue_rows,
    snapshot_frame,
)
from roadwatch.report.data import lane_positions
from roadwatch.report.style import PARTICIPANT_COLOUR, QUEUE_COLOUR, speed_cmap


@pytest.fixture
def cfg():
    return load_config("default")


def test_box_corners_turn_with_yaw():
    c = box_corners(10.0, 5.0, np.pi / 2, 4.0, 2.0)
    # heading +y: the front corners are 2 m ahead in y, 1 m to each side in x
    assert sorted(map(tuple, np.round(c, 9))) == [(9.0, 3.0), (9.0, 7.0), (11.0, 3.0), (11.0, 7.0)]


def test_queue_behind_the_head_of_the_queue(queue_rec, site, cfg):
    pos = lane_positions(queue_rec, site, cfg)
    rows = queue_rec.frame_rows(snapshot_frame(queue_rec, 30.0))
    q = queue_rows(rows, pos, site.index_of("1"), QUEUE_X[-1], slow_mps=5.0)
    assert sorted(queue_rec.track_id[q]) == ["q0", "q1", "q2", "q3"]  # behind q4, not q4 itself


def test_snapshot_marks_participants_queue_and_place(queue_rec, site, cfg):
    ev = Event(
        type="standing_vehicle",
        track_ids=("q4",),
        start_time=0.0,
        end_time=59.9,
        x=QUEUE_X[-1],
        y=0.0,
        detected_time=30.0,
        lane_id="1",
    )
    fig = birdseye_snapshot(queue_rec, site, ev, cfg)
    ax = fig.axes[0]
    assert ax.get_xlim() == pytest.approx((QUEUE_X[-1] - HALF_SPAN_M, QUEUE_X[-1] + HALF_SPAN_M))
    edges = [tuple(np.round(p.get_edgecolor()[:3], 3)) for p in ax.patches]
    from matplotlib.colors import to_rgb

    assert edges.count(tuple(np.round(to_rgb(PARTICIPANT_COLOUR), 3))) == 1
    assert edges.count(tuple(np.round(to_rgb(QUEUE_COLOUR), 3))) == 4
    # the mover (20 m/s from x = 0) is at 600 m at 30 s: outside the window, not drawn
    assert not any("mover" in t.get_text() for t in ax.texts)
    # a standing car's box is filled with the colour of 0 km/h
    standing = np.round(np.array(speed_cmap()(0.0)[:3]) * 255).astype(int)
    assert np.abs(pixel(fig, ax, QUEUE_X[1] + 1.0, 0.0) - standing).max() <= 2
    assert "q0\n0" in [t.get_text() for t in ax.texts]
