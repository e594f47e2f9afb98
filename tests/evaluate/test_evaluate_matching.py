"""Event matching: tolerances, track-id matching, one-to-one greedy order, ties, withdrawn."""

from __future__ import annotations

import numpy as np
import pytest
from event_factory import ev

from roadwatch.evaluate.matching import (
    DEFAULT_RADIUS_M,
    DEFAULT_SLACK_S,
    MatchConfig,
    Tolerance,
    match_events,
    shared_track_pairs,
)


def test_defaults_are_documented_values():
    assert (DEFAULT_SLACK_S, DEFAULT_RADIUS_M) == (5.0, 30.0)
    cfg = MatchConfig()
    assert cfg.tolerance("accident") == Tolerance(5.0, 30.0)


@pytest.mark.parametrize(
    ("pred_start", "pred_end", "matched"),
    [
        (12.0, 18.0, True),  # inside the truth [10, 20]
        (25.0, 30.0, True),  # gap 25 - 20 = 5 s = slack: still a match
        (25.5, 30.0, False),  # gap 5.5 s > 5 s
        (0.0, 5.0, True),  # gap 10 - 5 = 5 s before the start
        (0.0, 4.9, False),  # gap 5.1 s
        (0.0, 100.0, True),  # covers the truth
    ],
)
def test_time_slack(pred_start, pred_end, matched):
    res = match_events([ev(pred_start, pred_end, tracks=("p",))], [ev(10, 20, tracks=("q",))])
    assert (res.tp, res.fp, res.fn) == ((1, 0, 0) if matched else (0, 1, 1))


@pytest.mark.parametrize(
    ("x", "y", "matched"),
    [
        (18.0, 24.0, True),  # distance sqrt(18² + 24²) = 30 m = radius
        (18.0, 24.1, False),  # just beyond 30 m
        (0.0, -29.0, True),
    ],
)
def test_radius(x, y, matched):
    res = match_events([ev(10, 20, x, y, tracks=("p",))], [ev(10, 20, tracks=("q",))])
    assert res.tp == int(matched)


def test_shared_track_matches_without_location():
    truth = [ev(10, 20, 0, 0, tracks=("car7", "car9"))]
    far_shared = ev(10, 20, 5000, 5000, tracks=("car9",))
    far_other = ev(10, 20, 5000, 5000, tracks=("car8",))
    assert match_events([far_shared], truth).tp == 1
    assert match_events([far_other], truth).tp == 0
    # a shared track does not excuse the time test
    late_shared = ev(100, 110, 0, 0, tracks=("car9",))
    assert match_events([late_shared], truth).tp == 0


def test_wrong_type_never_matches():
    res = match_events([ev(10, 20, type="breakdown")], [ev(10, 20, type="accident")])
    assert (res.tp, res.fp, res.fn) == (0, 1, 1)
    assert res.pred_match.tolist() == [-1]
    assert res.truth_match.tolist() == [-1]


def test_duplicate_prediction_is_one_tp_one_fp():
    truth = [ev(10, 20)]
    # input order: the weaker one first; the stronger one (0.9) must take the truth
    pred = [ev(11, 19, confidence=0.4), ev(11, 19, confidence=0.9)]
    res = match_events(pred, truth)
    assert (res.tp, res.fp, res.fn) == (1, 1, 0)
    assert res.pred_match.tolist() == [-1, 0]
    assert res.truth_match.tolist() == [1]
    assert res.pairs == [(1, 0)]


def test_missing_confidence_ranks_as_one():
    pred = [ev(11, 19, confidence=0.99), ev(11, 19)]  # second has no confidence: 1.0
    res = match_events(pred, [ev(10, 20)])
    assert res.pred_match.tolist() == [-1, 0]


def test_confidence_tie_broken_by_earlier_detected_time_then_input_order():
    truth = [ev(10, 20)]
    pred = [
        ev(10, 20, confidence=0.7, detected_time=14.0),
        ev(10, 20, confidence=0.7, detected_time=12.0),  # earlier: wins the tie
    ]
    assert match_events(pred, truth).pred_match.tolist() == [-1, 0]
    same = [ev(10, 20, confidence=0.7, detected_time=12.0) for _ in range(3)]
    assert match_events(same, truth).pred_match.tolist() == [0, -1, -1]
    # without detected_time the start_time orders the tie
    pred = [ev(13, 20, confidence=0.7), ev(11, 20, confidence=0.7)]
    assert match_events(pred, truth).pred_match.tolist() == [-1, 0]


