"""Temporal conditions with bounded lookback: "held for at least T seconds" over a key's samples.

A **run** of a key (a track, a road) is a sequence of samples where a predicate holds. The run
continues at a true sample when the previous sample of the key was true and at most ``gap_s``
earlier, or when the predicate was false for at most ``tolerance_s`` (measured from the first
false sample to this true one). A gap of more than ``gap_s`` between two samples of the key
breaks the run, whatever the predicate was on either side of it. A run is **held** from its
first sample at least ``min_s`` after its start.

:func:`runs` computes this for all rows at once (rows sorted by key, time);
:class:`RunState` does the same sample by sample with O(1) state per key, for the stream. Both
compare the same floating-point values, so they agree exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit


@dataclass(frozen=True, eq=False)
class Runs:
    """Per row: ``start`` time of the run the row belongs to (NaN where the predicate is false),
    ``new`` True at a run's first row, ``run`` id (-1 where false; increasing in row order)."""

    start: np.ndarray
    new: np.ndarray
    run: np.ndarray


def runs(
    key: np.ndarray, t: np.ndarray, pred: np.ndarray, gap_s: float, tolerance_s: float
) -> Runs:
    """Runs of ``pred`` for rows sorted by (key, t); see the module docstring. One compiled
    pass over the rows, so only the three output columns are allocated."""
    n = len(t)
    start = np.empty(n)
    new = np.empty(n, dtype=np.bool_)
    run = np.empty(n, dtype=np.int64)
    _runs(
        np.ascontiguousarray(key),
        np.ascontiguousarray(t, dtype=np.float64),
        np.ascontiguousarray(pred, dtype=np.bool_),
        float(gap_s),
        float(tolerance_s),
        start,
        new,
        run,
    )
    return Runs(start=start, new=new, run=run)


@njit(cache=True)
def _runs(key, t, pred, gap_s, tolerance_s, start, new, run):  # pragma: no cover - compiled
    """:func:`runs` row by row. A true row continues the run of the key's previous true row
    when no gap of more than ``gap_s`` lies between them and either it is the next row or it
    comes at most ``tolerance_s`` after the first false row that followed."""
    last_true = -1  # the last true row so far (any key)
    last_stretch = -1  # the stretch of that row
    key_start = 0
    stretch = -1  # stretches: a key's rows with no gap of more than gap_s between them
    run_start = 0  # the row that started the current run
    n_new = 0
    for r in range(len(t)):
        first = r == 0 or key[r] != key[r - 1]
        if first:
            key_start = r
        if first or not (t[r] - t[r - 1] <= gap_s):
            stretch += 1
        cont = False
        if last_true >= key_start and last_stretch == stretch:
            cont = r - last_true == 1 or t[r] - t[last_true + 1] <= tolerance_s
        is_new = pred[r] and not cont
        new[r] = is_new
        if is_new:
            run_start = r
            n_new += 1
        if pred[r]:
            start[r] = t[run_start]
            run[r] = n_new - 1
            last_true = r
            last_stretch = stretch
        else:
            start[r] = np.nan
            run[r] = -1


class RunState:
    """Streaming :func:`runs` for ``n_rules`` predicates at once: per (slot, rule) the last true
    time, the first false time since, and the current run's start. Slots are integer handles
    (tracks or roads); ``gap_s`` and ``tolerance_s`` are one value each or one per rule. The
    state is one (capacity, 4, n_rules) array, so a frame's slots are gathered and stored as
    whole rows."""

    #: Rows of :attr:`state`: last true time, first false time since (NaN: none), run start,
    #: last sample time.
    LAST_TRUE, FIRST_FALSE, START, LAST_SAMPLE = 0, 1, 2, 3

    def __init__(
        self,
        capacity: int,
        gap_s: float | np.ndarray,
        tolerance_s: float | np.ndarray,
        n_rules: int = 1,
    ) -> None:
        def per_rule(v: float | np.ndarray) -> np.ndarray:
            return np.ascontiguousarray(
                np.broadcast_to(np.asarray(v, dtype=np.float64), (n_rules,))
            )

        self.gap_s = per_rule(gap_s)
        self.tolerance_s = per_rule(tolerance_s)
        self.state = self._empty(capacity, n_rules)

    @staticmethod
    def _empty(n: int, n_rules: int) -> np.ndarray:
        out = np.full((n, 4, n_rules), np.nan)
        out[:, RunState.LAST_TRUE] = -np.inf
        out[:, RunState.LAST_SAMPLE] = -np.inf
        return out

    def grow(self, capacity: int) -> None:
        extra = capacity - self.state.shape[0]
        if extra > 0:
            self.state = np.concatenate([self.state, self._empty(extra, self.state.shape[2])])

    def reset(self, slots: np.ndarray) -> None:
        self.state[slots] = self._empty(1, self.state.shape[2])

    def update(
        self, slots: np.ndarray, t: float, pred: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """One sample per (distinct) slot at time ``t``; ``pred`` (n, n_rules). Returns per
        (row, rule) the run start (NaN where false) and whether the row starts a new run."""
        pred = np.ascontiguousarray(pred, dtype=np.bool_).reshape(len(slots), -1)
        start = np.empty(pred.shape)
        new = np.empty(pred.shape, dtype=np.bool_)
        _step(self.state, np.asarray(slots, dtype=np.int64), float(t), pred, self.gap_s,
              self.tolerance_s, start, new)  # fmt: skip
        return start, new

    def continues(self, slots: np.ndarray, t: float, rule: int = 0) -> np.ndarray:
        """Per slot: whether a true sample at ``t`` would continue its run of ``rule`` (as
        :meth:`update` decides it), without changing the state."""
        st = self.state[np.asarray(slots, dtype=np.int64)]
        last_true, first_false, last_sample = st[:, 0, rule], st[:, 1, rule], st[:, 3, rule]
        gap, tol = self.gap_s[rule], self.tolerance_s[rule]
        adjacent = np.isnan(first_false)
        since = np.where(adjacent, t - last_true, t - first_false)
        return (
            (t - last_sample <= gap)
            & np.isfinite(last_true)
            & (since <= np.where(adjacent, gap, tol))
        )


@njit(cache=True)
def _step(state, slots, t, pred, gap_s, tolerance_s, start, new):  # pragma: no cover - compiled
    """:meth:`RunState.update` in one compiled loop over (slot, rule)."""
    for r in range(len(slots)):
        st = state[slots[r]]
        for k in range(pred.shape[1]):
            last_true, first_false = st[0, k], st[1, k]
            if not t - st[3, k] <= gap_s[k]:  # a gap without samples: what ran before is broken
                last_true, first_false = -np.inf, np.nan
            adjacent = np.isnan(first_false)
            since = t - last_true if adjacent else t - first_false
            cont = np.isfinite(last_true) and since <= (gap_s[k] if adjacent else tolerance_s[k])
            p = pred[r, k]
            fresh = p and not cont
            kept = t if fresh else st[2, k]  # a new run starts now, else the old start stays
            start[r, k] = kept if p else np.nan
            new[r, k] = fresh
            if p:
                last_true, first_false = t, np.nan
            elif adjacent:
                first_false = t
            st[0, k], st[1, k], st[2, k], st[3, k] = last_true, first_false, kept, t
