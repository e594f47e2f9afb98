"""Event-level metrics per event type: counts, precision/recall/F1, AP, delays, false alarms/h.

Definitions (``TP``: matched predictions, ``FP``: unmatched predictions, ``FN``: unmatched true
events; matching in :mod:`roadwatch.evaluate.matching`; ``withdrawn`` events are ignored):

- ``precision = TP / (TP + FP)`` (``None`` without predictions),
  ``recall = TP / (TP + FN)`` (``None`` without true events),
  ``f1 = 2 TP / (2 TP + FP + FN)`` (equal to ``2PR / (P + R)``; 0 when there are true events
  and no predictions or vice versa; ``None`` when there is neither).
- ``ap``: all-point interpolated average precision (PASCAL VOC 2010+ style, not COCO's 101-point
  sampling): rank the predictions by confidence (descending; missing confidence = 1.0; ties by
  earlier ``detected_time``, then input order — the same order the matching uses), compute
  precision ``p_k`` and recall ``r_k`` after each rank ``k``, make precision monotone
  ``p̂_k = max_{k' >= k} p_k'``, and sum ``AP = Σ_k (r_k - r_{k-1}) p̂_k`` with ``r_0 = 0``.
  Unreached recall contributes nothing, so predictions that find only part of the truth score at
  most that fraction. ``None`` without true events; 0 with true events and no predictions.
- ``mean_delay_s`` / ``max_delay_s``: over matched pairs, ``pred.detected_time - truth.start_time``
  in s (the prediction's ``start_time`` where it has no ``detected_time``); signed (a negative delay
  is a report before the annotated start); ``None`` without matches.
- ``false_alarms_per_hour = FP / hours`` of recording (the caller gives the duration);
  ``None`` when the duration is unknown or zero.

Types declared *absent* for a scenario (its ``meta.json`` ``absent_types``) have no true events
there: every prediction of such a type is a false positive and a false alarm. A truth that does
contain events of a type it declares absent is an ``InputError``.

The ``all`` row is the micro average: counts summed over types, AP over all predictions of all
types ranked together, delays over all matched pairs.

**Don't-care truth** (``details.dont_care``, see :mod:`roadwatch.evaluate.matching`): a
prediction that falls on one is dropped from the scoring (not in ``n_pred``, TP, FP, AP, delays,
false alarms) and a don't-care truth is not in ``n_truth`` and never a FN. Both are counted, per
type (``dont_care_pred``, ``dont_care_truth``) and in the report's ``ignored``.

**Queues and their causes** (``jam``, :class:`JamScores`): a true ``traffic_jam`` behind an
incident names its cause in ``details.cause_event`` (``type``, ``start_time``, ``track_ids`` of
the true accident or breakdown); a predicted jam names the predicted event it waits for the same
way. A matched predicted jam is *cause-linked* when its cause is the prediction matched to the
true jam's cause. Where the true jam carries its queue over time (``details.queue``: per
second ``t``, ``tail_x``, ``tail_y``) and the prediction the tail at detection
(``details.tail_x``, ``tail_y``), the tail error is their distance (m) at the prediction's
``detected_time`` (the nearest sample of the truth's queue).
"""

from __future__ import annotations

from collections.abc import Collection, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from roadwatch.errors import InputError
from roadwatch.evaluate.matching import DEFAULT_CONFIDENCE, MatchConfig, MatchResult, match_events
from roadwatch.events import EVENT_TYPES, Event
from roadwatch.scenario import ScenarioMeta

#: Name of the micro-averaged row over all types.
ALL_TYPES = "all"
SECONDS_PER_HOUR = 3600.0
#: The queue's event type, and the event types a queue may wait for.
JAM = "traffic_jam"
#: s: the truth's queue sample nearest the detection must be at most this far from it.
TAIL_SAMPLE_MAX_S = 2.0


def average_precision(is_tp_ranked: np.ndarray, n_truth: int) -> float | None:
    """All-point interpolated AP of a ranked list of hits (see the module docstring).

    ``is_tp_ranked``: bool per prediction, best-ranked first; ``n_truth``: number of true objects
    (hits can be at most that many). ``None`` when ``n_truth`` is 0.
    """
    hits = np.asarray(is_tp_ranked, dtype=bool)
    if n_truth <= 0:
        return None
    if hits.size == 0:
        return 0.0
    tp = np.cumsum(hits)
    precision = tp / np.arange(1, hits.size + 1)
    recall = tp / float(n_truth)
    monotone = np.maximum.accumulate(precision[::-1])[::-1]
    gained = np.diff(recall, prepend=0.0)
    return float(np.sum(gained * monotone))


