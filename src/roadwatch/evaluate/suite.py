"""The accuracy suite: a fixed grid of simulated scenarios, scored per detector configuration.

A :class:`SuiteSpec` names the grid — scenario kinds x seeds x noise levels x frame rates, one
recording length — and enumerates it as :class:`ScenarioKey` s. The runner
(:mod:`roadwatch.runners.suite`) generates (or loads from its cache) each scenario, runs
the detector on it and hands back one :class:`ScenarioOutcome` per scenario and configuration;
:func:`summarize` turns those into a :class:`SuiteReport`: every scenario pooled with
:func:`~roadwatch.evaluate.evaluate_many`, the same broken down by noise level, frame rate and
kind, the accident and breakdown alarms raised in scenarios where there is neither (``jam``,
``normal``), and the accident detection delay.

Everything here is core: no files, no screen, no SUMO. The paper's reported figures
(:data:`PAPER_RESULTS`) and the detector's accuracy targets (:data:`ACCURACY_TARGETS`,
:func:`check_targets`) are kept beside the suite so that every report can be read against them.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from itertools import product
from typing import Any

from roadwatch.errors import InputError
from roadwatch.evaluate.matching import MatchConfig
from roadwatch.evaluate.metrics import EvaluationReport, ScenarioCase, TypeMetrics, evaluate_many
from roadwatch.events import Event
from roadwatch.scenario import (
    KINDS,
    MAX_DURATION_S,
    MIN_DURATION_S,
    NOISE_LEVEL_NAMES,
    RAMP_KINDS,
    RATES_HZ,
    ROAD_VARIANTS,
)

#: The simulator's vocabulary (one definition: :mod:`roadwatch.scenario`). Road variants:
#: ``straight`` the default road along +x; ``curved`` a bend whose radius (400..3000 m, either
#: way), heading (any) and field-of-view length (400..1000 m) are drawn from the kind and seed.
SIM_KINDS = KINDS
SIM_ROADS = ROAD_VARIANTS
DEFAULT_ROAD = "straight"
SIM_NOISE_LEVELS = NOISE_LEVEL_NAMES
SIM_RATES_HZ = RATES_HZ
SIM_MIN_DURATION_S = MIN_DURATION_S
SIM_MAX_DURATION_S = MAX_DURATION_S

#: Kinds in which neither an accident nor a breakdown happens: any such alarm there is false.
QUIET_KINDS: tuple[str, ...] = ("jam", "normal", "lane_closure", "unmapped_beside", "on_ramp")
#: The alarm types that must stay silent in :data:`QUIET_KINDS`.
QUIET_ALARM_TYPES: tuple[str, ...] = ("accident", "breakdown")
#: The event type the paper (and the headline table) scores.
ACCIDENT = "accident"
#: The noise level the detector's accuracy targets are stated at.
TARGET_NOISE = "moderate"


@dataclass(frozen=True, order=True)
class ScenarioKey:
    """One scenario of the grid: kind, seed, noise level, frame rate (Hz), recording length (s),
    road variant (:data:`SIM_ROADS`)."""

    kind: str
    seed: int
    noise: str
    rate_hz: int
    duration_s: float
    road: str = DEFAULT_ROAD

    @property
    def name(self) -> str:
        """A readable, file-name-safe id, e.g. ``rear_end-s1-moderate-10hz-90s`` (with
        ``-curved`` after the duration on a road other than the straight one)."""
        base = f"{self.kind}-s{self.seed}-{self.noise}-{self.rate_hz}hz-{self.duration_s:g}s"
        return base if self.road == DEFAULT_ROAD else f"{base}-{self.road}"

    def to_dict(self) -> dict[str, Any]:
        """The key as a dict (the runner's cache digest hashes it); ``road`` only where it is not
        the straight road (so the straight scenarios keep their digests)."""
        out: dict[str, Any] = {
            "kind": self.kind,
            "seed": self.seed,
            "noise": self.noise,
            "rate_hz": self.rate_hz,
            "duration_s": self.duration_s,
        }
        if self.road != DEFAULT_ROAD:
            out["road"] = self.road
        return out


@dataclass(frozen=True)
class SuiteSpec:
    """A grid of scenarios: every combination of ``kinds`` x ``seeds`` x ``noises`` x ``rates_hz``
    x ``roads``, each ``duration_s`` s long. Values are validated against what the simulator
    offers."""

    name: str
    kinds: tuple[str, ...]
    seeds: tuple[int, ...]
    noises: tuple[str, ...]
    rates_hz: tuple[int, ...]
    duration_s: float
    roads: tuple[str, ...] = (DEFAULT_ROAD,)

    def __post_init__(self) -> None:
        for attr in ("kinds", "seeds", "noises", "rates_hz", "roads"):
            values = tuple(getattr(self, attr))
            object.__setattr__(self, attr, values)
            if not values:
                raise InputError(f"suite {self.name!r}: no {attr} given", field=attr)
            if len(set(values)) != len(values):
                raise InputError(f"suite {self.name!r}: duplicate {attr} {values}", field=attr)
        _check_members(self.name, "kinds", self.kinds, SIM_KINDS)
        _check_members(self.name, "noises", self.noises, SIM_NOISE_LEVELS)
        _check_members(self.name, "rates_hz", self.rates_hz, SIM_RATES_HZ)
        _check_members(self.name, "roads", self.roads, SIM_ROADS)
        for s in self.seeds:
            if isinstance(s, bool) or not isinstance(s, int) or s < 0:
                raise InputError(f"suite {self.name!r}: bad seed {s!r}", field="seeds")
        d = self.duration_s
        if not (math.isfinite(d) and SIM_MIN_DURATION_S <= d <= SIM_MAX_DURATION_S):
            raise InputError(
                f"suite {self.name!r}: duration {d!r} s outside "
                f"{SIM_MIN_DURATION_S:g}..{SIM_MAX_DURATION_S:g} s",
                field="duration_s",
            )
        object.__setattr__(self, "duration_s", float(d))

    def keys(self) -> tuple[ScenarioKey, ...]:
        """Every scenario of the grid, ordered by kind, seed, noise, rate, road (as given)."""
        return tuple(
            ScenarioKey(k, s, n, r, self.duration_s, road)
            for k, s, n, r, road in product(
                self.kinds, self.seeds, self.noises, self.rates_hz, self.roads
            )
        )

    def __len__(self) -> int:
        return (
            len(self.kinds)
            * len(self.seeds)
            * len(self.noises)
            * len(self.rates_hz)
            * len(self.roads)
        )

    @property
    def recorded_s(self) -> float:
        """Total recording time of the grid, s."""
        return len(self) * self.duration_s

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "kinds": list(self.kinds),
            "seeds": list(self.seeds),
            "noises": list(self.noises),
            "rates_hz": list(self.rates_hz),
            "duration_s": self.duration_s,
            "roads": list(self.roads),
            "n_scenarios": len(self),
        }


def _check_members(name: str, attr: str, values: Sequence[Any], allowed: Sequence[Any]) -> None:
    bad = [v for v in values if v not in allowed]
    if bad:
        raise InputError(
            f"suite {name!r}: unknown {attr} {bad} (expected some of {list(allowed)})", field=attr
        )


#: Seeds of the suites: kept apart from the seeds the tests (1) and the tuning sweeps (2..7) use,
#: so the suite stays a held-out check — do not tune thresholds on these.
SUITE_SEEDS: tuple[int, ...] = (11, 12, 13)
#: The standard suite: all kinds but the on-ramp ones, 3 seeds, 3 noise levels, 10 and 25 Hz,
#: 90 s each, on the straight road (198 scenarios, 4.95 h of recording).
DEFAULT_SPEC = SuiteSpec(
    name="default",
    kinds=tuple(k for k in SIM_KINDS if k not in RAMP_KINDS),
    seeds=SUITE_SEEDS,
    noises=SIM_NOISE_LEVELS,
    rates_hz=SIM_RATES_HZ,
    duration_s=90.0,
)
#: A small suite for a quick look (and CI-like runs): 4 kinds, one seed, moderate noise, 10 Hz.
QUICK_SPEC = SuiteSpec(
    name="quick",
    kinds=("normal", "rear_end", "breakdown_lane", "jam"),
    seeds=SUITE_SEEDS[:1],
    noises=("moderate",),
    rates_hz=(10,),
    duration_s=60.0,
)
#: Incident scenes as an operator sees them (issue 11): 5-minute recordings on curved roads
#: (radius 400..3000 m either way, any heading, a field of view of 400..1000 m, drawn per kind
#: and seed) of the kinds whose wrecks or broken-down vehicle block a lane for minutes (long
#: creeping queues behind them), with the jams, normal traffic, wrong-way drivers and traffic on
#: unmapped roads beside the map that must raise no false alarm; every noise level, 10 and 25 Hz
#: plus lane closures (2 seeds: 108 scenarios, 9 h of recording: a benchmark run, not CI).
SCENES_KINDS: tuple[str, ...] = (
    "normal",
    "rear_end",
    "pileup",
    "side_swipe",
    "breakdown_lane",
    "jam",
    "wrong_way",
    "unmapped_beside",
    "lane_closure",
)
SCENES_SPEC = SuiteSpec(
    name="scenes",
    kinds=SCENES_KINDS,
    seeds=SUITE_SEEDS[:2],
    noises=SIM_NOISE_LEVELS,
    rates_hz=SIM_RATES_HZ,
    duration_s=300.0,
    roads=("curved",),
)
#: The same scenes as 15-minute recordings, one seed (54 scenarios, 13.5 h of recording).
LONG_SPEC = replace(SCENES_SPEC, name="long", seeds=SUITE_SEEDS[:1], duration_s=900.0)
#: On-ramps in heavy traffic (issue 25): merge waits at the acceleration lane's end that must
#: raise no alarm, and breakdowns on it that must; 5-minute recordings on the straight and the
#: curved road, 2 seeds, every noise level, 10 and 25 Hz (48 scenarios, 4 h of recording).
MERGE_SPEC = replace(SCENES_SPEC, name="merge", kinds=RAMP_KINDS, roads=("straight", "curved"))
#: The named suites.
SPECS: dict[str, SuiteSpec] = {
    s.name: s for s in (DEFAULT_SPEC, QUICK_SPEC, SCENES_SPEC, LONG_SPEC, MERGE_SPEC)
}


def get_spec(name: str) -> SuiteSpec:
    """The named suite (``default``, ``quick``, ``scenes``, ``long``, ``merge``); an unknown name is an
    :class:`InputError`."""
    try:
        return SPECS[name]
    except KeyError:
        raise InputError(
            f"unknown suite {name!r} (expected one of {', '.join(SPECS)})", field="spec"
        ) from None


#: The grid fields :func:`override_spec` may replace, and how one comma-separated value is parsed.
SPEC_OVERRIDES: dict[str, type] = {
    "kinds": str,
    "seeds": int,
    "noises": str,
    "rates_hz": int,
    "roads": str,
}


def override_spec(spec: SuiteSpec, overrides: Mapping[str, str | None]) -> SuiteSpec:
    """``spec`` with some grid fields replaced by comma-separated values (``{"seeds": "2,3",
    "noises": "heavy", "duration_s": "120"}``; ``None`` keeps a field). The result is named
    ``<spec>+custom`` and validated like any spec; an unparsable value is an :class:`InputError`
    naming the field. For tuning runs on seeds other than the held-out :data:`SUITE_SEEDS`."""
    changes: dict[str, Any] = {}
    for name, text in overrides.items():
        if text is None:
            continue
        if name == "duration_s":
            parse: type = float
        elif name in SPEC_OVERRIDES:
            parse = SPEC_OVERRIDES[name]
        else:
            raise InputError(f"unknown suite field {name!r}", field=name)
        try:
            values = [parse(v.strip()) for v in text.split(",") if v.strip()]
        except ValueError:
            raise InputError(
                f"cannot parse {text!r} as {parse.__name__} values", field=name
            ) from None
        changes[name] = values[0] if name == "duration_s" and values else tuple(values)
        if name == "duration_s" and len(values) != 1:
            raise InputError(f"expected one duration in s, got {text!r}", field=name)
    if not changes:
        return spec
    return replace(spec, name=f"{spec.name}+custom", **changes)


@dataclass(frozen=True)
class ScenarioOutcome:
    """One scenario run through one detector configuration.

    ``pred``: the detector's events (withdrawn ones included; the scoring ignores them);
    ``truth``: the scenario's true events; ``absent_types``: types the scenario declares absent;
    ``detect_s``: wall-clock s the detector took; ``n_detections``: rows of the recording;
    ``live_diff``: with the live check, ``""`` when the stream driver's final events equal
    ``pred``, else how they first differ (``None``: not checked).
    """

    key: ScenarioKey
    pred: tuple[Event, ...]
    truth: tuple[Event, ...]
    absent_types: tuple[str, ...] = ()
    detect_s: float = 0.0
    n_detections: int = 0
    live_diff: str | None = None

    @property
    def case(self) -> ScenarioCase:
        return ScenarioCase(self.pred, self.truth, self.key.duration_s, self.absent_types)


@dataclass(frozen=True)
class QuietAlarm:
    """An accident or breakdown claimed in a scenario where there is none (``jam``/``normal``)."""

    scenario: str
    noise: str
    type: str
    start_time: float
    detected_time: float | None
    track_ids: tuple[str, ...]
    status: str = "confirmed"

    def to_dict(self) -> dict[str, Any]:
        return {
            "scenario": self.scenario,
            "noise": self.noise,
            "type": self.type,
            "start_time": self.start_time,
            "detected_time": self.detected_time,
            "track_ids": list(self.track_ids),
            "status": self.status,
        }


@dataclass(frozen=True)
class SuiteReport:
    """Scores of one detector configuration over a suite.

    ``overall``: every scenario pooled; ``by_noise`` / ``by_rate`` / ``by_kind``: the scenarios of
    each noise level, frame rate (Hz), kind pooled (in the spec's order); ``quiet_alarms``: the
    accident/breakdown claims in :data:`QUIET_KINDS` scenarios; ``quiet_scenarios``: how many
    such scenarios were scored; ``detect_s``: detector wall-clock s summed over scenarios;
    ``n_detections``: rows summed; ``accident_counts``: scenario name → accident ``(TP, FP, FN)``
    (matched within the scenario, as in the pooled counts).
    """

    label: str
    n_scenarios: int
    overall: EvaluationReport
    by_noise: Mapping[str, EvaluationReport]
    by_rate: Mapping[int, EvaluationReport]
    by_kind: Mapping[str, EvaluationReport]
    quiet_alarms: tuple[QuietAlarm, ...]
    quiet_scenarios: int
    detect_s: float
    n_detections: int
    accident_counts: Mapping[str, tuple[int, int, int]] = field(default_factory=dict)
    extra: Mapping[str, Any] = field(default_factory=dict, compare=False, hash=False)
    #: with the live check: how many scenarios were checked, and scenario name → how its live
    #: and batch final events differ (the scenarios where they do)
    live_checked: int = 0
    live_mismatches: Mapping[str, str] = field(default_factory=dict)

    def accident_errors(self) -> dict[str, tuple[int, int, int]]:
        """Scenario name → accident ``(TP, FP, FN)`` for the scenarios with a FP or a FN."""
        return {k: v for k, v in self.accident_counts.items() if v[1] or v[2]}

    def accident(self, noise: str | None = None) -> TypeMetrics | None:
        """The accident row, pooled over all scenarios or one noise level (``None``: no row)."""
        return _type_row(self.overall if noise is None else self.by_noise.get(noise), ACCIDENT)

    def quiet_alarm_counts(self, noise: str | None = None) -> dict[str, int]:
        """Quiet-kind alarms per type (all of :data:`QUIET_ALARM_TYPES`, 0 when none)."""
        counts = dict.fromkeys(QUIET_ALARM_TYPES, 0)
        for a in self.quiet_alarms:
            if noise is None or a.noise == noise:
                counts[a.type] = counts.get(a.type, 0) + 1
        return counts

    def to_dict(self) -> dict[str, Any]:
        return {
            "label": self.label,
            "n_scenarios": self.n_scenarios,
            "overall": self.overall.to_dict(),
            "by_noise": {k: v.to_dict() for k, v in self.by_noise.items()},
            "by_rate": {str(k): v.to_dict() for k, v in self.by_rate.items()},
            "by_kind": {k: v.to_dict() for k, v in self.by_kind.items()},
            "quiet_scenarios": self.quiet_scenarios,
            "quiet_alarm_counts": self.quiet_alarm_counts(),
            "quiet_alarms": [a.to_dict() for a in self.quiet_alarms],
            "detect_s": self.detect_s,
            "n_detections": self.n_detections,
            "accident_counts": {k: list(v) for k, v in self.accident_counts.items()},
            **(
                {"live_checked": self.live_checked, "live_mismatches": dict(self.live_mismatches)}
                if self.live_checked
                else {}
            ),
            **dict(self.extra),
        }


def _type_row(report: EvaluationReport | None, event_type: str) -> TypeMetrics | None:
    if report is None:
        return None
    try:
        return report.row(event_type)
    except KeyError:
        return None


def summarize(
    outcomes: Iterable[ScenarioOutcome],
    *,
    label: str = "",
    config: MatchConfig | None = None,
) -> SuiteReport:
    """Pool the outcomes of one configuration: overall, per noise level, rate and kind (groups in
    first-seen order), and collect the accident/breakdown claims made in quiet scenarios."""
    items = list(outcomes)
    by_noise: dict[str, list[ScenarioCase]] = {}
    by_rate: dict[int, list[ScenarioCase]] = {}
    by_kind: dict[str, list[ScenarioCase]] = {}
    alarms: list[QuietAlarm] = []
    n_quiet = 0
    acc_counts: dict[str, tuple[int, int, int]] = {}
    for o in items:
        case = o.case
        acc = evaluate_many([case], config=config, types=(ACCIDENT,)).overall
        acc_counts[o.key.name] = (acc.tp, acc.fp, acc.fn)
        by_noise.setdefault(o.key.noise, []).append(case)
        by_rate.setdefault(o.key.rate_hz, []).append(case)
        by_kind.setdefault(o.key.kind, []).append(case)
        if o.key.kind in QUIET_KINDS:
            n_quiet += 1
            alarms.extend(
                QuietAlarm(
                    o.key.name,
                    o.key.noise,
                    e.type,
                    e.start_time,
                    e.detected_time,
                    e.track_ids,
                    e.status,
                )
                for e in o.pred
                if e.counts and e.type in QUIET_ALARM_TYPES
            )

    def pool(cases: Sequence[ScenarioCase]) -> EvaluationReport:
        return evaluate_many(cases, config=config)

    return SuiteReport(
        label=label,
        n_scenarios=len(items),
        overall=pool([o.case for o in items]),
        by_noise={k: pool(v) for k, v in by_noise.items()},
        by_rate={k: pool(v) for k, v in by_rate.items()},
        by_kind={k: pool(v) for k, v in by_kind.items()},
        quiet_alarms=tuple(alarms),
        quiet_scenarios=n_quiet,
        detect_s=float(sum(o.detect_s for o in items)),
        n_detections=int(sum(o.n_detections for o in items)),
        accident_counts=acc_counts,
        live_checked=sum(o.live_diff is not None for o in items),
        live_mismatches={o.key.name: o.live_diff for o in items if o.live_diff},
    )


def events_diff(batch: Sequence[Event], live: Sequence[Event]) -> str:
    """``""`` when two event lists are identical (every field, details included), else where
    they first differ, in one line."""
    a = [e.to_dict() for e in batch]
    b = [e.to_dict() for e in live]
    if a == b:
        return ""
    head = f"{len(a)} batch events, {len(b)} live" if len(a) != len(b) else f"{len(a)} events"
    for k, (x, y) in enumerate(zip(a, b, strict=False)):
        if x != y:
            keys = sorted(key for key in set(x) | set(y) if x.get(key) != y.get(key))
            return f"{head}; event {k} ({x['type']} at {x['start_time']:.2f} s) differs in {keys}"
    return head


@dataclass(frozen=True)
class PaperResult:
    """An accident-detection result the reference paper reports on its test set (P, R, F1, AP;
    ``ms_per_frame``: its reported processing time per frame in ms)."""

    method: str
    precision: float
    recall: float
    f1: float
    ap: float
    ms_per_frame: float


#: The paper's results (``reference-method.md``): real recordings, not this suite.
PAPER_RESULTS: tuple[PaperResult, ...] = (
    PaperResult("rule-based", precision=1.000, recall=0.500, f1=0.667, ap=0.97, ms_per_frame=10.41),
    PaperResult(
        "learning-based", precision=0.800, recall=1.000, f1=0.889, ap=0.75, ms_per_frame=16.13
    ),
)


@dataclass(frozen=True)
class Target:
    """One accuracy target of the detector: ``metric`` compared with ``op`` (``>=``, ``<=``) to
    ``value``."""

    name: str
    op: str
    value: float


@dataclass(frozen=True)
class TargetCheck:
    """A target and what was measured (``None``: not measurable — no such events)."""

    target: Target
    measured: float | None

    @property
    def passed(self) -> bool | None:
        if self.measured is None:
            return None
        if self.target.op == ">=":
            return self.measured >= self.target.value
        return self.measured <= self.target.value


#: The detector's accuracy targets on the suite at :data:`TARGET_NOISE` (the detector issue).
MIN_ACCIDENT_PRECISION = 0.95
MIN_ACCIDENT_RECALL = 0.95
MAX_QUIET_ALARMS = 0
MAX_MEAN_ACCIDENT_DELAY_S = 1.0
ACCURACY_TARGETS: tuple[Target, ...] = (
    Target("accident precision", ">=", MIN_ACCIDENT_PRECISION),
    Target("accident recall", ">=", MIN_ACCIDENT_RECALL),
    Target("accident/breakdown alarms in " + "+".join(QUIET_KINDS), "<=", MAX_QUIET_ALARMS),
    Target("mean accident delay (s)", "<=", MAX_MEAN_ACCIDENT_DELAY_S),
)


def check_targets(report: SuiteReport, noise: str = TARGET_NOISE) -> tuple[TargetCheck, ...]:
    """Measure :data:`ACCURACY_TARGETS` on the scenarios of noise level ``noise``."""
    acc = report.accident(noise)
    has_noise = noise in report.by_noise
    quiet = sum(report.quiet_alarm_counts(noise).values()) if has_noise else None
    measured = (
        None if acc is None else acc.precision,
        None if acc is None else acc.recall,
        None if quiet is None else float(quiet),
        None if acc is None else acc.mean_delay_s,
    )
    return tuple(TargetCheck(t, m) for t, m in zip(ACCURACY_TARGETS, measured, strict=True))
