"""Event-level matching of predicted events to true events (one-to-one, greedy by confidence).

A prediction *can* match a true event when all of these hold:

1. same ``type``;
2. their time intervals overlap once widened by the slack: ``pred.start_time <= truth.end_time +
   slack_s`` and ``pred.end_time >= truth.start_time - slack_s``;
3. they are near: the distance between their ``(x, y)`` is at most ``radius_m``, **or** they share
   at least one track id (so a detector whose position estimate is off still matches when it names
   the right vehicle).

Predictions are taken in ranking order — highest ``confidence`` first (missing confidence counts
as :data:`DEFAULT_CONFIDENCE`), ties broken by earlier ``detected_time`` (missing: the
prediction's ``start_time``), then by input order — and each takes the *best* still-unmatched true
event it can match: largest temporal overlap ``min(end) - max(start)`` in s (negative when they
only meet within the slack: a smaller gap is better), then one sharing a track id, then the
nearest, then the earliest in input order. Each true event is matched at most once, so a second
prediction of an already matched event is a false positive.

``withdrawn`` events (predicted or true) are ignored: they neither match nor count.

**Don't-care truth** (``details["dont_care"]`` true, :func:`is_dont_care`): a true event that may
be reported or not — a vehicle standing in a queue is a ``standing_vehicle`` a detector may name,
but its stop is explained by what is ahead, so no detector has to. Matching takes two passes per
type: first every prediction against the other (cared-for) true events, one-to-one as above; then
the predictions left unmatched against the don't-care truths, by the same rules but not
one-to-one (several predictions may fall on one don't-care truth, as a stop split by an ID switch
does). A prediction matched to a don't-care truth is neither a true nor a false positive; a
don't-care truth is never a false negative.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from roadwatch.events import Event

#: Default time slack in s: intervals may miss each other by this much and still match.
DEFAULT_SLACK_S = 5.0
#: Default match radius in m between event locations.
DEFAULT_RADIUS_M = 30.0
#: Confidence given to a prediction without one when ranking (it ranks as a sure claim).
DEFAULT_CONFIDENCE = 1.0
#: Extra s around the candidate time window (guards against rounding; exact test follows).
_WINDOW_MARGIN_S = 1.0


@dataclass(frozen=True)
class Tolerance:
    """Matching tolerances of one event type: ``slack_s`` in s, ``radius_m`` in m (both >= 0)."""

    slack_s: float = DEFAULT_SLACK_S
    radius_m: float = DEFAULT_RADIUS_M

    def __post_init__(self) -> None:
        for name in ("slack_s", "radius_m"):
            value = getattr(self, name)
            if isinstance(value, bool) or not math.isfinite(value) or value < 0:
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
            object.__setattr__(self, name, float(value))


@dataclass(frozen=True)
class MatchConfig:
    """Matching tolerances: ``slack_s`` (s) and ``radius_m`` (m) for every type, and
    ``per_type`` overrides (type name -> :class:`Tolerance`), e.g. a wider radius for
    ``traffic_jam`` whose location is only roughly defined.
    """

    slack_s: float = DEFAULT_SLACK_S
    radius_m: float = DEFAULT_RADIUS_M
    per_type: Mapping[str, Tolerance] = field(default_factory=dict, hash=False)

    def __post_init__(self) -> None:
        base = Tolerance(self.slack_s, self.radius_m)
        object.__setattr__(self, "slack_s", base.slack_s)
        object.__setattr__(self, "radius_m", base.radius_m)
        overrides = dict(self.per_type)
        for name, tol in overrides.items():
            if not isinstance(tol, Tolerance):
                raise TypeError(f"per_type[{name!r}] must be a Tolerance, got {tol!r}")
        object.__setattr__(self, "per_type", overrides)

    def tolerance(self, event_type: str) -> Tolerance:
        """The tolerances used for ``event_type``."""
        return self.per_type.get(event_type) or Tolerance(self.slack_s, self.radius_m)

    def to_dict(self) -> dict[str, object]:
        return {
            "slack_s": self.slack_s,
            "radius_m": self.radius_m,
            "per_type": {
                k: {"slack_s": v.slack_s, "radius_m": v.radius_m}
                for k, v in sorted(self.per_type.items())
            },
        }


@dataclass(frozen=True)
class MatchResult:
    """Outcome of matching ``pred`` to ``truth`` (indices refer to the input lists).

    ``pred_match[i]``: index of the true event prediction ``i`` matched, or -1;
    ``truth_match[j]``: index of the prediction that matched true event ``j``, or -1;
    ``pred_counted`` / ``truth_counted``: False for ignored (withdrawn) events;
    ``truth_dont_care``: True for don't-care truths (a prediction matched to one is
    ``pred_dont_care``: neither TP nor FP; ``truth_match`` of a don't-care truth is the first
    prediction that fell on it). ``pred_match >= 0`` is a hit on a cared-for truth only.
    """

    pred_match: np.ndarray
    truth_match: np.ndarray
    pred_counted: np.ndarray
    truth_counted: np.ndarray
    pred_dont_care: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    truth_dont_care: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    #: For each prediction on a don't-care truth: that truth's index (else -1).
    pred_dont_care_match: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    def __post_init__(self) -> None:
        n_p, n_t = len(self.pred_match), len(self.truth_match)
        if len(self.pred_dont_care) != n_p:
            object.__setattr__(self, "pred_dont_care", np.zeros(n_p, dtype=bool))
            object.__setattr__(self, "pred_dont_care_match", np.full(n_p, -1, dtype=np.int64))
        if len(self.truth_dont_care) != n_t:
            object.__setattr__(self, "truth_dont_care", np.zeros(n_t, dtype=bool))

    @property
    def tp(self) -> int:
        return int(np.count_nonzero(self.pred_match >= 0))

    @property
    def fp(self) -> int:
        return int(
            np.count_nonzero(self.pred_counted & (self.pred_match < 0) & ~self.pred_dont_care)
        )

    @property
    def fn(self) -> int:
        return int(
            np.count_nonzero(self.truth_counted & ~self.truth_dont_care & (self.truth_match < 0))
        )

    @property
    def scored(self) -> np.ndarray:
        """Per prediction: counted and not on a don't-care truth (a TP or a FP)."""
        return self.pred_counted & ~self.pred_dont_care

    @property
    def pairs(self) -> list[tuple[int, int]]:
        """Matched ``(pred index, truth index)`` pairs of cared-for truths, in prediction order."""
        idx = np.flatnonzero(self.pred_match >= 0)
        return [(int(i), int(self.pred_match[i])) for i in idx]


