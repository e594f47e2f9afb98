"""Don't-care truth, queue cause links and tail errors, scored on hand-made events."""

from __future__ import annotations

import pytest
from event_factory import ev

from roadwatch.evaluate import evaluate, match_events
from roadwatch.evaluate.metrics import ScenarioCase, evaluate_many

SV = "standing_vehicle"
DC = {"dont_care": True}


def test_prediction_on_a_dont_care_truth_is_neither_tp_nor_fp():
    truth = [
        ev(10, 60, 0, 0, type=SV, tracks=("wreck",)),
        ev(20, 60, 100, 0, type=SV, tracks=("queued",), details=DC),
    ]
    pred = [
        ev(12, 60, 0, 0, type=SV, tracks=("wreck",)),  # TP
        ev(22, 60, 101, 0, type=SV, tracks=("queued",)),  # on the don't-care truth
        ev(22, 60, 500, 0, type=SV, tracks=("ghost",)),  # FP
    ]
    rep = evaluate(pred, truth, duration_s=3600)
    row = rep.row(SV)
    assert (row.tp, row.fp, row.fn) == (1, 1, 0)
    assert (row.n_pred, row.n_truth) == (2, 1)
    assert row.precision == 0.5 and row.recall == 1.0
    assert (row.dont_care_pred, row.dont_care_truth) == (1, 1)
    assert rep.ignored["dont_care_pred"] == 1 and rep.ignored["dont_care_truth"] == 1
    assert row.false_alarms_per_hour == 1.0
    # AP: ranked TP (t=12) then FP (t=22): precision 1 at recall 1
    assert row.ap == 1.0


def test_unmatched_dont_care_truth_is_no_false_negative():
    truth = [ev(20, 60, 100, 0, type=SV, tracks=("q",), details=DC)]
    rep = evaluate([], truth)
    row = rep.row(SV)
    assert (row.tp, row.fp, row.fn, row.n_truth) == (0, 0, 0, 0)
    assert row.recall is None and row.dont_care_truth == 1


def test_cared_for_truth_is_matched_first():
    # the prediction overlaps the don't-care truth longer, but the wreck's truth takes it
    truth = [
        ev(10, 30, 0, 0, type=SV, tracks=("a",)),
        ev(10, 60, 5, 0, type=SV, tracks=("b",), details=DC),
    ]
    pred = [ev(10, 60, 3, 0, type=SV, tracks=("x",))]
    m = match_events(pred, truth)
    assert m.pred_match.tolist() == [0] and not m.pred_dont_care[0]
    assert (m.tp, m.fp, m.fn) == (1, 0, 0)


def test_several_predictions_may_fall_on_one_dont_care_truth():
    truth = [ev(20, 80, 100, 0, type=SV, tracks=("q",), details=DC)]
    pred = [
        ev(22, 40, 100, 0, type=SV, tracks=("q1",)),
        ev(45, 80, 100, 0, type=SV, tracks=("q2",)),  # the same stop after an ID switch
    ]
    m = match_events(pred, truth)
    assert m.pred_dont_care.tolist() == [True, True]
    assert m.pred_dont_care_match.tolist() == [0, 0]
    assert (m.tp, m.fp, m.fn) == (0, 0, 0)
    assert m.truth_match.tolist() == [0]


def test_dont_care_only_absorbs_its_own_type():
    truth = [ev(20, 80, 100, 0, type=SV, tracks=("q",), details=DC)]
    pred = [ev(22, 40, 100, 0, type="breakdown", tracks=("q",))]
    row = evaluate(pred, truth).row("breakdown")
    assert (row.tp, row.fp) == (0, 1)


def _jam(start, *, cause=None, queue=None, tail=None, det=None):
    details = {}
    if cause is not None:
        details["cause_event"] = cause
    if queue is not None:
        details["queue"] = queue
    if tail is not None:
        details["tail_x"], details["tail_y"] = tail
    return ev(start, start + 100, 50, 0, type="traffic_jam", tracks=(), details=details,
              detected_time=det)  # fmt: skip


def _key(e):
    return {"type": e.type, "start_time": e.start_time, "track_ids": list(e.track_ids)}


def test_cause_link_counts():
    crash_t = ev(10, 200, 0, 0, tracks=("a", "b"))
    crash_p = ev(10.5, 200, 1, 0, tracks=("p1", "p2"))
    other_p = ev(150, 160, 900, 0, tracks=("p9",))  # a false accident elsewhere
    truth = [crash_t, _jam(30, cause=_key(crash_t))]
    linked = ScenarioCase([crash_p, _jam(40, cause=_key(crash_p))], truth)
    wrong = ScenarioCase([crash_p, other_p, _jam(40, cause=_key(other_p))], truth)
    unlinked = ScenarioCase([crash_p, _jam(40)], truth)
    rep = evaluate_many([linked, wrong, unlinked])
    jam = rep.jam
    assert (jam.matched, jam.with_cause) == (3, 3)
    assert (jam.cause_linked, jam.cause_wrong, jam.cause_unlinked) == (1, 1, 1)
    assert jam.cause_link_rate == pytest.approx(1 / 3)
    d = rep.to_dict()["jam"]
    assert d["cause_linked"] == 1 and d["tail_n"] == 0 and d["tail_error_mean_m"] is None


def test_a_jam_without_true_cause_is_not_counted_for_links():
    truth = [_jam(30)]
    rep = evaluate([_jam(40)], truth)
    assert (rep.jam.matched, rep.jam.with_cause, rep.jam.cause_link_rate) == (1, 0, None)


def test_tail_error_at_detection():
    queue = {"t": [40.0, 41.0, 42.0], "tail_x": [100.0, 90.0, 80.0], "tail_y": [0.0, 0.0, 0.0]}
    truth = [_jam(30, queue=queue)]
    # detected at 41.2 s: the truth's tail then (nearest sample, 41 s) is at (90, 0); 3-4-5
    pred = [_jam(35, tail=(93.0, 4.0), det=41.2)]
    rep = evaluate(pred, truth)
    assert rep.jam.tail_errors_m == (5.0,)
    assert rep.to_dict()["jam"]["tail_error_median_m"] == 5.0
    # detected 5 s after the truth's last queue sample: no tail to compare
    late = evaluate([_jam(35, tail=(93.0, 4.0), det=47.0)], truth)
    assert late.jam.tail_errors_m == ()
