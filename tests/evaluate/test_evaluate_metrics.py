"""Event metrics: counts, P/R/F1, AP (all-point interpolated), delays, false alarms, pooling."""

from __future__ import annotations

from fractions import Fraction as F

import numpy as np
import orjson
import pytest
from event_factory import ev

from roadwatch.errors import InputError
from roadwatch.evaluate import (
    ALL_TYPES,
    MatchConfig,
    ScenarioCase,
    average_precision,
    evaluate,
    evaluate_many,
)


def approx(frac: F) -> pytest.approx:
    return pytest.approx(float(frac), abs=1e-12)


# --- average_precision against hand computation --------------------------------------------


@pytest.mark.parametrize(
    ("hits", "n_truth", "expected"),
    [
        # precisions 1, 1/2, 2/3, 2/4; recalls 1/3, 1/3, 2/3, 2/3
        # monotone precision at the hits: rank 1 -> 1, rank 3 -> 2/3
        # AP = 1/3 * 1 + 1/3 * 2/3 = 5/9
        ([1, 0, 1, 0], 3, F(5, 9)),
        # precisions 0, 1/2, 2/3; recalls 0, 1/2, 1; monotone at rank 2 = max(1/2, 2/3) = 2/3
        # AP = 1/2 * 2/3 + 1/2 * 2/3 = 2/3 (non-interpolated would be 1/4 + 1/3 = 7/12)
        ([0, 1, 1], 2, F(2, 3)),
        # half the truth found, perfectly ranked: AP = 1/4 + 1/4 = 1/2
        ([1, 1], 4, F(1, 2)),
        ([1, 1, 1], 3, F(1)),
        ([0, 0], 2, F(0)),
        ([], 2, F(0)),
        # precisions 1, 1/2, 1/3, 1/2, 3/5; hits at ranks 1, 4, 5 (recall steps of 1/3)
        # monotone: rank 1 -> 1, rank 4 -> max(1/2, 3/5) = 3/5, rank 5 -> 3/5
        # AP = 1/3 + 1/3 * 3/5 + 1/3 * 3/5 = 1/3 + 2/5 = 11/15
        ([1, 0, 0, 1, 1], 3, F(11, 15)),
    ],
)
def test_average_precision_by_hand(hits, n_truth, expected):
    assert average_precision(np.array(hits, dtype=bool), n_truth) == approx(expected)


def test_average_precision_without_truth_is_none():
    assert average_precision(np.array([True, False]), 0) is None
    assert average_precision(np.zeros(0, dtype=bool), 0) is None


# --- one recording ---------------------------------------------------------------------------


def test_hand_scored_recording_with_ties_duplicates_tracks_and_withdrawn():
    truth = [
        ev(10, 20, 0, 0, tracks=("a",)),  # T0
        ev(100, 110, 1000, 0, tracks=("b",)),  # T1
        ev(200, 210, 2000, 0, tracks=("c",)),  # T2
    ]
    pred = [
        ev(10, 20, 0, 0, confidence=0.9, detected_time=12.0),  # P0: duplicate of T0
        ev(10, 20, 0, 0, confidence=0.9, detected_time=11.0),  # P1: T0, wins the tie (earlier)
        ev(
            101, 112, 5000, 0, confidence=0.7, detected_time=104.0, tracks=("b",)
        ),  # P2: T1 by track
        ev(300, 310, 3000, 0, confidence=0.6, detected_time=301.0),  # P3: nothing there -> FP
        ev(202, 215, 2000, 5, detected_time=215.0),  # P4: no confidence (1.0), T2
        ev(10, 20, 0, 0, confidence=1.0, status="withdrawn"),  # ignored
    ]
    rep = evaluate(pred, truth, duration_s=1800.0)
    m = rep.row("accident")
    # ranking: P4 (1.0), P1 (0.9, t=11), P0 (0.9, t=12), P2 (0.7), P3 (0.6) -> hits T T F T F
    assert (m.tp, m.fp, m.fn, m.n_pred, m.n_truth) == (3, 2, 0, 5, 3)
    assert m.precision == approx(F(3, 5))
    assert m.recall == approx(F(1))
    assert m.f1 == approx(F(2 * 3, 2 * 3 + 2 + 0))  # 3/4
    # precisions 1, 1, 2/3, 3/4, 3/5; recall steps of 1/3 at ranks 1, 2, 4
    # AP = 1/3 * 1 + 1/3 * 1 + 1/3 * 3/4 = 11/12
    assert m.ap == approx(F(11, 12))
    # delays: P4 215 - 200 = 15, P1 11 - 10 = 1, P2 104 - 100 = 4
    assert m.mean_delay_s == approx(F(20, 3))
    assert m.max_delay_s == 15.0
    # 2 FP in 0.5 h
    assert m.false_alarms_per_hour == approx(F(4))
    assert rep.ignored["withdrawn_pred"] == 1
    assert rep.types == ("accident",)
    assert rep.overall.to_dict() | {"type": "accident"} == m.to_dict()