@dataclass(frozen=True)
class _Columns:
    """Columnar view of a list of events (only what matching needs)."""

    type: np.ndarray  # object (str)
    start: np.ndarray
    end: np.ndarray
    x: np.ndarray
    y: np.ndarray
    confidence: np.ndarray
    order_time: np.ndarray
    counted: np.ndarray
    tracks: tuple[tuple[str, ...], ...]

    @classmethod
    def of(cls, events: Sequence[Event]) -> _Columns:
        n = len(events)

        def col(get) -> np.ndarray:
            return np.fromiter((get(e) for e in events), dtype=np.float64, count=n)

        return cls(
            type=np.array([e.type for e in events], dtype=object),
            start=col(lambda e: e.start_time),
            end=col(lambda e: e.end_time),
            x=col(lambda e: e.x),
            y=col(lambda e: e.y),
            confidence=col(lambda e: DEFAULT_CONFIDENCE if e.confidence is None else e.confidence),
            order_time=col(lambda e: e.start_time if e.detected_time is None else e.detected_time),
            counted=np.fromiter((e.counts for e in events), dtype=bool, count=n),
            tracks=tuple(e.track_ids for e in events),
        )


def ranking_order(confidence: np.ndarray, order_time: np.ndarray) -> np.ndarray:
    """Indices in ranking order: confidence descending, then time ascending, then input order."""
    n = len(confidence)
    return np.lexsort((np.arange(n), order_time, -confidence))


def _ragged_arange(counts: np.ndarray) -> np.ndarray:
    """``concatenate([arange(c) for c in counts])`` without the loop."""
    total = int(counts.sum())
    return np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)


def shared_track_pairs(
    a: Sequence[Sequence[str]], b: Sequence[Sequence[str]]
) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs ``(i, j)`` (unique, sorted) of events ``a[i]`` and ``b[j]`` sharing a track id."""
    names: dict[str, int] = {}
    flat = []
    for group in (a, b):
        ev = [i for i, tids in enumerate(group) for _ in tids]
        code = [names.setdefault(t, len(names)) for tids in group for t in tids]
        flat.append((np.asarray(ev, dtype=np.int64), np.asarray(code, dtype=np.int64)))
    (a_ev, a_code), (b_ev, b_code) = flat
    order = np.argsort(b_code, kind="stable")
    b_ev, b_code = b_ev[order], b_code[order]
    lo = np.searchsorted(b_code, a_code, side="left")
    hi = np.searchsorted(b_code, a_code, side="right")
    counts = hi - lo
    ia = np.repeat(a_ev, counts)
    ib = b_ev[np.repeat(lo, counts) + _ragged_arange(counts)]
    keys = np.unique(ia * max(len(b), 1) + ib)
    return keys // max(len(b), 1), keys % max(len(b), 1)


def _time_candidates(
    ps: np.ndarray, pe: np.ndarray, ts: np.ndarray, te: np.ndarray, slack_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """Pairs ``(i, j)`` with ``ps[i] <= te[j] + slack`` and ``pe[i] >= ts[j] - slack``.

    Only truths whose start lies in ``[ps - slack - longest truth, pe + slack]`` are looked at, so
    the work is O(pairs near in time), not O(P x T).
    """
    order = np.argsort(ts, kind="stable")
    ts_sorted = ts[order]
    longest = float((te - ts).max())
    lo = np.searchsorted(ts_sorted, ps - slack_s - longest - _WINDOW_MARGIN_S, side="left")
    hi = np.searchsorted(ts_sorted, pe + slack_s + _WINDOW_MARGIN_S, side="right")
    counts = np.maximum(hi - lo, 0)
    pair_p = np.repeat(np.arange(len(ps)), counts)
    pair_t = order[np.repeat(lo, counts) + _ragged_arange(counts)]
    return pair_p, pair_t


def is_dont_care(event: Event) -> bool:
    """Whether a true event is don't-care (``details["dont_care"]`` true)."""
    return bool(event.details.get("dont_care", False))


