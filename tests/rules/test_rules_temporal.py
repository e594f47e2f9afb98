"""Runs with hold, gap and tolerance: batch and stream agree."""

from __future__ import annotations

import numpy as np
import pytest

from roadwatch.rules.temporal import RunState, runs


def _both(key, t, pred, gap, tol):
    b = runs(key, t, pred, gap, tol)
    keys = np.unique(key)
    st = RunState(len(keys), gap, tol)
    start = np.full(len(t), np.nan)
    new = np.zeros(len(t), dtype=bool)
    order = np.argsort(t, kind="stable")
    for i in order:
        slot = np.array([np.searchsorted(keys, key[i])])
        s, nw = st.update(slot, float(t[i]), np.array([[pred[i]]]))
        start[i], new[i] = s[0, 0], nw[0, 0]
    np.testing.assert_array_equal(start, b.start)
    np.testing.assert_array_equal(new, b.new)
    return b


def test_short_false_spell_is_tolerated_long_one_breaks():
    t = np.arange(12) * 0.1
    pred = np.array([1, 1, 1, 0, 1, 1, 0, 0, 0, 0, 1, 1], dtype=bool)
    b = _both(np.zeros(12, int), t, pred, gap=1.0, tol=0.15)
    # the single false sample (0.3) spans 0.1 s to the next true: tolerated
    assert b.start[5] == 0.0
    # four false samples: from 0.6 to 1.0 is 0.4 s > 0.15: new run at 1.0
    assert b.start[10] == pytest.approx(1.0)
    assert list(b.new.nonzero()[0]) == [0, 10]


def test_zero_tolerance_breaks_on_any_false_sample_and_gap_breaks():
    t = np.array([0.0, 0.1, 0.2, 0.3, 2.0, 2.1])
    pred = np.array([1, 0, 1, 1, 1, 1], dtype=bool)
    b = _both(np.zeros(6, int), t, pred, gap=1.0, tol=0.0)
    assert list(b.start[pred]) == [0.0, 0.2, 0.2, 2.0, 2.0]


def test_keys_are_independent():
    key = np.array([0, 0, 0, 1, 1, 1])
    t = np.array([0.0, 0.1, 0.2, 0.0, 0.1, 0.2])
    pred = np.array([1, 1, 1, 0, 1, 1], dtype=bool)
    b = _both(key, t, pred, gap=1.0, tol=0.5)
    assert list(b.start[pred]) == [0.0, 0.0, 0.0, 0.1, 0.1]


@pytest.mark.parametrize(
    ("t", "pred", "starts"),
    [
        # true at 0.0, 0.2; no sample for 3 s; false at 3.2, true at 3.4 (0.2 s after the first
        # false sample, within the tolerance): the gap breaks the run, a new one starts at 3.4
        ([0.0, 0.2, 3.2, 3.4], [1, 1, 0, 1], [0.0, 0.0, 3.4]),
        # the gap falls inside the false spell (false at 0.3, no sample until 3.3): broken too
        ([0.0, 0.3, 3.3, 3.4], [1, 0, 0, 1], [0.0, 3.4]),
        # without a gap the same spell is tolerated
        ([0.0, 0.2, 0.3, 0.5], [1, 1, 0, 1], [0.0, 0.0, 0.0]),
    ],
)
def test_a_gap_breaks_the_run_whatever_the_samples_around_it(t, pred, starts) -> None:
    pred = np.array(pred, dtype=bool)
    b = _both(np.zeros(len(t), int), np.array(t), pred, gap=1.0, tol=0.5)
    assert list(b.start[pred]) == pytest.approx(starts)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize(("gap", "tol"), [(0.3, 0.0), (1.0, 0.5), (5.0, 3.0)])
def test_random_runs_equal_the_stream(seed: int, gap: float, tol: float) -> None:
    """Random keys, irregular sample spacing (some gaps longer than ``gap``) and predicates:
    the compiled batch pass equals the stream sample by sample, and run ids count the new runs
    in row order."""
    rng = np.random.default_rng(seed)
    n = 300
    key = np.sort(rng.integers(0, 5, n))
    t = np.empty(n)
    for k in np.unique(key):
        rows = key == k
        t[rows] = np.cumsum(rng.choice([0.1, 0.1, 0.2, 0.5, 2.0], rows.sum()))
    pred = rng.random(n) < rng.uniform(0.3, 0.8)
    b = _both(key, t, pred, gap, tol)
    want_run = np.where(pred, np.cumsum(b.new) - 1, -1)
    np.testing.assert_array_equal(b.run, want_run)