@dataclass(frozen=True)
class TypeMetrics:
    """Metrics of one event type (or ``type == "all"``); see the module docstring.

    ``absent``: the type was declared absent in every scenario scored (no TP possible).
    """

    type: str
    tp: int
    fp: int
    fn: int
    n_pred: int
    n_truth: int
    precision: float | None
    recall: float | None
    f1: float | None
    ap: float | None
    mean_delay_s: float | None
    max_delay_s: float | None
    false_alarms_per_hour: float | None
    absent: bool = False
    dont_care_pred: int = 0
    dont_care_truth: int = 0

    def to_dict(self) -> dict[str, Any]:
        return {
            "type": self.type,
            "tp": self.tp,
            "fp": self.fp,
            "fn": self.fn,
            "n_pred": self.n_pred,
            "n_truth": self.n_truth,
            "precision": self.precision,
            "recall": self.recall,
            "f1": self.f1,
            "ap": self.ap,
            "mean_delay_s": self.mean_delay_s,
            "max_delay_s": self.max_delay_s,
            "false_alarms_per_hour": self.false_alarms_per_hour,
            "absent": self.absent,
            "dont_care_pred": self.dont_care_pred,
            "dont_care_truth": self.dont_care_truth,
        }


@dataclass(frozen=True)
class JamScores:
    """How the matched predicted jams name their cause and place their tail (module docstring).

    ``matched``: predicted jams matched to a true jam; ``with_cause``: of those, the ones whose
    true jam has a cause; ``cause_linked``: of those, linked to the prediction matched to that
    cause; ``cause_wrong``: linked to another event; ``cause_unlinked``: naming no (known)
    prediction. ``tail_errors_m``: the tail errors (m) where both sides give a tail.
    """

    matched: int = 0
    with_cause: int = 0
    cause_linked: int = 0
    cause_wrong: int = 0
    cause_unlinked: int = 0
    tail_errors_m: tuple[float, ...] = ()

    @property
    def cause_link_rate(self) -> float | None:
        """``cause_linked / with_cause`` (``None`` without such jams)."""
        return self.cause_linked / self.with_cause if self.with_cause else None

    def __add__(self, other: JamScores) -> JamScores:
        return JamScores(
            self.matched + other.matched,
            self.with_cause + other.with_cause,
            self.cause_linked + other.cause_linked,
            self.cause_wrong + other.cause_wrong,
            self.cause_unlinked + other.cause_unlinked,
            self.tail_errors_m + other.tail_errors_m,
        )

    def to_dict(self) -> dict[str, Any]:
        tail = np.asarray(self.tail_errors_m, dtype=np.float64)
        return {
            "matched": self.matched,
            "with_cause": self.with_cause,
            "cause_linked": self.cause_linked,
            "cause_wrong": self.cause_wrong,
            "cause_unlinked": self.cause_unlinked,
            "cause_link_rate": self.cause_link_rate,
            "tail_n": int(tail.size),
            "tail_error_mean_m": float(tail.mean()) if tail.size else None,
            "tail_error_median_m": float(np.median(tail)) if tail.size else None,
            "tail_error_max_m": float(tail.max()) if tail.size else None,
        }


