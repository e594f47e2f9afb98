"""The truth's queued vehicles, queue cause links and speeding, from hand-built vehicle states
(no SUMO needed): numbers worked out by hand."""

from __future__ import annotations

import numpy as np
import pytest
from test_sim_truth import CAR_LEN, LANE_Y, make_tracks

from roadwatch.sim.queues import PlaceBlocker, queued_mask
from roadwatch.sim.scenarios import WARMUP_S, plan_scenario
from roadwatch.sim.truth import build_truth, speeding_events

FRAMES = np.arange(100, 301)  # 10.0 .. 30.0 s at 10 Hz


def stand(front: float, lane: int) -> tuple[np.ndarray, np.ndarray, int]:
    return FRAMES, np.full(FRAMES.size, front), lane


def scene() -> dict:
    """W stands (broken down) in lane 1 with its front at 1300 (rear 1295.5); its zone, in every
    lane, reaches 120 m before its rear (fronts from 1175.5). Standing in lane 1 behind it: A
    (front 1290: gap 5.5 m), B (1250: gap 35.5 m to A's rear 1285.5), C (1208: gap 37.5 m),
    G (1170: gap 33.5 m, outside the zone: queued by the chain only), H (1120: gap 45.5 m, more
    than 40 m). D stands in lane 2 at 1260 (in the zone, nobody ahead), E in lane 3 at 1100
    (outside it); F drives through lane 2 at 30 m/s."""
    return {
        "W": stand(1300.0, 1),
        "A": stand(1290.0, 1),
        "B": stand(1250.0, 1),
        "C": stand(1208.0, 1),
        "G": stand(1170.0, 1),
        "H": stand(1120.0, 1),
        "D": stand(1260.0, 2),
        "E": stand(1100.0, 3),
        "F": (FRAMES, 1000.0 + 30.0 * (FRAMES - 100) / 10.0, 2),
    }


def test_queued_by_hand():
    tr = make_tracks(scene())
    blocker = tr.vid == "W"
    q = queued_mask(tr, blocker)
    queued = sorted({str(v) for v in tr.vid[q]})
    assert queued == ["A", "B", "C", "D", "G"]
    # without the blocker nothing explains the stops
    assert not queued_mask(tr, np.zeros(len(tr.t), dtype=bool)).any()
    # a closed lane 3 beginning at 1150 explains every lane from 120 m before it to 10 m past
    # it (fronts 1030 .. 1160): E (1100) and H (1120); G (1170) is past that, behind C
    q2 = queued_mask(tr, np.zeros(len(tr.t), dtype=bool), [PlaceBlocker(1150.0, 3)])
    assert sorted({str(v) for v in tr.vid[q2]}) == ["E", "H"]
    # a signal at 1330 explains the fronts 1290 .. 1340 (W, A), and the chain behind them
    q3 = queued_mask(tr, np.zeros(len(tr.t), dtype=bool), [PlaceBlocker(1330.0)])
    assert sorted({str(v) for v in tr.vid[q3]}) == ["A", "B", "C", "G", "W"]