def _match_one_type(
    p: _Columns,
    pi: np.ndarray,
    t: _Columns,
    ti: np.ndarray,
    tol: Tolerance,
    *,
    one_to_one: bool = True,
) -> list[tuple[int, int]]:
    """Greedy matching of predictions ``pi`` to truths ``ti`` (indices into p, t): one-to-one,
    or (``one_to_one`` False) each prediction to its best candidate, taken or not."""
    if len(pi) == 0 or len(ti) == 0:
        return []
    ps, pe, ts, te = p.start[pi], p.end[pi], t.start[ti], t.end[ti]
    cp, ct = _time_candidates(ps, pe, ts, te, tol.slack_s)
    overlap = np.minimum(pe[cp], te[ct]) - np.maximum(ps[cp], ts[ct])  # s; < 0 is a gap
    keep = overlap >= -tol.slack_s
    cp, ct, overlap = cp[keep], ct[keep], overlap[keep]
    dist = np.hypot(p.x[pi][cp] - t.x[ti][ct], p.y[pi][cp] - t.y[ti][ct])
    sa, sb = shared_track_pairs([p.tracks[i] for i in pi], [t.tracks[j] for j in ti])
    n_t = len(ti)
    shared = np.isin(cp * n_t + ct, sa * n_t + sb)
    keep = (dist <= tol.radius_m) | shared
    cp, ct, overlap, dist, shared = cp[keep], ct[keep], overlap[keep], dist[keep], shared[keep]
    if len(cp) == 0:
        return []
    rank = np.empty(len(pi), dtype=np.int64)
    rank[ranking_order(p.confidence[pi], p.order_time[pi])] = np.arange(len(pi))
    # by prediction rank, then preference: largest overlap, shared track, nearest, earliest truth
    order = np.lexsort((ct, dist, ~shared, -overlap, rank[cp]))
    cp, ct = cp[order], ct[order]
    starts = np.flatnonzero(np.concatenate([[True], cp[1:] != cp[:-1]]))
    ends = np.append(starts[1:], len(cp))
    free = np.ones(n_t, dtype=bool)
    pairs = []
    for s, e in zip(starts.tolist(), ends.tolist(), strict=True):
        cand = ct[s:e]
        avail = free[cand] if one_to_one else np.ones(len(cand), dtype=bool)
        if avail.any():
            j = cand[int(avail.argmax())]
            free[j] = False
            pairs.append((int(pi[cp[s]]), int(ti[j])))
    return pairs


def match_events(
    pred: Sequence[Event], truth: Sequence[Event], config: MatchConfig | None = None
) -> MatchResult:
    """Match predicted to true events one-to-one, then the rest to the don't-care truths (rules
    in the module docstring)."""
    config = config or MatchConfig()
    p, t = _Columns.of(pred), _Columns.of(truth)
    dont_care = np.fromiter((is_dont_care(e) for e in truth), dtype=bool, count=len(truth))
    pred_match = np.full(len(pred), -1, dtype=np.int64)
    truth_match = np.full(len(truth), -1, dtype=np.int64)
    on_dc = np.full(len(pred), -1, dtype=np.int64)
    types = sorted(set(p.type[p.counted]) & set(t.type[t.counted]))
    for name in types:
        tol = config.tolerance(name)
        pi = np.flatnonzero(p.counted & (p.type == name))
        ti = np.flatnonzero(t.counted & (t.type == name) & ~dont_care)
        for i, j in _match_one_type(p, pi, t, ti, tol):
            pred_match[i] = j
            truth_match[j] = i
        ti = np.flatnonzero(t.counted & (t.type == name) & dont_care)
        if ti.size:
            rest = pi[pred_match[pi] < 0]
            for i, j in _match_one_type(p, rest, t, ti, tol, one_to_one=False):
                on_dc[i] = j
                if truth_match[j] < 0:
                    truth_match[j] = i
    return MatchResult(pred_match, truth_match, p.counted, t.counted, on_dc >= 0, dont_care, on_dc)