@dataclass(frozen=True)
class EvaluationReport:
    """Metrics per type (ordered as ``EVENT_TYPES``, other types after, by name) and overall.

    ``duration_s``: total recording time scored (``None`` if any scenario's was unknown);
    ``ignored``: events not scored — ``withdrawn_pred``, ``withdrawn_truth``,
    ``other_type_pred`` / ``other_type_truth`` (outside the ``types`` asked for), and
    ``dont_care_pred`` / ``dont_care_truth`` (predictions on don't-care truths, those truths);
    ``jam``: the queues' cause links and tail errors (:class:`JamScores`).
    """

    per_type: tuple[TypeMetrics, ...]
    overall: TypeMetrics
    duration_s: float | None
    n_scenarios: int
    config: MatchConfig
    absent_types: tuple[str, ...] = ()
    ignored: dict[str, int] = field(default_factory=dict, compare=False, hash=False)
    jam: JamScores = field(default_factory=JamScores, compare=False, hash=False)

    def row(self, event_type: str) -> TypeMetrics:
        """The row of ``event_type`` (or ``"all"``); ``KeyError`` if it was not scored."""
        if event_type == ALL_TYPES:
            return self.overall
        for m in self.per_type:
            if m.type == event_type:
                return m
        raise KeyError(event_type)

    @property
    def types(self) -> tuple[str, ...]:
        return tuple(m.type for m in self.per_type)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (schema in ``docs/evaluation.md``)."""
        return {
            "duration_s": self.duration_s,
            "hours": None if self.duration_s is None else self.duration_s / SECONDS_PER_HOUR,
            "n_scenarios": self.n_scenarios,
            "match": self.config.to_dict(),
            "absent_types": list(self.absent_types),
            "ignored": dict(self.ignored),
            "jam": self.jam.to_dict(),
            "types": [m.to_dict() for m in self.per_type],
            "all": self.overall.to_dict(),
        }


@dataclass(frozen=True)
class ScenarioCase:
    """One scenario to score: predicted and true events, its duration in s (``None``: unknown)
    and the event types known to be absent from it."""

    pred: Sequence[Event]
    truth: Sequence[Event]
    duration_s: float | None = None
    absent_types: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "absent_types", tuple(self.absent_types))
        d = self.duration_s
        if d is not None and (isinstance(d, bool) or not np.isfinite(d) or d < 0):
            raise InputError(f"expected a finite duration >= 0 s, got {d!r}", field="duration_s")

    @classmethod
    def from_meta(
        cls, pred: Sequence[Event], truth: Sequence[Event], meta: ScenarioMeta
    ) -> ScenarioCase:
        """A case whose duration and absent types come from the scenario's metadata."""
        return cls(pred, truth, meta.duration_s, tuple(meta.absent_types))


def evaluate(
    pred: Sequence[Event],
    truth: Sequence[Event],
    *,
    duration_s: float | None = None,
    absent_types: Iterable[str] = (),
    config: MatchConfig | None = None,
    types: Collection[str] | None = None,
) -> EvaluationReport:
    """Score one recording's predictions against its truth.

    ``duration_s``: recording length in s for the false-alarm rate; ``absent_types``: types known
    not to occur; ``types``: score only these types (default: every type seen or declared absent).
    """
    case = ScenarioCase(pred, truth, duration_s, tuple(absent_types))
    return evaluate_many([case], config=config, types=types)


@dataclass
class _Pool:
    """Scored predictions and truth counts gathered over scenarios (columnar)."""

    type: list[np.ndarray] = field(default_factory=list)
    conf: list[np.ndarray] = field(default_factory=list)
    time: list[np.ndarray] = field(default_factory=list)
    scenario: list[np.ndarray] = field(default_factory=list)
    index: list[np.ndarray] = field(default_factory=list)
    hit: list[np.ndarray] = field(default_factory=list)
    delay: list[np.ndarray] = field(default_factory=list)
    truth_type: list[np.ndarray] = field(default_factory=list)
    dc_pred_type: list[np.ndarray] = field(default_factory=list)
    dc_truth_type: list[np.ndarray] = field(default_factory=list)
    jam: JamScores = field(default_factory=JamScores)

    def arrays(self) -> dict[str, np.ndarray]:
        def cat(parts: list[np.ndarray], dtype: Any) -> np.ndarray:
            return np.concatenate(parts) if parts else np.zeros(0, dtype=dtype)

        return {
            "type": cat(self.type, object),
            "conf": cat(self.conf, np.float64),
            "time": cat(self.time, np.float64),
            "scenario": cat(self.scenario, np.int64),
            "index": cat(self.index, np.int64),
            "hit": cat(self.hit, bool),
            "delay": cat(self.delay, np.float64),
            "truth_type": cat(self.truth_type, object),
            "dc_pred_type": cat(self.dc_pred_type, object),
            "dc_truth_type": cat(self.dc_truth_type, object),
        }


