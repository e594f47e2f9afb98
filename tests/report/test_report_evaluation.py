from __future__ import annotations

import numpy as np
import pytest

from roadwatch.events import Event
from roadwatch.report.evaluation import (
    NONE_LABEL,
    confusion_matrix,
    delay_histogram,
    match_delays,
    noise_bars,
    pr_curve_data,
    pr_curves,
    type_confusion,
)


def ev(typ, t, x, conf=None, det=None):
    return Event(
        type=typ,
        track_ids=("1",),
        start_time=t,
        end_time=t + 5.0,
        x=x,
        y=0.0,
        detected_time=det,
        confidence=conf,
    )


@pytest.fixture
def three_accidents():
    return [ev("accident", 100.0 * k, 1000.0 * k) for k in range(3)]


def test_pr_curve_by_hand(three_accidents):
    # ranked 0.9 (hit 0), 0.8 (miss), 0.7 (hit 1), 0.6 (miss); truth 2 never found
    pred = [
        ev("accident", 0.0, 0.0, 0.9),
        ev("accident", 500.0, 5000.0, 0.8),
        ev("accident", 100.0, 1000.0, 0.7),
        ev("accident", 600.0, 6000.0, 0.6),
    ]
    (c,) = pr_curve_data(pred, three_accidents)
    assert c.n_truth == 3
    assert c.precision == pytest.approx([1.0, 0.5, 2 / 3, 0.5])
    assert c.recall == pytest.approx([1 / 3, 1 / 3, 2 / 3, 2 / 3])
    ax = pr_curves([c]).axes[0]
    assert ax.get_xlim() == pytest.approx((0.0, 1.02))
    end = next(ln for ln in ax.lines if len(ln.get_xdata()) == 1)
    assert (end.get_xdata()[0], end.get_ydata()[0]) == pytest.approx((2 / 3, 0.5))


def test_delays_and_their_histogram(three_accidents):
    pred = [ev("accident", 0.0, 0.0, det=1.2), ev("accident", 100.0, 1000.0, det=102.6)]
    d = match_delays(pred, three_accidents)
    assert d["accident"] == pytest.approx([1.2, 2.6])
    ax = delay_histogram(d, bin_s=0.5).axes[0]
    bars = [(p.get_x(), p.get_height()) for p in ax.patches if p.get_height() > 0]
    assert bars == [(pytest.approx(1.0), 1.0), (pytest.approx(2.5), 1.0)]


def test_confusion_of_types():
    truth = [ev("breakdown", 0.0, 0.0), ev("accident", 100.0, 1000.0)]
    pred = [ev("standing_shoulder", 1.0, 5.0), ev("speeding", 300.0, 3000.0)]
    labels, c = confusion_matrix(pred, truth)
    assert labels == ["accident", "standing_shoulder", "breakdown", "speeding", NONE_LABEL]
    at = {(labels[i], labels[j]): int(v) for (i, j), v in np.ndenumerate(c) if v}
    assert at == {
        ("breakdown", "standing_shoulder"): 1,
        ("accident", NONE_LABEL): 1,
        (NONE_LABEL, "speeding"): 1,
    }
    ax = type_confusion(labels, c).axes[0]
    assert sorted(t.get_text() for t in ax.texts) == ["1", "1", "1"]


def test_noise_bars_heights():
    rows = {
        "low": {"default": {"precision": 1.0, "recall": 0.5, "f1": 2 / 3}},
        "high": {"default": {"precision": 0.25, "recall": None, "f1": 0.1}},
    }
    ax = noise_bars(rows).axes[0]
    h = [p.get_height() for p in ax.patches]
    # bars by (preset, metric), each over the noise levels in order
    assert h[:2] == [1.0, 0.25] and np.isnan(h[3]) and h[2] == 0.5 and h[4:] == [2 / 3, 0.1]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["low", "high"]