def test_delay_falls_back_to_prediction_start_time():
    truth = [ev(10, 20)]
    rep = evaluate([ev(13, 20)], truth)  # no detected_time: 13 - 10 = 3 s
    assert rep.overall.mean_delay_s == 3.0
    rep = evaluate([ev(8, 20, detected_time=9.0)], truth)  # signed: reported 1 s early
    assert rep.overall.max_delay_s == -1.0


def test_wrong_type_is_a_false_positive_and_a_miss():
    rep = evaluate([ev(10, 20, type="breakdown", confidence=0.5)], [ev(10, 20)], duration_s=3600)
    acc, brk = rep.row("accident"), rep.row("breakdown")
    assert (acc.tp, acc.fp, acc.fn) == (0, 0, 1)
    assert acc.precision is None and acc.recall == 0.0 and acc.f1 == 0.0 and acc.ap == 0.0
    assert (brk.tp, brk.fp, brk.fn) == (0, 1, 0)
    assert brk.precision == 0.0 and brk.recall is None and brk.f1 == 0.0 and brk.ap is None
    assert brk.false_alarms_per_hour == 1.0
    allr = rep.overall
    assert (allr.tp, allr.fp, allr.fn) == (0, 1, 1)
    assert allr.ap == 0.0


def test_absent_types_make_every_prediction_a_false_alarm():
    truth = [ev(10, 20, type="standing_vehicle")]
    pred = [
        ev(10, 20, type="standing_vehicle", confidence=0.8),  # TP
        ev(10, 20, type="breakdown", confidence=0.9),  # absent type -> FP
        ev(50, 60, type="breakdown", confidence=0.3),  # absent type -> FP
    ]
    rep = evaluate(pred, truth, duration_s=7200.0, absent_types=["breakdown", "accident"])
    brk = rep.row("breakdown")
    assert brk.absent and (brk.tp, brk.fp, brk.fn) == (0, 2, 0)
    assert brk.false_alarms_per_hour == 1.0  # 2 FP / 2 h
    acc = rep.row("accident")  # declared absent, not predicted: a clean row
    assert acc.absent and (acc.tp, acc.fp, acc.fn) == (0, 0, 0)
    assert acc.false_alarms_per_hour == 0.0 and acc.precision is None and acc.f1 is None
    assert not rep.row("standing_vehicle").absent
    assert rep.types == ("accident", "standing_vehicle", "breakdown")  # contract order
    assert rep.absent_types == ("accident", "breakdown")
    # all: ranked breakdown 0.9 F, standing 0.8 T, breakdown 0.3 F; 1 truth -> AP = 1 * 1/2
    assert rep.overall.ap == approx(F(1, 2))
    assert rep.overall.false_alarms_per_hour == 1.0


def test_truth_of_a_declared_absent_type_is_an_input_error():
    with pytest.raises(InputError, match=r"absent_types.*'accident'.*1 such event"):
        evaluate([], [ev(0, 1)], absent_types=["accident"])


def test_empty_pred_and_truth():
    rep = evaluate([], [], duration_s=600.0)
    assert rep.per_type == ()
    o = rep.overall
    assert (o.tp, o.fp, o.fn, o.precision, o.recall, o.f1, o.ap) == (
        0,
        0,
        0,
        None,
        None,
        None,
        None,
    )
    assert o.false_alarms_per_hour == 0.0 and o.mean_delay_s is None
    assert evaluate([], []).overall.false_alarms_per_hour is None  # duration unknown


def test_empty_pred_with_truth_and_vice_versa():
    miss = evaluate([], [ev(0, 1), ev(5, 6)]).overall
    assert (miss.fn, miss.precision, miss.recall, miss.f1, miss.ap) == (2, None, 0.0, 0.0, 0.0)
    noise = evaluate([ev(0, 1), ev(5, 6)], [], duration_s=1800).overall
    assert (noise.fp, noise.precision, noise.recall, noise.f1, noise.ap) == (
        2,
        0.0,
        None,
        0.0,
        None,
    )
    assert noise.false_alarms_per_hour == 4.0


def test_types_restrict_scoring():
    pred = [
        ev(10, 20),
        ev(10, 20, type="speeding"),
        ev(10, 20, type="speeding", status="withdrawn"),
    ]
    truth = [ev(10, 20), ev(30, 40, type="wrong_way")]
    rep = evaluate(pred, truth, types={"accident"})
    assert rep.types == ("accident",)
    assert (rep.overall.tp, rep.overall.fp, rep.overall.fn) == (1, 0, 0)
    assert rep.ignored == {
        "withdrawn_pred": 1,
        "withdrawn_truth": 0,
        "other_type_pred": 1,
        "other_type_truth": 1,
        "dont_care_pred": 0,
        "dont_care_truth": 0,
    }


def test_slack_and_radius_come_from_the_config():
    pred, truth = [ev(27, 30, 40, 0, tracks=("p",))], [ev(10, 20, tracks=("q",))]
    assert evaluate(pred, truth).overall.tp == 0  # gap 7 s, 40 m
    assert evaluate(pred, truth, config=MatchConfig(slack_s=7, radius_m=40)).overall.tp == 1


