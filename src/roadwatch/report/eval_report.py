"""Evaluation reports: the accident row beside the paper's Table 2 (rule-based and
learning-based: precision, recall, F1, AP), the per-type table, and the evaluation figures.

- From predictions and truth (:func:`write_match_report`): every figure - precision-recall
  curves per type, the delay histogram, the confusion of types.
- From a ``roadwatch suite --json`` file (:func:`write_json_report`): per preset the pooled
  per-type table, precision / recall points per type and the accident bars per noise level.
- From a ``roadwatch evaluate --json`` file: the per-type table and the precision / recall
  points (aggregate metrics hold no ranking, delays or pairs: no curves, no histogram).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from roadwatch.errors import InputError
from roadwatch.evaluate.matching import is_dont_care
from roadwatch.evaluate.metrics import evaluate
from roadwatch.evaluate.suite import PAPER_RESULTS
from roadwatch.events import Event
from roadwatch.io.jsonfile import load_json
from roadwatch.report.evaluation import (
    confusion_matrix,
    delay_histogram,
    match_delays,
    noise_bars,
    pr_curve_data,
    pr_curves,
    pr_points,
    type_confusion,
)
from roadwatch.report.html import Card, FigureItem, Section, Table, write_report

METRIC_HEADER: tuple[str, ...] = ("type", "TP", "FP", "FN", "P", "R", "F1", "AP", "mean delay s")
ACCIDENT = "accident"


def _f(v: Any, digits: int = 3) -> str:
    return "-" if v is None else f"{v:.{digits}f}"


def _metric_row(label: str, m: Mapping[str, Any]) -> tuple[str, ...]:
    return (
        label,
        str(m.get("tp", "-")),
        str(m.get("fp", "-")),
        str(m.get("fn", "-")),
        _f(m.get("precision")),
        _f(m.get("recall")),
        _f(m.get("f1")),
        _f(m.get("ap")),
        _f(m.get("mean_delay_s"), 2),
    )


def _types_table(report: Mapping[str, Any], caption: str) -> Table:
    rows = [_metric_row(m["type"], m) for m in report.get("types", [])]
    if "all" in report:
        rows.append(_metric_row("all", report["all"]))
    return Table(METRIC_HEADER, tuple(rows), caption)


def paper_table(ours: Mapping[str, Mapping[str, Any] | None]) -> Table:
    """Accident detection: each of ``ours`` (label -> accident metrics row) beside the paper's
    Table 2 (its test set; ``-`` where a count is not published)."""
    rows = [_metric_row(f"roadwatch {k}", m or {}) for k, m in ours.items()]
    rows += [
        _metric_row(
            f"paper {p.method}",
            {"precision": p.precision, "recall": p.recall, "f1": p.f1, "ap": p.ap},
        )
        for p in PAPER_RESULTS
    ]
    return Table(METRIC_HEADER, tuple(rows), "accident detection beside the paper's Table 2")


def _accident(report: Mapping[str, Any]) -> Mapping[str, Any] | None:
    return next((m for m in report.get("types", []) if m.get("type") == ACCIDENT), None)


def _by_type(report: Mapping[str, Any]) -> dict[str, Mapping[str, Any]]:
    return {m["type"]: m for m in report.get("types", []) if not m.get("absent")}


def write_match_report(
    out: str | Path, pred: Sequence[Event], truth: Sequence[Event], *, source: str | Path = ""
) -> list[Path]:
    """The evaluation report of ``pred`` against ``truth`` (every figure)."""
    rep = evaluate(pred, truth).to_dict()
    labels, counts = confusion_matrix(pred, truth)
    card = Card(
        "evaluation",
        (
            ("predictions", str(source) or "-"),
            ("true events", str(sum(t.counts and not is_dont_care(t) for t in truth))),
            ("don't-care true events", str(sum(t.counts and is_dont_care(t) for t in truth))),
        ),
        (paper_table({"": _accident(rep)}), _types_table(rep, "per event type")),
        (
            FigureItem("pr-curves", pr_curves(pr_curve_data(pred, truth)), "precision-recall"),
            FigureItem("delays", delay_histogram(match_delays(pred, truth)), "detection delays"),
            FigureItem("confusion", type_confusion(labels, counts), "confusion of types"),
        ),
    )
    return write_report(out, "roadwatch evaluation", [Section("evaluation", (card,))])


def write_json_report(out: str | Path, path: str | Path) -> list[Path]:
    """The evaluation report of a ``suite --json`` or ``evaluate --json`` file."""
    doc = load_json(path, "evaluation JSON")
    if isinstance(doc, dict) and isinstance(doc.get("reports"), dict):
        return _suite_report(out, doc, path)
    if isinstance(doc, dict) and isinstance(doc.get("types"), list):
        card = Card(
            "evaluation",
            (("file", str(path)),),
            (paper_table({"": _accident(doc)}), _types_table(doc, "per event type")),
            (FigureItem("pr-points", pr_points(_by_type(doc), "precision / recall per type")),),
        )
        return write_report(out, "roadwatch evaluation", [Section("evaluation", (card,))])
    raise InputError(
        "not a 'roadwatch suite --json' file (no 'reports') nor an 'evaluate --json' one "
        "(no 'types')",
        source=path,
    )


def _suite_report(out: str | Path, doc: dict[str, Any], path: str | Path) -> list[Path]:
    reports: dict[str, Any] = doc["reports"]
    spec = doc.get("spec") or {}
    headline = paper_table({k: _accident(v.get("overall", {})) for k, v in reports.items()})
    noise_rows: dict[str, dict[str, Mapping[str, Any]]] = {}
    for label, rep in reports.items():
        for noise, sub in (rep.get("by_noise") or {}).items():
            acc = _accident(sub)
            if acc is not None:
                noise_rows.setdefault(noise, {})[label] = acc
    cards = [
        Card(
            "suite",
            (
                ("file", str(path)),
                ("suite", str(spec.get("name", "-"))),
                ("commit", str(doc.get("commit") or "-")),
                ("presets", ", ".join(reports)),
            ),
            (headline,),
            (FigureItem("noise-bars", noise_bars(noise_rows), "accident P / R / F1 per noise"),),
        )
    ]
    for label, rep in reports.items():
        overall = rep.get("overall", {})
        cards.append(
            Card(
                f"preset {label}",
                (("scenarios", str(rep.get("n_scenarios", "-"))),),
                (_types_table(overall, "all scenarios pooled"),),
                (
                    FigureItem(
                        f"pr-points-{label}",
                        pr_points(_by_type(overall), f"'{label}': precision / recall per type"),
                    ),
                ),
            )
        )
    return write_report(out, "roadwatch suite", [Section("evaluation", tuple(cards))])