def evaluate_many(
    cases: Iterable[ScenarioCase | tuple],
    *,
    config: MatchConfig | None = None,
    types: Collection[str] | None = None,
) -> EvaluationReport:
    """Pool many scenarios: matching per scenario, then TP/FP/FN summed, AP over all predictions
    of all scenarios ranked together (ties: earlier detected time, then scenario order, then input
    order), delays over all matches, false alarms over the total duration.

    ``cases``: :class:`ScenarioCase` or tuples ``(pred, truth, duration_s, absent_types)``.
    """
    config = config or MatchConfig()
    scope = None if types is None else set(types)
    pool = _Pool()
    ignored = dict.fromkeys(
        (
            "withdrawn_pred",
            "withdrawn_truth",
            "other_type_pred",
            "other_type_truth",
            "dont_care_pred",
            "dont_care_truth",
        ),
        0,
    )
    absent_count: dict[str, int] = {}
    total_s: float | None = 0.0
    n_cases = 0
    for k, raw in enumerate(cases):
        case = raw if isinstance(raw, ScenarioCase) else ScenarioCase(*raw)
        n_cases += 1
        total_s = None if total_s is None or case.duration_s is None else total_s + case.duration_s
        absent = {a for a in case.absent_types if scope is None or a in scope}
        for a in absent:
            absent_count[a] = absent_count.get(a, 0) + 1
        _score_case(k, case, absent, scope, config, pool, ignored)
    cols = pool.arrays()
    all_absent = {a for a, n in absent_count.items() if n == n_cases}
    names = (
        set(cols["type"])
        | set(cols["truth_type"])
        | set(cols["dc_pred_type"])
        | set(cols["dc_truth_type"])
        | set(absent_count)
    )
    ordered = sorted(
        names, key=lambda t: (EVENT_TYPES.index(t) if t in EVENT_TYPES else len(EVENT_TYPES), t)
    )
    hours = None if not total_s else total_s / SECONDS_PER_HOUR
    rows = tuple(
        _row(
            name, cols, cols["type"] == name, cols["truth_type"] == name, hours, name in all_absent
        )
        for name in ordered
    )
    overall = _row(
        ALL_TYPES,
        cols,
        np.ones(len(cols["type"]), dtype=bool),
        np.ones(len(cols["truth_type"]), dtype=bool),
        hours,
        False,
    )
    return EvaluationReport(
        per_type=rows,
        overall=overall,
        duration_s=total_s,
        n_scenarios=n_cases,
        config=config,
        absent_types=tuple(sorted(all_absent)),
        ignored=ignored,
        jam=pool.jam,
    )


def _score_case(
    k: int,
    case: ScenarioCase,
    absent: set[str],
    scope: set[str] | None,
    config: MatchConfig,
    pool: _Pool,
    ignored: dict[str, int],
) -> None:
    """Match one scenario and append its scored predictions and truth types to ``pool``."""
    pred, truth = list(case.pred), list(case.truth)
    p_type = np.array([e.type for e in pred], dtype=object)
    t_type = np.array([e.type for e in truth], dtype=object)
    p_live = np.fromiter((e.counts for e in pred), dtype=bool, count=len(pred))
    t_live = np.fromiter((e.counts for e in truth), dtype=bool, count=len(truth))
    ignored["withdrawn_pred"] += int(np.count_nonzero(~p_live))
    ignored["withdrawn_truth"] += int(np.count_nonzero(~t_live))
    if scope is not None:
        p_in = np.array([t in scope for t in p_type], dtype=bool)
        t_in = np.array([t in scope for t in t_type], dtype=bool)
        ignored["other_type_pred"] += int(np.count_nonzero(p_live & ~p_in))
        ignored["other_type_truth"] += int(np.count_nonzero(t_live & ~t_in))
        p_live &= p_in
        t_live &= t_in
    for name in sorted(absent):
        n_bad = int(np.count_nonzero(t_live & (t_type == name)))
        if n_bad:
            raise InputError(
                f"type {name!r} is declared absent but the truth has {n_bad} such event(s)",
                source=f"<scenario {k}>",
                field="absent_types",
            )
    live_pred = [e for e, live in zip(pred, p_live, strict=True) if live]
    live_truth = [e for e, live in zip(truth, t_live, strict=True) if live]
    result = match_events(live_pred, live_truth, config)
    n = len(live_pred)
    conf = np.fromiter(
        (DEFAULT_CONFIDENCE if e.confidence is None else e.confidence for e in live_pred),
        dtype=np.float64,
        count=n,
    )
    report_time = np.fromiter(
        (e.start_time if e.detected_time is None else e.detected_time for e in live_pred),
        dtype=np.float64,
        count=n,
    )
    truth_start = np.fromiter((e.start_time for e in live_truth), dtype=np.float64)
    hit = result.pred_match >= 0
    delay = np.full(n, np.nan)
    delay[hit] = report_time[hit] - truth_start[result.pred_match[hit]]
    keep = ~result.pred_dont_care
    t_dc = result.truth_dont_care
    ignored["dont_care_pred"] += int(np.count_nonzero(~keep))
    ignored["dont_care_truth"] += int(np.count_nonzero(t_dc))
    pool.type.append(p_type[p_live][keep])
    pool.conf.append(conf[keep])
    pool.time.append(report_time[keep])
    pool.scenario.append(np.full(int(np.count_nonzero(keep)), k, dtype=np.int64))
    pool.index.append(np.flatnonzero(p_live)[keep])
    pool.hit.append(hit[keep])
    pool.delay.append(delay[keep])
    pool.truth_type.append(t_type[t_live][~t_dc])
    pool.dc_pred_type.append(p_type[p_live][~keep])
    pool.dc_truth_type.append(t_type[t_live][t_dc])
    pool.jam = pool.jam + jam_scores(live_pred, live_truth, result)


