"""Virtual detectors on a straight road (lanes 1-3 at y = 5.375, 9.125, 12.875 m; the shoulder
at 1.75 m), with vehicles whose crossing times and speeds are known in closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from roadwatch.errors import InputError
from roadwatch.recording import Recording
from roadwatch.road.lanes import straight_road
from roadwatch.traffic.detectors import (
    VirtualDetector,
    default_detector,
    detector_crossings,
    lane_statistics,
)

LANE_Y = {"1": 5.375, "2": 9.125, "3": 12.875}
AT = VirtualDetector("d", 500.0, 9.0)


def _drive(specs, hz: float, duration: float = 120.0) -> Recording:
    """``specs``: (id, class, x0 m, speed m/s, y(t) function); sampled at ``hz``."""
    t = np.arange(0.0, duration, 1.0 / hz)
    ts, ids, xs, ys, cls = [], [], [], [], []
    for tid, kind, x0, v, yf in specs:
        x = x0 + v * t
        keep = (x >= 0) & (x <= 1000)
        ts.append(t[keep])
        ids.append(np.full(keep.sum(), tid))
        xs.append(x[keep])
        ys.append(yf(t[keep]))
        cls.append(np.full(keep.sum(), kind))
    return Recording.from_columns(
        np.concatenate(ts),
        np.concatenate(ids),
        np.concatenate(xs),
        np.concatenate(ys),
        classes=np.concatenate(cls),
    )


def _const(y: float):
    return lambda t: np.full(len(t), y)


def _specs():
    # crossing x = 500 at t = (500 - x0) / v
    return [
        ("a", "CAR", 0.0, 25.0, _const(LANE_Y["1"])),  # t = 20 s, 90 km/h
        ("b", "TRUCK", 100.0, 20.0, _const(LANE_Y["1"])),  # t = 20 s, 72 km/h
        ("c", "CAR", 0.0, 10.0, _const(LANE_Y["1"])),  # t = 50 s, 36 km/h
        ("d", "CAR", 0.0, 8.0, _const(LANE_Y["2"])),  # t = 62.5 s, 28.8 km/h
        # lane 3 to lane 2 while crossing: y = 12.875 until t = 19, 9.125 from t = 21
        ("e", "BUS", 100.0, 20.0, lambda t: np.interp(t, [19.0, 21.0], [12.875, 9.125])),
        ("p", "PEDESTRIAN", 400.0, 2.0, _const(LANE_Y["2"])),  # t = 50 s, not a vehicle
        ("w", "CAR", 1000.0, -30.0, _const(LANE_Y["3"])),  # the wrong way: never counted
    ]


@pytest.mark.parametrize("hz", [10.0, 25.0, 7.3])
def test_crossing_times_speeds_and_lanes_at_any_rate(hz):
    lanes = straight_road()
    c = detector_crossings(_drive(_specs(), hz), lanes, AT)
    names = {i: n for i, n in enumerate(_drive(_specs(), hz).track_names)}
    got = sorted(
        (names[int(k)], round(float(t), 6), round(float(v), 6), lanes[int(li)].lane_id)
        for k, t, v, li in zip(c.track, c.time, c.speed, c.lane, strict=True)
    )
    # e crosses at t = 20 s, at y = 11.0 exactly on the boundary of lanes 2 and 3 -> lane 2 or 3
    assert [g[0] for g in got] == ["a", "b", "c", "d", "e"]
    assert got[0][1:] == (20.0, 25.0, "1")
    assert got[1][1:] == (20.0, 20.0, "1")
    assert got[2][1:] == (50.0, 10.0, "1")
    assert got[3][1:] == (62.5, 8.0, "2")
    assert got[4][1] == 20.0 and got[4][3] in ("2", "3")
    assert list(c.time) == sorted(c.time)


def test_lane_statistics_by_hand():
    lanes = straight_road()
    specs = [s for s in _specs() if s[0] != "e"]
    c = detector_crossings(_drive(specs, 10.0), lanes, AT)
    rows = lane_statistics(c, lanes, interval_s=30.0, t0=0.0)
    by = {(r.lane_id, r.start_s): r for r in rows}
    # lane 1, [0, 30): a (90 km/h) and b (72 km/h, a truck), both at 20 s
    r = by[("1", 0.0)]
    assert (r.vehicles, r.heavy_vehicles) == (2, 1)
    assert r.flow_veh_h == pytest.approx(240.0)
    assert r.time_mean_speed_kmh == pytest.approx(81.0)
    sms = 2 / (1 / 90 + 1 / 72)
    assert r.space_mean_speed_kmh == pytest.approx(sms)
    assert r.density_veh_km == pytest.approx(240.0 / sms)
    assert r.mean_headway_s == pytest.approx(0.0)  # b crosses as a does
    assert r.v85_kmh == pytest.approx(72 + 0.85 * 18)
    # lane 1, [30, 60): c alone, 30 s after b
    r = by[("1", 30.0)]
    assert (r.vehicles, r.mean_headway_s, r.v85_kmh) == (1, 30.0, pytest.approx(36.0))
    # lane 1, [60, 90): empty, listed with zeros
    r = by[("1", 60.0)]
    assert (r.vehicles, r.flow_veh_h, r.density_veh_km) == (0, 0.0, 0.0)
    assert math.isnan(r.time_mean_speed_kmh) and math.isnan(r.mean_headway_s)
    # lane 2: d at 62.5 s in [60, 90); the pedestrian is not counted
    assert by[("2", 0.0)].vehicles == 0 and by[("2", 30.0)].vehicles == 0
    r = by[("2", 60.0)]
    assert r.vehicles == 1 and r.space_mean_speed_kmh == pytest.approx(28.8)
    assert math.isnan(r.mean_headway_s)  # no earlier crossing in the lane
    assert {k[0] for k in by} == {"1", "2"} and len(rows) == 2 * 3


def test_interval_boundary_belongs_to_the_later_interval():
    lanes = straight_road()
    # crossing exactly at t = 30 s and just before it
    specs = [
        ("x", "CAR", 500.0 - 30.0 * 20.0, 20.0, _const(LANE_Y["1"])),
        ("y", "CAR", 500.0 - 29.99 * 20.0, 20.0, _const(LANE_Y["1"])),
    ]
    rows = lane_statistics(
        detector_crossings(_drive(specs, 10.0), lanes, AT), lanes, interval_s=30.0, t0=0.0
    )
    assert [(r.start_s, r.vehicles) for r in rows] == [(0.0, 1), (30.0, 1)]


def test_an_id_switch_away_from_the_line_counts_once():
    lanes = straight_road()
    # one car, its track renamed at t = 10 s (x = 250 m), crosses x = 500 at t = 20 s
    t = np.arange(0.0, 40.0, 0.1)
    x = 25.0 * t
    ids = np.where(t < 10.0, "old", "new")
    rec = Recording.from_columns(t, ids, x, np.full(len(t), LANE_Y["1"]))
    c = detector_crossings(rec, lanes, AT)
    assert len(c) == 1 and c.time[0] == pytest.approx(20.0)


def test_default_detector_and_bad_input():
    lanes = straight_road()
    d = default_detector(lanes)
    assert (d.x, d.name) == (500.0, "mid")
    with pytest.raises(InputError, match="on no lane"):
        detector_crossings(_drive(_specs(), 10.0), lanes, VirtualDetector("off", 500.0, 80.0))
    c = detector_crossings(_drive(_specs(), 10.0), lanes, AT)
    with pytest.raises(InputError, match="positive"):
        lane_statistics(c, lanes, interval_s=0.0)


def test_grouped_figures_equal_numpy_per_interval():
    """The vectorised per-interval figures against numpy on each interval's own crossings."""
    from roadwatch.traffic.detectors import _grouped

    rng = np.random.default_rng(5)
    bins = rng.integers(0, 7, 400)
    bins[bins == 3] = 4  # interval 3 stays empty
    kmh = rng.uniform(20, 160, 400)
    head = np.where(rng.random(400) < 0.1, np.nan, rng.uniform(0.5, 9, 400))
    heavy = rng.random(400) < 0.2
    g = _grouped(bins, kmh, head, heavy, 7)
    for b in range(7):
        m = bins == b
        if not m.any():
            assert g["n"][b] == 0 and np.isnan(g["v85"][b]) and np.isnan(g["tms"][b])
            continue
        v = kmh[m]
        assert g["n"][b] == m.sum() and g["heavy"][b] == heavy[m].sum()
        assert g["tms"][b] == pytest.approx(v.mean())
        assert g["sms"][b] == pytest.approx(len(v) / np.sum(1 / v))
        assert g["v85"][b] == pytest.approx(np.percentile(v, 85))
        assert g["headway"][b] == pytest.approx(np.nanmean(head[m]))