def test_each_prediction_takes_the_truth_it_overlaps_most():
    # truths A [0, 10] and B [8, 30] at one place.
    # P1 (0.9) [5, 25]: overlap with A = 10 - 5 = 5 s, with B = 25 - 8 = 17 s -> takes B.
    # P2 (0.8) [9, 12]: overlap with A = 1 s, B is taken -> takes A.  Two TPs.
    truth = [ev(0, 10), ev(8, 30)]
    pred = [ev(5, 25, confidence=0.9), ev(9, 12, confidence=0.8)]
    res = match_events(pred, truth)
    assert res.pred_match.tolist() == [1, 0]
    assert (res.tp, res.fp, res.fn) == (2, 0, 0)


def test_gap_within_slack_prefers_smaller_gap():
    # pred [20, 20] (a point): truth A ends at 16 (gap 4 s), truth B starts at 22 (gap 2 s) -> B
    truth = [ev(10, 16), ev(22, 30)]
    assert match_events([ev(20, 20)], truth).pred_match.tolist() == [1]


def test_equal_overlap_prefers_shared_track_then_nearest():
    truth = [
        ev(10, 20, 10, 0, tracks=("a",)),
        ev(10, 20, 25, 0, tracks=("b",)),
        ev(10, 20, 20, 0, tracks=("c",)),
    ]
    # same overlap (10 s) with all three; shares track "b" with the second -> the second
    assert match_events([ev(10, 20, 0, 0, tracks=("b",))], truth).pred_match.tolist() == [1]
    # shares nothing: the nearest (10 m) -> the first
    assert match_events([ev(10, 20, 0, 0, tracks=("z",))], truth).pred_match.tolist() == [0]
    # equal distance too: earlier truth in input order
    twins = [ev(10, 20, 5, 0, tracks=("a",)), ev(10, 20, -5, 0, tracks=("b",))]
    assert match_events([ev(10, 20, tracks=("z",))], twins).pred_match.tolist() == [0]


def test_greedy_is_not_an_optimal_assignment():
    # T1 [0, 10] at (0, 0); T2 [0, 4] at (0, 0).
    # P1 (0.9) [0, 10] at (0, 0): overlaps T1 by 10 s, T2 by 4 s -> takes T1.
    # P2 (0.8) [0, 10] at (100, 0) track "x": can reach only T1 (shared track), which is taken.
    # Greedy: P1-T1, P2 unmatched (an optimal assignment would give P1-T2, P2-T1).
    truth = [ev(0, 10, tracks=("x",)), ev(0, 4, tracks=("y",))]
    pred = [
        ev(0, 10, confidence=0.9, tracks=("p",)),
        ev(0, 10, 100, 0, confidence=0.8, tracks=("x",)),
    ]
    res = match_events(pred, truth)
    assert res.pred_match.tolist() == [0, -1]
    assert (res.tp, res.fp, res.fn) == (1, 1, 1)


def test_withdrawn_events_are_ignored():
    truth = [ev(10, 20), ev(50, 60, status="withdrawn")]
    pred = [
        ev(10, 20, confidence=1.0, status="withdrawn"),  # would win, but is not a claim
        ev(10, 20, confidence=0.5),
        ev(50, 60, confidence=0.5),  # the only truth there is withdrawn -> FP
        ev(90, 95, status="withdrawn"),  # unmatched, but not an FP either
    ]
    res = match_events(pred, truth)
    assert res.pred_match.tolist() == [-1, 0, -1, -1]
    assert res.pred_counted.tolist() == [False, True, True, False]
    assert res.truth_counted.tolist() == [True, False]
    assert (res.tp, res.fp, res.fn) == (1, 1, 0)


def test_per_type_override():
    cfg = MatchConfig(per_type={"traffic_jam": Tolerance(slack_s=30.0, radius_m=200.0)})
    assert cfg.tolerance("traffic_jam") == Tolerance(30.0, 200.0)
    assert cfg.tolerance("accident") == Tolerance(5.0, 30.0)
    truth = [
        ev(0, 100, type="traffic_jam", tracks=("a",)),
        ev(0, 100, type="accident", tracks=("a",)),
    ]
    # 150 m away, starting 20 s after the truths end, no shared track
    pred = [ev(120, 130, 150, 0, type=t, tracks=("z",)) for t in ("traffic_jam", "accident")]
    res = match_events(pred, truth, cfg)
    assert res.pred_match.tolist() == [0, -1]


