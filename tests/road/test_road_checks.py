"""Map checks: share of detections on a lane, vehicles driving against their lane, warnings."""

from __future__ import annotations

import numpy as np

from roadwatch.config import load_config
from roadwatch.recording import Recording
from roadwatch.road.checks import check_map
from roadwatch.road.lanes import straight_road

#: s, m/s: 10 s at 10 Hz, 25 m/s (90 km/h, far above the 10 km/h of a moving vehicle).
T = np.arange(0.0, 10.0, 0.1)
SPEED = 25.0


def _recording(tracks: list[tuple[str, float, float, float]]) -> Recording:
    """Tracks (id, x0 m, y m, vx m/s) driving straight along x."""
    cols: dict[str, list] = {"t": [], "id": [], "x": [], "y": []}
    for tid, x0, y, vx in tracks:
        cols["t"].append(T)
        cols["id"].append(np.full(len(T), tid))
        cols["x"].append(x0 + vx * T)
        cols["y"].append(np.full(len(T), y))
    t, ids, x, y = (np.concatenate(cols[k]) for k in ("t", "id", "x", "y"))
    return Recording.from_columns(t, ids, x, y)


def test_lane_mostly_driven_against_is_flagged() -> None:
    lane_map = straight_road(n_lanes=2)  # lanes "1" (y 5.375), "2" (y 9.125), shoulder (1.75)
    tracks = [(f"w{i}", 100.0 + 20 * i, 5.375, SPEED) for i in range(4)]  # 4 with lane "1"
    tracks += [(f"a{i}", 800.0 + 20 * i, 9.125, -SPEED) for i in range(3)]  # 3 against "2"
    tracks += [("b", 100.0, 9.125, SPEED)]  # 1 with "2": lane "2" has 3 of 4 against (75 %)
    tracks += [("stop", 300.0, 1.75, 0.0)]  # standing on the shoulder: not moving, not counted
    tracks += [("off", 100.0, 40.0, SPEED)]  # beside the road
    check = check_map(lane_map, _recording(tracks), load_config())
    assert check.detections == 10 * len(T)
    assert check.on_lane == 9 * len(T) and check.share_on_lane == 0.9
    by_id = {c.lane_id: c for c in check.lanes}
    assert (by_id["1"].vehicles, by_id["1"].against) == (4, 0)
    assert (by_id["2"].vehicles, by_id["2"].against) == (4, 3)
    assert (by_id["shoulder"].vehicles, by_id["shoulder"].against) == (0, 0)
    assert np.isnan(by_id["shoulder"].share_against)
    assert check.vehicles == 8 and check.share_with == 5 / 8
    assert check.warnings == (
        "lane 2: 75 % of moving vehicles drive against its direction; is the map reversed?",
    )


def test_a_single_wrong_way_driver_is_no_map_warning() -> None:
    """Below MIN_VEHICLES moving vehicles a lane is not judged: one wrong-way driver is an event."""
    lane_map = straight_road(n_lanes=2)
    tracks = [("ww", 900.0, 9.125, -SPEED), ("x", 100.0, 9.125, SPEED), ("y", 100.0, 5.375, SPEED)]
    check = check_map(lane_map, _recording(tracks), load_config())
    assert {c.lane_id: c.against for c in check.lanes}["2"] == 1
    assert check.warnings == ()
