"""``lane_closure`` and the queue truth in SUMO: a lane closed inside the field of view, the merge
queue before it as a jam, its vehicles don't-care standing vehicles; a crash's queue linked to
the accident. Short recordings (60 s, one SUMO run each)."""

from __future__ import annotations

import pytest

from roadwatch.sim.run import sumo_available

pytestmark = [
    pytest.mark.sim,
    pytest.mark.skipif(not sumo_available(), reason="SUMO (roadwatch[sim]) is not installed"),
]

_cache: dict[str, object] = {}


def scenario(kind: str, duration: float = 60.0):
    from roadwatch.sim.simulate import simulate

    if kind not in _cache:
        _cache[kind] = simulate(kind, 1, duration, 10, "clean")
    return _cache[kind]


def cared(events):
    return [e for e in events if not e.details.get("dont_care")]


def test_lane_closure_merge_queue():
    sc = scenario("lane_closure")
    inc = sc.plan.incident
    road = sc.plan.road
    assert road.fov_start_m < inc["start_x"] < road.fov_end_m
    tr = sc.tracks
    lane = int(inc["lane"])
    log = sc.sumo_log["incident"]
    # nobody drives or stands in the closed stretch, and the barriers are not in the tracks
    closed = (tr.lane == lane) & (tr.x > inc["start_x"]) & (tr.x < log["end_x"])
    assert not closed.any()
    assert not any(str(v).startswith("barrier") for v in set(tr.vid.tolist()))
    assert log["end_x"] > inc["start_x"] + 100.0
    # the merge queue stands in the FOV: a jam, caused by the closure (no event to link)
    jam = [e for e in cared(sc.events) if e.type == "traffic_jam"]
    assert jam and all(e.details["cause"] == "lane_closure" for e in jam)
    assert all("cause_event" not in e.details for e in jam)
    queue = jam[0].details["queue"]
    assert max(queue["waiting"]) >= 6
    assert all(x <= inc["start_x"] + 10.0 for x in queue["tail_x"])
    # its vehicles stand as don't-care standing vehicles, before the closure's start
    dc = [e for e in sc.events if e.type == "standing_vehicle" and e.details.get("dont_care")]
    assert len(dc) >= 6
    assert all(e.x <= inc["start_x"] + 10.0 for e in dc)
    assert not [e for e in cared(sc.events) if e.type == "standing_vehicle"]
    absent = set(sc.meta.absent_types)
    assert {"accident", "breakdown", "wrong_way", "standing_shoulder"} <= absent
    # the queue's vehicles in the truth stand or crawl (slower than 20 km/h) there
    vid_rows = {v: tr.rows_of(v) for v in {e.details["source_ids"][0] for e in dc}}
    for e in dc:
        rows = vid_rows[e.details["source_ids"][0]]
        rows = rows[(tr.t[rows] >= e.start_time) & (tr.t[rows] <= e.end_time)]
        assert tr.speed[rows].min() < 20.0 / 3.6


def test_crash_queue_links_to_the_accident():
    sc = scenario("pileup", 90.0)
    (acc,) = [e for e in sc.events if e.type == "accident"]
    jams = [e for e in sc.events if e.type == "traffic_jam"]
    assert jams, "the queue behind the wrecks reaches six vehicles within 90 s"
    for jam in jams:
        assert jam.details["cause"] == "accident"
        # the link names the accident by the output's track ids (after the noise's id mapping)
        assert jam.details["cause_event"] == {
            "type": "accident",
            "start_time": acc.start_time,
            "track_ids": list(acc.track_ids),
        }
    # the wrecks are cared-for standing vehicles, the queue behind them don't-care
    wrecks = [e for e in cared(sc.events) if e.type == "standing_vehicle"]
    assert wrecks and all(e.details["cause"] == "accident" for e in wrecks)
    dc = [e for e in sc.events if e.type == "standing_vehicle" and e.details.get("dont_care")]
    assert dc and not {e.track_ids for e in dc} & {e.track_ids for e in wrecks}
    assert all(e.start_time >= acc.start_time for e in dc)