@pytest.mark.parametrize("bad", [-1.0, float("nan"), float("inf")])
def test_bad_tolerances_are_rejected(bad):
    with pytest.raises(ValueError, match="slack_s"):
        MatchConfig(slack_s=bad)
    with pytest.raises(ValueError, match="radius_m"):
        Tolerance(radius_m=bad)
    with pytest.raises(TypeError):
        MatchConfig(per_type={"accident": 5.0})


def test_empty_inputs():
    for pred, truth, counts in (
        ([], [], (0, 0, 0)),
        ([ev(0, 1)], [], (0, 1, 0)),
        ([], [ev(0, 1)], (0, 0, 1)),
    ):
        res = match_events(pred, truth)
        assert (res.tp, res.fp, res.fn) == counts


def test_shared_track_pairs():
    ia, ib = shared_track_pairs([("a", "b"), ("c",), ()], [("b",), ("d", "c"), ("a", "b")])
    # event 0 shares "b" with 0, "a"/"b" with 2 (listed once); event 1 shares "c" with 1
    assert list(zip(ia.tolist(), ib.tolist(), strict=True)) == [(0, 0), (0, 2), (1, 1)]
    ia, ib = shared_track_pairs([], [("a",)])
    assert len(ia) == len(ib) == 0


def _reference_match(pred, truth, slack, radius):
    """Plain-loop reference of the documented rule, over all pairs."""
    live_t = [j for j, t in enumerate(truth) if t.counts]
    order = sorted(
        (i for i, p in enumerate(pred) if p.counts),
        key=lambda i: (
            -(1.0 if pred[i].confidence is None else pred[i].confidence),
            pred[i].start_time if pred[i].detected_time is None else pred[i].detected_time,
            i,
        ),
    )
    used, out = set(), [-1] * len(pred)
    for i in order:
        p, best, best_key = pred[i], -1, None
        for j in live_t:
            t = truth[j]
            if j in used or t.type != p.type:
                continue
            overlap = min(p.end_time, t.end_time) - max(p.start_time, t.start_time)
            shared = bool(set(p.track_ids) & set(t.track_ids))
            dist = ((p.x - t.x) ** 2 + (p.y - t.y) ** 2) ** 0.5
            if overlap < -slack or not (dist <= radius or shared):
                continue
            key = (-overlap, not shared, dist, j)
            if best_key is None or key < best_key:
                best, best_key = j, key
        if best >= 0:
            used.add(best)
            out[i] = best
    return out


@pytest.mark.parametrize("seed", range(6))
def test_matching_agrees_with_a_plain_loop(seed):
    rng = np.random.default_rng(seed)

    def events(n, conf):
        out = []
        for _ in range(n):
            start = float(rng.integers(0, 200))
            out.append(
                ev(
                    start,
                    start + float(rng.choice([0, 3, 10, 60])),
                    float(rng.integers(0, 8)) * 15.0,
                    0.0,
                    type=str(rng.choice(["accident", "breakdown"])),
                    tracks=tuple(f"v{k}" for k in rng.choice(12, size=rng.integers(0, 3))),
                    confidence=float(rng.integers(1, 4)) / 4 if conf else None,
                    detected_time=start + float(rng.integers(0, 3)) if rng.random() < 0.7 else None,
                    status="withdrawn" if rng.random() < 0.1 else "confirmed",
                )
            )
        return out

    pred, truth = events(60, conf=True), events(40, conf=False)
    res = match_events(pred, truth)
    assert res.pred_match.tolist() == _reference_match(pred, truth, 5.0, 30.0)
    assert res.tp > 5


def test_match_config_to_dict():
    cfg = MatchConfig(slack_s=2, per_type={"traffic_jam": Tolerance(30, 200)})
    assert cfg.to_dict() == {
        "slack_s": 2.0,
        "radius_m": 30.0,
        "per_type": {"traffic_jam": {"slack_s": 30.0, "radius_m": 200.0}},
    }
