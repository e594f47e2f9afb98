"""The live stream and the batch driver give identical events (types, tracks, times, places,
detected_time, status, details) on recorded scenarios: noisy synthetic traffic with incidents,
dropouts, irregular timestamps and ID switches, and simulated SUMO scenarios when SUMO is there.
"""

from __future__ import annotations

import numpy as np
import pytest

from roadwatch.config import load_config
from roadwatch.pipeline.detect import StreamDetector, detect, iter_frames, run_stream
from roadwatch.pipeline.events import UPDATE_KINDS
from roadwatch.pipeline.synthetic import free_flow
from roadwatch.recording import Recording
from roadwatch.road.lanes import straight_road

LANES = straight_road()


def _assert_same(rec: Recording, cfg) -> list:
    batch = detect(rec, LANES, cfg)
    stream = run_stream(rec, LANES, cfg)
    assert [e.to_dict() for e in batch] == [e.to_dict() for e in stream]
    return batch


def _messy_traffic(seed: int) -> Recording:
    """Free flow plus a rear-end crash, a breakdown on the shoulder, a wrong-way driver, with
    jittered timestamps, 3 % dropped detections and ID switches."""
    rng = np.random.default_rng(seed)
    base = free_flow(duration_s=50.0, hz=10.0, n_vehicles=30, noise_m=0.2, seed=seed)
    t, ids = base.timestamp.copy(), base.track_id.astype(str)
    x, y = base.x.copy(), base.y.copy()
    extra_t, extra_id, extra_x, extra_y = [], [], [], []
    tt = np.round(np.arange(0, 50, 0.1), 3)
    # rear-end: A stands in lane 1 at x=700 from 10 s; B arrives at 25 m/s, hits at t = 20 s
    for k, ti in enumerate(tt):
        if ti >= 10:
            extra_t.append(ti), extra_id.append("A"), extra_x.append(700.0), extra_y.append(5.375)
        xb = 695.5 - 25 * (20 - ti) if ti < 20 else 695.5 + 0.3
        if ti >= 8:
            extra_t.append(ti), extra_id.append("B"), extra_x.append(xb), extra_y.append(5.375)
        if 5 <= ti < 45:  # shoulder breakdown, 40 s
            extra_t.append(ti), extra_id.append("S"), extra_x.append(300.0), extra_y.append(1.75)
        if ti < 30:  # wrong way in lane 3
            (
                extra_t.append(ti),
                extra_id.append("W"),
                extra_x.append(950 - 28 * ti),
                extra_y.append(12.9),
            )
        del k
    t = np.concatenate([t, extra_t])
    ids = np.concatenate([ids, extra_id])
    x = np.concatenate([x, np.array(extra_x) + rng.normal(0, 0.2, len(extra_x))])
    y = np.concatenate([y, np.array(extra_y) + rng.normal(0, 0.2, len(extra_y))])
    # jitter (per detection, within the frame) and drop 3 %
    frame = np.round(t * 10).astype(np.int64)
    t = t + rng.uniform(0, 0.01, len(t))
    keep = rng.uniform(size=len(t)) > 0.03
    # ID switches: some tracks get a new id from the middle on
    switch = np.isin(ids, rng.choice(np.unique(ids), 5, replace=False)) & (frame > 250)
    ids = np.where(switch, np.char.add(ids, "_b"), ids)
    return Recording.from_columns(t[keep], ids[keep], x[keep], y[keep], frame=frame[keep])


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("preset", ["default", "paper"])
def test_stream_equals_batch_on_messy_synthetic_traffic(seed, preset):
    events = _assert_same(_messy_traffic(seed), load_config(preset))
    types = {e.type for e in events if e.counts}
    if preset == "default":
        assert {"accident", "standing_shoulder", "breakdown", "wrong_way"} <= types