def test_negative_duration_is_rejected():
    with pytest.raises(InputError, match="duration_s"):
        evaluate([], [], duration_s=-1.0)


def test_report_to_dict_is_json_with_the_documented_schema():
    rep = evaluate([ev(10, 20, confidence=0.5)], [ev(10, 20)], duration_s=3600)
    d = orjson.loads(orjson.dumps(rep.to_dict()))
    assert set(d) == {
        "duration_s",
        "hours",
        "n_scenarios",
        "match",
        "absent_types",
        "ignored",
        "jam",
        "types",
        "all",
    }
    assert d["hours"] == 1.0 and d["n_scenarios"] == 1
    assert d["match"] == {"slack_s": 5.0, "radius_m": 30.0, "per_type": {}}
    row_keys = {
        "type", "tp", "fp", "fn", "n_pred", "n_truth", "precision", "recall", "f1", "ap",
        "mean_delay_s", "max_delay_s", "false_alarms_per_hour", "absent",
        "dont_care_pred", "dont_care_truth",
    }  # fmt: skip
    assert set(d["all"]) == row_keys and d["all"]["type"] == ALL_TYPES
    assert [set(r) for r in d["types"]] == [row_keys]
    assert d["types"][0]["f1"] == 1.0 and d["types"][0]["ap"] == 1.0


# --- many scenarios ----------------------------------------------------------------------------


def test_pooled_over_scenarios():
    a = ScenarioCase(
        pred=[ev(10, 20, confidence=0.9), ev(300, 310, confidence=0.3)],  # TP, FP
        truth=[ev(10, 20)],
        duration_s=1800.0,
    )
    b = (  # a plain tuple works too
        [
            ev(10, 20, confidence=0.5),  # TP
            ev(10, 20, type="breakdown", confidence=0.8),  # absent here -> FP
        ],
        [ev(10, 20), ev(500, 510)],  # second one missed
        1800.0,
        ("breakdown",),
    )
    rep = evaluate_many([a, b])
    assert rep.n_scenarios == 2 and rep.duration_s == 3600.0
    acc = rep.row("accident")
    # ranked over both: 0.9 T, 0.5 T, 0.3 F; 3 truths -> AP = 1/3 + 1/3 = 2/3
    assert (acc.tp, acc.fp, acc.fn) == (2, 1, 1)
    assert acc.ap == approx(F(2, 3))
    assert acc.precision == approx(F(2, 3)) and acc.recall == approx(F(2, 3))
    assert acc.false_alarms_per_hour == 1.0
    brk = rep.row("breakdown")
    assert (brk.fp, brk.false_alarms_per_hour) == (1, 1.0)
    assert not brk.absent  # absent in one scenario of two
    assert rep.absent_types == ()
    # all: 0.9 T, 0.8 F, 0.5 T, 0.3 F; 3 truths -> AP = 1/3 * 1 + 1/3 * 2/3 = 5/9
    assert rep.overall.ap == approx(F(5, 9))
    assert (rep.overall.tp, rep.overall.fp, rep.overall.fn) == (2, 2, 1)
    assert rep.overall.false_alarms_per_hour == 2.0


def test_pooled_ties_across_scenarios_follow_scenario_order():
    fp_first = ScenarioCase([ev(50, 60, confidence=0.5, detected_time=55.0)], [])
    tp_second = ScenarioCase([ev(10, 20, confidence=0.5, detected_time=55.0)], [ev(10, 20)])
    # same confidence and detected time: scenario order decides -> F then T -> AP = 1/2
    assert evaluate_many([fp_first, tp_second]).overall.ap == approx(F(1, 2))
    assert evaluate_many([tp_second, fp_first]).overall.ap == approx(F(1))


def test_pooled_duration_unknown_if_any_is_unknown():
    rep = evaluate_many([([ev(0, 1)], [], 100.0, ()), ([], [], None, ())])
    assert rep.duration_s is None and rep.overall.false_alarms_per_hour is None


def test_matching_does_not_cross_scenarios():
    # the prediction of scenario 1 would match the truth of scenario 0 if pooled before matching
    rep = evaluate_many([([], [ev(10, 20)], 60.0, ()), ([ev(10, 20)], [], 60.0, ())])
    assert (rep.overall.tp, rep.overall.fp, rep.overall.fn) == (0, 1, 1)


def test_case_from_scenario_meta():
    from roadwatch.scenario import ScenarioMeta

    meta = ScenarioMeta(kind="normal", duration_s=1800.0, absent_types=("accident",))
    case = ScenarioCase.from_meta([ev(10, 20, confidence=0.5)], [], meta)
    assert (case.duration_s, case.absent_types) == (1800.0, ("accident",))
    acc = evaluate_many([case]).row("accident")
    assert acc.absent and acc.fp == 1 and acc.false_alarms_per_hour == 2.0