@pytest.mark.parametrize("hz", [10.0, 25.0])
def test_an_id_switch_at_the_line_counts_once(hz):
    """Car "a" (lane 2, 20 m/s) loses its id 0.3 s before x = 500 and comes back as "b" 0.3 s
    after it; "c" ends before the line and nothing continues it; "d" starts after the line,
    far from any ending track: neither is a crossing."""
    t = np.round(np.arange(0.0, 60.0, 1.0 / hz), 6)
    x = 300.0 + 20.0 * t  # at x = 500 at t = 10 s
    a = t <= 9.7 + 1e-9
    b = t >= 10.3 - 1e-9
    c = t <= 30.0  # lane 1, ends at x = 360 + 6 * 30 = 480 (20 m before the line) and stops
    d = (t >= 40.0) & (t <= 50.0)  # lane 3, starts at x = 520
    rec = Recording.from_columns(
        np.concatenate([t[a], t[b], t[c], t[d]]),
        np.array(["a"] * a.sum() + ["b"] * b.sum() + ["c"] * c.sum() + ["d"] * d.sum()),
        np.concatenate([x[a], x[b], 300.0 + 6.0 * t[c], 520.0 + 20.0 * (t[d] - 40.0)]),
        np.concatenate(
            [
                np.full(a.sum() + b.sum(), LANE_Y["2"]),
                np.full(c.sum(), LANE_Y["1"]),
                np.full(d.sum(), LANE_Y["3"]),
            ]
        ),
    )
    cr = detector_crossings(rec, straight_road(), AT)
    assert len(cr) == 1
    assert cr.time[0] == pytest.approx(10.0, abs=1e-6)
    assert cr.speed[0] == pytest.approx(20.0, rel=1e-6)
    assert rec.track_names[cr.track[0]] == "a"