def _find_event(events: Sequence[Event], key: Any) -> int:
    """Index of the event a ``cause_event`` reference names (``type``, ``start_time``, and
    ``track_ids`` where given), or -1."""
    if not isinstance(key, dict) or "type" not in key or "start_time" not in key:
        return -1
    want_ids = key.get("track_ids")
    fallback = -1
    for i, e in enumerate(events):
        if e.type != key["type"] or not np.isclose(e.start_time, float(key["start_time"])):
            continue
        if want_ids is None or list(e.track_ids) == [str(t) for t in want_ids]:
            return i
        fallback = i if fallback < 0 else fallback
    return fallback


def _tail_error(pred: Event, truth: Event) -> float | None:
    """Distance (m) of the predicted tail at detection from the true tail then (or ``None``)."""
    queue = truth.details.get("queue")
    px, py = pred.details.get("tail_x"), pred.details.get("tail_y")
    if not isinstance(queue, dict) or px is None or py is None or not queue.get("t"):
        return None
    when = pred.start_time if pred.detected_time is None else pred.detected_time
    t = np.asarray(queue["t"], dtype=np.float64)
    j = int(np.argmin(np.abs(t - when)))
    if abs(t[j] - when) > TAIL_SAMPLE_MAX_S:
        return None
    return float(np.hypot(float(px) - queue["tail_x"][j], float(py) - queue["tail_y"][j]))


def jam_scores(pred: Sequence[Event], truth: Sequence[Event], result: MatchResult) -> JamScores:
    """Cause links and tail errors of one scenario's matched predicted jams (module docstring)."""
    matched = with_cause = linked = wrong = unlinked = 0
    tails: list[float] = []
    for i, j in result.pairs:
        p, t = pred[i], truth[j]
        if p.type != JAM:
            continue
        matched += 1
        err = _tail_error(p, t)
        if err is not None:
            tails.append(err)
        c = _find_event(truth, t.details.get("cause_event"))
        if c < 0:
            continue
        with_cause += 1
        k = _find_event(pred, p.details.get("cause_event"))
        if k < 0:
            unlinked += 1
        elif int(result.pred_match[k]) == c:
            linked += 1
        else:
            wrong += 1
    return JamScores(matched, with_cause, linked, wrong, unlinked, tuple(tails))


def _row(
    name: str,
    cols: dict[str, np.ndarray],
    pmask: np.ndarray,
    tmask: np.ndarray,
    hours: float | None,
    absent: bool,
) -> TypeMetrics:
    hit = cols["hit"][pmask]
    n_pred = int(hit.size)
    n_truth = int(np.count_nonzero(tmask))
    tp = int(np.count_nonzero(hit))
    fp, fn = n_pred - tp, n_truth - tp
    order = np.lexsort(
        (cols["index"][pmask], cols["scenario"][pmask], cols["time"][pmask], -cols["conf"][pmask])
    )
    delays = cols["delay"][pmask][hit]
    denom = 2 * tp + fp + fn
    dc_p, dc_t = cols["dc_pred_type"], cols["dc_truth_type"]
    every = name == ALL_TYPES
    return TypeMetrics(
        type=name,
        tp=tp,
        fp=fp,
        fn=fn,
        n_pred=n_pred,
        n_truth=n_truth,
        precision=tp / n_pred if n_pred else None,
        recall=tp / n_truth if n_truth else None,
        f1=2 * tp / denom if denom else None,
        ap=average_precision(hit[order], n_truth),
        mean_delay_s=float(delays.mean()) if delays.size else None,
        max_delay_s=float(delays.max()) if delays.size else None,
        false_alarms_per_hour=None if hours is None else fp / hours,
        absent=absent,
        dont_care_pred=int(dc_p.size if every else np.count_nonzero(dc_p == name)),
        dont_care_truth=int(dc_t.size if every else np.count_nonzero(dc_t == name)),
    )
