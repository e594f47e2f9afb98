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
"""

from __future__ import annotations

from collections.abc import Collection, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from roadwatch.errors import InputError
from roadwatch.evaluate.matching import DEFAULT_CONFIDENCE, MatchConfig, match_events
from roadwatch.events import EVENT_TYPES, Event
from roadwatch.scenario import ScenarioMeta

#: Name of the micro-averaged row over all types.
ALL_TYPES = "all"
SECONDS_PER_HOUR = 3600.0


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
        }


@dataclass(frozen=True)
class EvaluationReport:
    """Metrics per type (ordered as ``EVENT_TYPES``, other types after, by name) and overall.

    ``duration_s``: total recording time scored (``None`` if any scenario's was unknown);
    ``ignored``: events not scored — ``withdrawn_pred``, ``withdrawn_truth``, and
    ``other_type_pred`` / ``other_type_truth`` (outside the ``types`` asked for).
    """

    per_type: tuple[TypeMetrics, ...]
    overall: TypeMetrics
    duration_s: float | None
    n_scenarios: int
    config: MatchConfig
    absent_types: tuple[str, ...] = ()
    ignored: dict[str, int] = field(default_factory=dict, compare=False, hash=False)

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
        ("withdrawn_pred", "withdrawn_truth", "other_type_pred", "other_type_truth"), 0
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
    names = set(cols["type"]) | set(cols["truth_type"]) | set(absent_count)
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
    pool.type.append(p_type[p_live])
    pool.conf.append(conf)
    pool.time.append(report_time)
    pool.scenario.append(np.full(n, k, dtype=np.int64))
    pool.index.append(np.flatnonzero(p_live))
    pool.hit.append(hit)
    pool.delay.append(delay)
    pool.truth_type.append(t_type[t_live])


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
    )
