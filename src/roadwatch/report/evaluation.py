"""Evaluation figures: precision-recall curves per event type, the histogram of detection delays,
accident precision / recall / F1 per noise level, the confusion of types, and (for field runs)
event counts and places.

The curves and the confusion come from predictions and truth through the scorer's own matching
(:func:`roadwatch.evaluate.matching.match_events`, the same ranking as its AP), so the last
point of a curve is the scorer's precision and recall of that type.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from matplotlib.figure import Figure

from roadwatch.evaluate.matching import (
    DEFAULT_CONFIDENCE,
    MatchConfig,
    is_dont_care,
    match_events,
    ranking_order,
)
from roadwatch.events import EVENT_TYPES, Event
from roadwatch.report.style import event_colour, new_figure

#: Label of the confusion matrix's row / column for "no counterpart".
NONE_LABEL = "(none)"
#: s: width of the delay histogram's bins.
DELAY_BIN_S = 0.5
#: The three bars of the per-noise figure (keys of a metrics row).
NOISE_METRICS: tuple[str, ...] = ("precision", "recall", "f1")
HEIGHT_IN = 4.0


@dataclass(frozen=True)
class PRCurve:
    """Precision and recall after each ranked prediction of one type (``n_truth`` true events)."""

    type: str
    precision: np.ndarray
    recall: np.ndarray
    n_truth: int


def pr_curve_data(
    pred: Sequence[Event], truth: Sequence[Event], config: MatchConfig | None = None
) -> list[PRCurve]:
    """One curve per type that has (cared-for) true events, in contract type order then by name;
    predictions on don't-care truths are left out."""
    m = match_events(pred, truth, config)
    types = sorted(
        {t.type for t in truth if t.counts and not is_dont_care(t)},
        key=lambda t: (EVENT_TYPES.index(t) if t in EVENT_TYPES else len(EVENT_TYPES), t),
    )
    out = []
    for typ in types:
        idx = np.array(
            [
                i
                for i, e in enumerate(pred)
                if e.counts and e.type == typ and not m.pred_dont_care[i]
            ],
            dtype=int,
        )
        n_truth = sum(1 for t in truth if t.counts and t.type == typ and not is_dont_care(t))
        if idx.size:
            conf = np.array(
                [
                    DEFAULT_CONFIDENCE if pred[i].confidence is None else pred[i].confidence
                    for i in idx
                ]
            )
            when = np.array(
                [
                    pred[i].start_time if pred[i].detected_time is None else pred[i].detected_time
                    for i in idx
                ]
            )
            hits = m.pred_match[idx[ranking_order(conf, when)]] >= 0
            tp = np.cumsum(hits)
            precision = tp / np.arange(1, idx.size + 1)
            recall = tp / n_truth
        else:
            precision = recall = np.array([])
        out.append(PRCurve(typ, precision, recall, n_truth))
    return out


def pr_curves(curves: Sequence[PRCurve]) -> Figure:
    """Precision against recall per type (steps through the ranked predictions)."""
    fig = new_figure(HEIGHT_IN, HEIGHT_IN * 1.4)
    ax = fig.subplots()
    for c in curves:
        if not c.recall.size:
            ax.plot(
                [0.0], [0.0], "x", color=event_colour(c.type), label=f"{c.type} (no predictions)"
            )
            continue
        r = np.concatenate([[0.0], c.recall])
        p = np.concatenate([[c.precision[0]], c.precision])
        ax.step(r, p, where="post", color=event_colour(c.type), label=f"{c.type} ({c.n_truth})")
        ax.plot(c.recall[-1], c.precision[-1], "o", color=event_colour(c.type))
    ax.set_xlim(0.0, 1.02)
    ax.set_ylim(0.0, 1.02)
    ax.set_xlabel("recall")
    ax.set_ylabel("precision")
    ax.set_title("precision-recall per type (true events in brackets)", fontsize=9)
    ax.legend(fontsize=7, loc="lower left")
    return fig


def match_delays(
    pred: Sequence[Event], truth: Sequence[Event], config: MatchConfig | None = None
) -> dict[str, np.ndarray]:
    """Per type: the detection delays (s) of the matched pairs, ``detected - true start``."""
    m = match_events(pred, truth, config)
    out: dict[str, list[float]] = {}
    for i, j in m.pairs:
        p = pred[i]
        found = p.start_time if p.detected_time is None else p.detected_time
        out.setdefault(p.type, []).append(found - truth[j].start_time)
    return {k: np.asarray(v) for k, v in out.items()}


def delay_histogram(delays: Mapping[str, np.ndarray], bin_s: float = DELAY_BIN_S) -> Figure:
    """Stacked histogram of detection delays (s) per type, bins ``bin_s`` wide, edges on
    multiples of ``bin_s``."""
    fig = new_figure(HEIGHT_IN, HEIGHT_IN * 1.6)
    ax = fig.subplots()
    values = [v for v in delays.values() if v.size]
    if values:
        allv = np.concatenate(values)
        lo = np.floor(allv.min() / bin_s) * bin_s
        hi = (np.floor(allv.max() / bin_s) + 1) * bin_s
        edges = np.arange(lo, hi + bin_s / 2, bin_s)
        names = [k for k, v in delays.items() if v.size]
        ax.hist(
            [delays[k] for k in names],
            bins=edges,
            stacked=True,
            color=[event_colour(k) for k in names],
            label=names,
        )
        ax.legend(fontsize=7)
    ax.set_xlabel("detection delay (s): detected - true start")
    ax.set_ylabel("matched events")
    ax.set_title("detection delays", fontsize=9)
    return fig


