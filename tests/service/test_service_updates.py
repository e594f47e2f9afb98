"""Live updates of open events reach the service as new versions (issue 11): a jam whose queue
grows keeps one incident, active, with its current tail in each version, and ends with the
final event the detector gives; pure book + stream detector, no server."""

from __future__ import annotations

import numpy as np

from roadwatch.config import load_config
from roadwatch.events import Event
from roadwatch.pipeline.detect import detect
from roadwatch.pipeline.events import Update
from roadwatch.pipeline.stream import StreamDetector, iter_frames
from roadwatch.recording import Recording
from roadwatch.road.lanes import straight_road
from roadwatch.service.book import EventBook

LANE1, LANE2 = 5.375, 9.125  # lane centres of straight_road() (m)


def jam(kind: str, end: float, tail_x: float) -> Update:
    """The detector's update of ``kind`` of one jam whose queue's tail is at ``tail_x`` (m)."""
    details = {"vehicles_waiting": 5, "tail_x": tail_x, "tail_y": LANE1}
    ev = Event(
        type="traffic_jam",
        track_ids=("a", "b"),
        start_time=10.0,
        end_time=end,
        x=1.0,
        y=2.0,
        detected_time=40.0,
        details=details,
    )
    return Update(kind, ev, "test")


def test_an_update_is_a_version_of_the_open_incident_not_its_end():
    book = EventBook("s", keep_s=600)
    (c1,) = book.apply([jam("raised", 40.0, 500.0)], 40.0)
    (c2,) = book.apply([jam("updated", 50.0, 480.0)], 50.0)
    assert c2.incident.id == c1.incident.id
    assert (c2.version, c2.change, c2.event["active"]) == (2, "updated", True)
    assert c2.event["details"]["tail_x"] == 480.0
    (c3,) = book.apply([jam("ended", 60.0, 470.0)], 60.0)
    assert (c3.version, c3.change, c3.event["active"]) == (3, "ended", False)


def growing_queue() -> Recording:
    """B stands in lane 1 at 600 m; car k (1..14) appears standing 7.6 k m behind it at 5 k s;
    lane 2 flows (10 cars at 30 m/s); 100 s at 10 Hz."""
    t = np.round(np.arange(0.0, 100.0, 0.1), 6)
    cols: dict[str, list] = {"t": [], "id": [], "x": [], "y": []}

    def add(name, tt, x, y):
        cols["t"].append(tt)
        cols["id"].append(np.full(len(tt), name))
        cols["x"].append(np.broadcast_to(x, tt.shape))
        cols["y"].append(np.full(len(tt), y))

    add("B", t, np.full(len(t), 600.0), LANE1)
    for k in range(1, 15):
        tt = t[t >= 5 * k]
        add(f"q{k:02d}", tt, np.full(len(tt), 600 - 7.6 * k), LANE1)
    for k in range(10):
        add(f"f{k}", t, (k * 100 + 30.0 * t) % 1000.0, LANE2)
    c = {k: np.concatenate(v) for k, v in cols.items()}
    return Recording.from_columns(c["t"], c["id"], c["x"], c["y"])


def test_a_growing_queue_is_one_incident_whose_versions_follow_its_tail():
    # 5 wait from 25.1 s: the jam is raised at 55.1 s (11 waiting, tail at car 11); default
    # limits: 14 waiting at 70.1 s (3 more, tail 22.8 m further): one update; the end at 99.9 s
    rec, lanes, cfg = growing_queue(), straight_road(), load_config()
    det = StreamDetector(lanes, cfg)
    book = EventBook("s", keep_s=600)
    versions = []
    for t, cols in iter_frames(rec):
        ids = cols.pop("track_id")
        ups = det.push(t, ids, cols.pop("x"), cols.pop("y"), **cols)
        versions += [c for c in book.apply(ups, t) if c.incident.type == "traffic_jam"]
    final = det.finish()
    versions += [c for c in book.finish(final, 99.9) if c.incident.type == "traffic_jam"]
    assert len({c.incident.id for c in versions}) == 1
    assert [(c.version, c.change) for c in versions] == [
        (1, "confirmed"),
        (2, "updated"),
        (3, "ended"),
    ]
    tails = [c.event["details"]["tail_x"] for c in versions]
    assert np.allclose(tails, [600 - 7.6 * 11, 600 - 7.6 * 14, 600 - 7.6 * 14])
    assert [c.event["details"]["vehicles_waiting"] for c in versions] == [11, 14, 14]
    # the last version is the final event, as the batch gives it
    (bj,) = [e for e in detect(rec, lanes, cfg) if e.type == "traffic_jam"]
    last = {k: v for k, v in versions[-1].event.items() if k in bj.to_dict()}
    assert last == bj.to_dict()
