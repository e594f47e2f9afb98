"""A closed lane holds its jam (``traffic_jam.hold_blocked``): the queue before a closure drains
to two waiting vehicles for 40 s (longer than the jam's 20-s tolerance) and builds again; the
vehicles at its head left by changing lanes (head exits: a blocked point). One jam with the hold,
two without; live = batch both ways."""

from __future__ import annotations

import numpy as np
import pytest

from roadwatch.config import load_config
from roadwatch.pipeline.batch import detect_batch
from roadwatch.pipeline.stream import run_stream
from roadwatch.recording import Recording
from roadwatch.road.lanes import straight_road

LANES = straight_road()
Y1, Y2 = 5.375, 9.125  # lanes 1 and 2
HZ = 10.0
T = np.round(np.arange(0.0, 150.0, 1.0 / HZ), 6)


def _closure() -> Recording:
    """Lane 1 closed at x = 605 m. Q0..Q6 stand in lane 1 from t = 0 (9 m apart, Q0 at the
    head); Q0..Q4 leave one by one (t = 40, 44, ..., 56), each jumping into lane 2 and driving off
    at 15 m/s; Q5, Q6 wait on; Q7..Q12 arrive at t = 85..90 and stand behind them."""
    cols: dict[str, list] = {"t": [], "id": [], "x": [], "y": []}

    def add(name: str, sel: np.ndarray, x: np.ndarray, y: np.ndarray) -> None:
        cols["t"].append(T[sel])
        cols["id"].append(np.full(int(sel.sum()), name))
        cols["x"].append(x[sel])
        cols["y"].append(y[sel])

    for k in range(7):
        slot = 600.0 - 9.0 * k
        leave = 40.0 + 4.0 * k if k < 5 else np.inf
        gone = leave <= T
        x = np.where(gone, slot + 15.0 * (T - leave), slot)
        add(f"Q{k}", x < 1000.0, x, np.where(gone, Y2, Y1))
    for k in range(7, 13):
        arrive = 85.0 + (k - 7)
        add(f"Q{k}", arrive <= T, np.full(len(T), 600.0 - 9.0 * k), np.full(len(T), Y1))
    t = np.concatenate(cols["t"])
    return Recording.from_columns(
        timestamp=t,
        track_id=np.concatenate(cols["id"]),
        x=np.concatenate(cols["x"]),
        y=np.concatenate(cols["y"]),
        frame=np.round(t * HZ).astype(np.int64),
    )


def _jams(events):
    return [
        (round(e.start_time, 1), round(e.end_time, 1)) for e in events if e.type == "traffic_jam"
    ]


@pytest.mark.parametrize(("hold", "n_jams"), [(True, 1), (False, 2)])
def test_a_closed_lane_holds_its_jam(hold: bool, n_jams: int) -> None:
    cfg = load_config().with_(traffic_jam={"hold_blocked": hold})
    rec = _closure()
    batch = detect_batch(rec, LANES, cfg)
    jams = _jams(batch)
    assert len(jams) == n_jams, jams
    assert jams[0][0] < 5.0 and jams[-1][1] == pytest.approx(T[-1], abs=0.2)
    assert _jams(run_stream(rec, LANES, cfg)) == jams
