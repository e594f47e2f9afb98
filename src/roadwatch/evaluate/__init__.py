"""Scoring detections against ground truth: event matching and metrics, image-level metrics."""

from roadwatch.evaluate.matching import (
    DEFAULT_RADIUS_M,
    DEFAULT_SLACK_S,
    MatchConfig,
    MatchResult,
    Tolerance,
    match_events,
)
from roadwatch.evaluate.metrics import (
    ALL_TYPES,
    EvaluationReport,
    ScenarioCase,
    TypeMetrics,
    average_precision,
    evaluate,
    evaluate_many,
)

__all__ = [
    "ALL_TYPES",
    "DEFAULT_RADIUS_M",
    "DEFAULT_SLACK_S",
    "EvaluationReport",
    "MatchConfig",
    "MatchResult",
    "ScenarioCase",
    "Tolerance",
    "TypeMetrics",
    "average_precision",
    "evaluate",
    "evaluate_many",
    "match_events",
]
