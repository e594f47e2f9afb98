from __future__ import annotations

import numpy as np
import pytest

from roadwatch.config import load_config
from roadwatch.events import Event
from roadwatch.recording import Recording
from roadwatch.report.traces import AFTER_S, BEFORE_S, TTC_CAP_S, event_traces


@pytest.fixture
def cfg():
    return load_config("default")


@pytest.fixture
def approach() -> Recording:
    """A car at 25 m/s closing on a car standing 200 m ahead in the same lane (10 Hz, 6 s)."""
    t = np.arange(60) / 10.0
    return Recording.from_columns(
        np.concatenate([t, t]),
        np.array(["a"] * 60 + ["b"] * 60),
        np.concatenate([100.0 + 25.0 * t, np.full(60, 400.0)]),
        np.zeros(120),
        yaw=np.zeros(120),
    )


def test_traces_show_speed_gap_ttc_and_thresholds(approach, site, cfg):
    ev = Event(
        type="near_miss",
        track_ids=("a", "b"),
        start_time=3.0,
        end_time=4.0,
        x=300.0,
        y=0.0,
        detected_time=3.5,
        lane_id="1",
    )
    fig = event_traces(approach, site, ev, cfg)
    ax_v, ax_gap, ax_ttc, ax_dec = fig.axes[:4]
    assert ax_dec.get_xlim() == pytest.approx((3.0 - BEFORE_S, 3.5 + AFTER_S))
    va = ax_v.lines[0]
    assert va.get_label() == "track a"
    # a's speed is 90 km/h wherever the fit has settled (after the first samples)
    v = np.asarray(va.get_ydata())
    assert np.isnan(v[0])  # one sample: no speed yet
    assert v[1:] == pytest.approx(90.0, abs=1e-6)
    # gap = leader's rear - own front: 400 - 100 - 25 t - (4.5 + 4.5) / 2 for two cars
    gap = ax_gap.lines[0]
    t = np.asarray(gap.get_xdata())
    length = approach.length[0]
    expect = 300.0 - 25.0 * t - length
    got = np.asarray(gap.get_ydata())
    near = expect < cfg.lanes.max_leader_gap_m - 1.0  # the leader is looked for this far ahead
    assert near.sum() > 30 and np.isnan(got[expect > cfg.lanes.max_leader_gap_m + 1.0]).all()
    assert got[near] == pytest.approx(expect[near], abs=0.2)
    ttc = np.asarray(ax_ttc.lines[0].get_ydata())
    assert ttc.max() <= TTC_CAP_S
    at4 = np.argmin(np.abs(t - 4.0))
    assert ttc[at4] == pytest.approx(min(TTC_CAP_S, expect[at4] / 25.0), abs=0.05)
    thresholds = {
        round(float(ln.get_ydata()[0]), 6) for ln in ax_v.lines if len(ln.get_ydata()) == 2
    }
    assert cfg.accident.min_speed_kmh in thresholds
    ttc_lines = {
        round(float(ln.get_ydata()[0]), 6) for ln in ax_ttc.lines if len(ln.get_ydata()) == 2
    }
    assert {cfg.accident.ttc_s, cfg.near_miss.ttc_s} <= ttc_lines