def test_breakdown_queue_is_dont_care_and_the_jam_names_its_cause():
    plan = plan_scenario("breakdown_lane", 0, 60.0)
    log = {
        "collisions": [],
        "incident": {
            "vehicles": ["W"],
            "trigger_time": WARMUP_S + 5.0,
            "lane": 1,
            "stop_x": 1300.0,
        },
    }
    truth = build_truth(plan, make_tracks(scene()), log)
    cared = [(e.type, e.track_ids) for e in truth.events if not e.details.get("dont_care")]
    assert sorted(cared) == [
        ("breakdown", ("W",)),
        ("standing_vehicle", ("W",)),
        ("traffic_jam", ("A", "B", "C", "D", "E", "G", "H", "W")),  # all standing in the FOV
    ]
    dc = [e for e in truth.events if e.details.get("dont_care")]
    assert sorted(e.track_ids[0] for e in dc) == ["A", "B", "C", "D", "G"]
    assert all(e.type == "standing_vehicle" and e.details["cause"] == "queue" for e in dc)
    assert all((e.start_time, e.end_time) == (10.0, 30.0) for e in dc)
    assert truth.counts["dont_care_standing_vehicle"] == 5
    assert truth.counts["events_standing_vehicle"] == 1
    (jam,) = [e for e in truth.events if e.type == "traffic_jam"]
    assert jam.details["cause"] == "breakdown"
    assert jam.details["cause_event"] == {
        "type": "breakdown",
        "start_time": 10.0,
        "track_ids": ["W"],
    }
    q = jam.details["queue"]
    assert q["t"] == [10.0 + k for k in range(21)]
    assert set(q["waiting"]) == {5}  # A, B, C, D, G
    # tail: G (centre 1170 - 2.25), head: A (centre 1287.75)
    assert set(q["tail_x"]) == {1170.0 - CAR_LEN / 2} and set(q["tail_y"]) == {LANE_Y[1]}
    assert set(q["length_m"]) == {120.0}


def test_speeding_truth_by_hand():
    plan = plan_scenario("normal", 0, 60.0)  # limit 130 km/h: speeding above 140 for 2 s
    f30 = np.arange(0, 31)  # 0 .. 3 s
    f15 = np.arange(0, 16)  # 0 .. 1.5 s
    vehicles = {
        "fast": (f30, 1010.0 + 40.0 * f30 / 10.0, 1),  # 144 km/h for 3 s: speeding
        "band": (f30, 1010.0 + 38.0 * f30 / 10.0, 2),  # 136.8 km/h: within 5 km/h below
        "legal": (f30, 1010.0 + 37.0 * f30 / 10.0, 3),  # 133.2 km/h: nothing
        "brief": (f15, 1200.0 + 40.0 * f15 / 10.0, 1),  # 144 km/h for only 1.5 s
        "hair": (f30, 1200.0 + 39.2 * f30 / 10.0, 2),  # 141.12 km/h: less than 2 km/h over 140
    }
    events = speeding_events(plan, make_tracks(vehicles))
    true = [
        (e.track_ids[0], e.start_time, e.end_time) for e in events if not e.details.get("dont_care")
    ]
    assert true == [("fast", 0.0, 3.0)]
    dc = sorted(e.track_ids[0] for e in events if e.details.get("dont_care"))
    assert dc == ["band", "brief", "fast", "hair"]
    (fast,) = [e for e in events if e.track_ids == ("fast",) and not e.details.get("dont_care")]
    assert fast.details["max_speed_kmh"] == pytest.approx(144.0)
    assert fast.x == pytest.approx(1010.0 - CAR_LEN / 2) and fast.lane_id == "1"


def test_wrong_way_driver_standing_face_to_face_is_dont_care():
    plan = plan_scenario("wrong_way", 0, 60.0)
    # the wrong-way car stands in lane 3 from 10 to 30 s; the car it faces stands 6 m away
    vehicles = {"ww": stand(1200.0, 3), "car": stand(1190.0, 3)}
    log = {"collisions": [], "incident": {"vehicles": ["ww"], "lane": 3}}
    truth = build_truth(plan, make_tracks(vehicles), log)
    by = {(e.type, e.track_ids): e for e in truth.events}
    assert set(by) == {
        ("wrong_way", ("ww",)),
        ("standing_vehicle", ("ww",)),
        ("standing_vehicle", ("car",)),
    }
    ww, car = by[("standing_vehicle", ("ww",))], by[("standing_vehicle", ("car",))]
    assert ww.details["dont_care"] and ww.details["cause"] == "wrong_way"
    assert car.details["dont_care"] and car.details["cause"] == "queue"  # it waits for ww
    assert (ww.start_time, ww.end_time) == (10.0, 30.0)