def test_stream_updates_are_bounded_delay_and_final_list_matches():
    rec = _messy_traffic(3)
    det = StreamDetector(LANES, load_config())
    raised = {}
    for t, cols in iter_frames(rec):
        ids = cols.pop("track_id")
        for u in det.push(t, ids, cols.pop("x"), cols.pop("y"), **cols):
            ev = u.event
            # an update is issued at the frame it describes: never later than its detection
            assert ev.detected_time is not None and ev.detected_time <= t + 1e-9
            # it says what happened: a raise is the event's first update, an end its last
            assert u.kind in UPDATE_KINDS and u.reason
            key = (ev.type, ev.track_ids, ev.start_time)
            assert (u.kind == "raised") == (key not in raised) or ev.type == "accident"
            raised.setdefault((ev.type, ev.track_ids, ev.start_time), ev)
    final = det.finish()
    assert final == detect(rec, LANES, load_config())
    # every final event was reported live first (same key)
    for e in final:
        assert (e.type, e.track_ids, e.start_time) in raised or e.type == "accident"


def test_memory_state_is_freed_for_vanished_tracks():
    cfg = load_config()
    det = StreamDetector(LANES, cfg)
    for k in range(300):  # a new vehicle every frame, each seen 5 frames
        t = k * 0.1
        ids = [f"v{j}" for j in range(max(0, k - 4), k + 1)]
        det.push(t, ids, np.full(len(ids), 100.0 + k), np.full(len(ids), 9.125))
    # 300 tracks came and went; a track is freed once unseen for max_lookback_s, checked every
    # max_lookback_s: at most 2 * max_lookback_s * 10 tracks/s linger beside the 5 visible
    assert det.n_live_tracks <= 5 + 2 * 10 * cfg.max_lookback_s + 1
    assert det.n_live_tracks < 300 / 5


@pytest.mark.sim
@pytest.mark.parametrize(
    ("kind", "seed", "duration_s", "rate_hz", "noise"),
    [
        ("rear_end", 1, 40.0, 10, "moderate"),
        ("side_swipe", 1, 40.0, 10, "moderate"),
        # heavy noise: a 3 s gap in a speeding track (the batch once let a run span it), and a
        # breakdown whose stop has tolerated gaps (the stream once lost its latch in them)
        ("normal", 13, 90.0, 10, "heavy"),
        ("side_swipe", 11, 90.0, 25, "heavy"),
    ],
)
def test_stream_equals_batch_on_simulated_scenarios(kind, seed, duration_s, rate_hz, noise):
    pytest.importorskip("libsumo")
    from roadwatch.sim.simulate import simulate

    sc = simulate(kind, seed=seed, duration_s=duration_s, rate_hz=rate_hz, noise=noise)
    cfg = load_config()
    batch = detect(sc.recording, sc.lanes, cfg)
    stream = run_stream(sc.recording, sc.lanes, cfg)
    assert [e.to_dict() for e in batch] == [e.to_dict() for e in stream]


def test_bad_stream_input_is_an_input_error():
    from roadwatch.errors import InputError

    det = StreamDetector(LANES, load_config())
    det.push(1.0, ["a"], np.array([10.0]), np.array([5.0]))
    with pytest.raises(InputError, match="not after"):
        det.push(1.0, ["a"], np.array([11.0]), np.array([5.0]))
    with pytest.raises(InputError, match="twice"):
        det.push(2.0, ["a", "a"], np.array([11.0, 12.0]), np.array([5.0, 5.0]))


def test_track_twice_in_one_frame_is_an_input_error_in_batch():
    from roadwatch.errors import InputError

    rec = Recording.from_columns(
        np.array([0.0, 0.05, 0.1]), np.array(["a", "a", "a"]), np.array([0.0, 1.0, 2.0]),
        np.full(3, 5.0), frame=np.array([0, 0, 1]),
    )  # fmt: skip
    with pytest.raises(InputError, match="twice in frame"):
        detect(rec, LANES, load_config())