def confusion_matrix(
    pred: Sequence[Event], truth: Sequence[Event], config: MatchConfig | None = None
) -> tuple[list[str], np.ndarray]:
    """Labels and counts ``C[i, j]``: true type ``i`` matched by a prediction of type ``j``
    when types are ignored in the matching (the last row / column: :data:`NONE_LABEL`, a
    prediction with no true event / a true event with no prediction). Don't-care truths, and
    the predictions that fall on them, are left out."""
    types = sorted(
        {e.type for e in (*pred, *truth) if e.counts},
        key=lambda t: (EVENT_TYPES.index(t) if t in EVENT_TYPES else len(EVENT_TYPES), t),
    )
    anon_p = [e.with_(type="any") for e in pred]
    anon_t = [e.with_(type="any") for e in truth]
    m = match_events(anon_p, anon_t, config)
    labels = [*types, NONE_LABEL]
    pos = {t: i for i, t in enumerate(labels)}
    c = np.zeros((len(labels), len(labels)), dtype=np.int64)
    for j, t in enumerate(truth):
        if t.counts and not is_dont_care(t):
            i = int(m.truth_match[j])
            c[pos[t.type], pos[pred[i].type] if i >= 0 else pos[NONE_LABEL]] += 1
    for i, p in enumerate(pred):
        if p.counts and m.pred_match[i] < 0 and not m.pred_dont_care[i]:
            c[pos[NONE_LABEL], pos[p.type]] += 1
    return labels, c


def type_confusion(labels: Sequence[str], counts: np.ndarray) -> Figure:
    """The confusion matrix as an image with the counts written in."""
    fig = new_figure(HEIGHT_IN + 1.0, HEIGHT_IN + 2.0)
    ax = fig.subplots()
    ax.imshow(counts, cmap="Blues", interpolation="nearest")
    for (i, j), v in np.ndenumerate(counts):
        if v:
            ax.text(
                j,
                i,
                str(v),
                ha="center",
                va="center",
                fontsize=8,
                color="white" if v > counts.max() / 2 else "black",
            )
    ax.set_xticks(range(len(labels)), labels, rotation=45, ha="right", fontsize=7)
    ax.set_yticks(range(len(labels)), labels, fontsize=7)
    ax.set_xlabel("predicted type")
    ax.set_ylabel("true type")
    ax.set_title("confusion of types (matched ignoring type)", fontsize=9)
    return fig


def noise_bars(rows: Mapping[str, Mapping[str, Mapping[str, float | None]]]) -> Figure:
    """Grouped bars: per noise level (outer key order), per preset (inner keys), the accident
    precision, recall and F1 (missing values drawn as no bar)."""
    fig = new_figure(HEIGHT_IN)
    ax = fig.subplots()
    noises = list(rows)
    presets = sorted({p for r in rows.values() for p in r})
    n_bars = len(presets) * len(NOISE_METRICS)
    width = 0.8 / max(n_bars, 1)
    for k, (preset, metric) in enumerate((p, m) for p in presets for m in NOISE_METRICS):
        vals = [rows[n].get(preset, {}).get(metric) for n in noises]
        xs = np.arange(len(noises)) + (k - (n_bars - 1) / 2) * width
        heights = [np.nan if v is None else v for v in vals]
        ax.bar(xs, heights, width, label=f"{preset} {metric}")
    ax.set_xticks(range(len(noises)), noises)
    ax.set_ylim(0.0, 1.05)
    ax.set_xlabel("noise level")
    ax.set_title("accident precision / recall / F1 per noise level", fontsize=9)
    ax.legend(fontsize=6, ncols=max(1, len(presets)))
    return fig


def pr_points(rows: Mapping[str, Mapping[str, float | None]], title: str) -> Figure:
    """One point per type at its (recall, precision), from aggregate metrics only."""
    fig = new_figure(HEIGHT_IN, HEIGHT_IN * 1.4)
    ax = fig.subplots()
    for typ, r in rows.items():
        if r.get("recall") is None or r.get("precision") is None:
            continue
        ax.plot(r["recall"], r["precision"], "o", color=event_colour(typ.split(" ")[-1]))
        ax.annotate(
            typ,
            (r["recall"], r["precision"]),
            fontsize=7,
            xytext=(4, 2),
            textcoords="offset points",
        )
    ax.set_xlim(0.0, 1.05)
    ax.set_ylim(0.0, 1.05)
    ax.set_xlabel("recall")
    ax.set_ylabel("precision")
    ax.set_title(title, fontsize=9)
    return fig
