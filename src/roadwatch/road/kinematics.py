"""Kinematics per track: velocity, speed and acceleration from positions at irregular timestamps.

The estimator is causal, so the live stream and the batch driver compute the same numbers:

* the track is cut into **segments** at gaps longer than ``max_gap_s`` and at position jumps that
  imply more than ``max_jump_mps`` (ID switches, teleports);
* velocity at a sample is the least-squares slope of ``x(t)``, ``y(t)`` over the samples of the
  current segment within the last ``window_s`` seconds (at most ``max_samples``, the sample
  itself included; at least 2, else NaN);
* acceleration is the least-squares slope of the speed over the last ``accel_window_s``;
* where the input gives ``vx, vy`` (and ``use_given_velocity``) they are used instead.

Both drivers fit each sample with the same compiled kernel (:func:`_fit`), which reads the
sample's window in lag order (lag 0 = the sample itself) and accumulates the sums strictly in
that order, so the results are bit-identical whatever the batch size. Units: s, m, m/s, m/s².
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from roadwatch.config import KinematicsConfig


@njit(cache=True, inline="always")
def _fit(tl, vl, t0, v0, count, window_s, need_finite):  # pragma: no cover - compiled
    """Least-squares line of ``vl - v0`` over ``tl - t0`` for the first ``count`` lags with
    ``tl - t0 >= -window_s`` (and finite values if ``need_finite``): (slope, value at t0);
    NaN for fewer than two lags or no spread in time. ``tl, vl`` are in lag order."""
    n = st = stt = sv = stv = 0.0
    for lag in range(count):
        dt = tl[lag] - t0
        v = vl[lag] - v0
        if dt >= -window_s and not (need_finite and not np.isfinite(v)):
            n += 1.0
            st += dt
            stt += dt * dt
            sv += v
            stv += dt * v
    den = n * stt - st * st
    if n >= 2.0 and den > 0.0:
        b = (n * stv - st * sv) / den
        return b, (sv - b * st) / n
    return np.nan, np.nan


@njit(cache=True)
def _batch_velocity(t, x, y, pos, k, window_s, out):  # pragma: no cover - compiled
    """Per row of a (track, time)-sorted table: vx, vy and the smoothed x, y into ``out`` (4, n);
    ``pos`` = samples before the row in its segment."""
    for i in range(len(t)):
        count = min(pos[i] + 1, k)
        lo = i - count + 1
        tl = t[lo : i + 1][::-1]
        vx, ox = _fit(tl, x[lo : i + 1][::-1], t[i], x[i], count, window_s, False)
        vy, oy = _fit(tl, y[lo : i + 1][::-1], t[i], y[i], count, window_s, False)
        out[0, i] = vx
        out[1, i] = vy
        out[2, i] = x[i] + ox if np.isfinite(ox) else x[i]
        out[3, i] = y[i] + oy if np.isfinite(oy) else y[i]


@njit(cache=True)
def _batch_accel(t, speed, pos, k, window_s, out):  # pragma: no cover - compiled
    for i in range(len(t)):
        count = min(pos[i] + 1, k)
        lo = i - count + 1
        out[i] = _fit(
            t[lo : i + 1][::-1], speed[lo : i + 1][::-1], t[i], speed[i], count, window_s, True
        )[0]


@njit(cache=True)
def _stream_update(
    hist,
    count,
    slots,
    t,
    x,
    y,
    vxg,
    vyg,
    use_given,
    max_gap_s,
    max_jump_mps,
    window_s,
    accel_window_s,
    out,
    brk,
):  # pragma: no cover - compiled
    """One sample per slot: shift the slot's history (time, x, y, speed; lag 0 latest), detect a
    segment break, fit; ``out`` (6, n): smoothed x, y, vx, vy, speed, accel."""
    k = hist.shape[2]
    for r in range(len(slots)):
        h = hist[slots[r]]
        c = count[slots[r]]
        dtp = t[r] - h[0, 0]
        dx = x[r] - h[1, 0]
        dy = y[r] - h[2, 0]
        reach = max_jump_mps * dtp
        b = c == 0 or dtp > max_gap_s or dx * dx + dy * dy > reach * reach
        c = 1 if b else min(c + 1, k)
        for lag in range(k - 1, 0, -1):
            for q in range(4):
                h[q, lag] = h[q, lag - 1]
        h[0, 0] = t[r]
        h[1, 0] = x[r]
        h[2, 0] = y[r]
        vx, ox = _fit(h[0], h[1], t[r], x[r], c, window_s, False)
        vy, oy = _fit(h[0], h[2], t[r], y[r], c, window_s, False)
        if use_given and np.isfinite(vxg[r]) and np.isfinite(vyg[r]):
            vx = vxg[r]
            vy = vyg[r]
        speed = np.sqrt(vx * vx + vy * vy)
        h[3, 0] = speed
        out[0, r] = x[r] + ox if np.isfinite(ox) else x[r]
        out[1, r] = y[r] + oy if np.isfinite(oy) else y[r]
        out[2, r] = vx
        out[3, r] = vy
        out[4, r] = speed
        out[5, r] = _fit(h[0], h[3], t[r], speed, c, accel_window_s, True)[0]
        count[slots[r]] = c
        brk[r] = b


def segment_starts(
    t: np.ndarray, x: np.ndarray, y: np.ndarray, first: np.ndarray, cfg: KinematicsConfig
) -> np.ndarray:
    """True where a row starts a new segment (rows sorted by track, time; ``first`` marks the
    first row of each track): track start, a gap > ``max_gap_s`` or a jump > ``max_jump_mps``."""
    out = first.copy()
    if len(t) > 1:
        dt = t[1:] - t[:-1]
        dx = x[1:] - x[:-1]
        dy = y[1:] - y[:-1]
        reach = cfg.max_jump_mps * dt
        out[1:] |= (dt > cfg.max_gap_s) | (dx * dx + dy * dy > reach * reach)
    return out


@dataclass(frozen=True, eq=False, kw_only=True)
class Kinematics:
    """Per row: velocity ``vx, vy`` (m/s), ``speed`` (m/s), ``accel`` (m/s², along the speed),
    ``segment_start`` (bool); NaN where not estimable (first sample of a segment). ``x, y``:
    the smoothed position (m): the window fit's value at the sample (the raw one where there is
    no fit). ``given``: the velocity is the input's (not estimated from positions)."""

    x: np.ndarray
    y: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    speed: np.ndarray
    accel: np.ndarray
    segment_start: np.ndarray
    given: np.ndarray


def _f64(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64)


def track_kinematics(
    t: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    first: np.ndarray,
    cfg: KinematicsConfig,
    vx_given: np.ndarray | None = None,
    vy_given: np.ndarray | None = None,
) -> Kinematics:
    """Batch kinematics for rows sorted by (track, time); ``first`` marks each track's first row.

    ``t`` s, ``x, y`` m; ``vx_given, vy_given`` m/s with NaN where not given.
    """
    t, x, y = _f64(t), _f64(x), _f64(y)
    n = len(t)
    starts = segment_starts(t, x, y, first, cfg)
    seg_first = np.maximum.accumulate(np.where(starts, np.arange(n), 0))
    pos = np.arange(n) - seg_first  # samples before this one in the segment
    k = cfg.max_samples
    fit = np.empty((4, n))
    _batch_velocity(t, x, y, pos, k, cfg.window_s, fit)
    vx, vy, xs, ys = fit
    given = np.zeros(n, dtype=bool)
    if cfg.use_given_velocity and vx_given is not None and vy_given is not None:
        given = np.isfinite(vx_given) & np.isfinite(vy_given)
        np.copyto(vx, vx_given, where=given)  # in place: no second copy of the columns
        np.copyto(vy, vy_given, where=given)
    speed = np.sqrt(vx * vx + vy * vy)
    accel = np.empty(n)
    _batch_accel(t, speed, pos, k, cfg.accel_window_s, accel)
    return Kinematics(
        x=xs, y=ys, vx=vx, vy=vy, speed=speed, accel=accel, segment_start=starts, given=given
    )


class KinematicsState:
    """Per-track history for the live stream: the last ``max_samples`` samples of each slot.

    Slots are integer handles the stream assigns to tracks; :meth:`reset` frees one. The history
    is one ``(capacity, 4, max_samples)`` array (time, x, y, speed; lag 0 = the latest sample)
    updated in place by one compiled call per frame, which fits each sample with the same kernel
    as the batch, so results equal :func:`track_kinematics` bit for bit.
    """

    def __init__(self, cfg: KinematicsConfig, capacity: int = 64) -> None:
        self.cfg = cfg
        self.hist = self._empty(capacity)
        self.count = np.zeros(capacity, dtype=np.int64)

    def _empty(self, n: int) -> np.ndarray:
        h = np.zeros((n, 4, self.cfg.max_samples))
        h[:, 0] = np.nan
        h[:, 3] = np.nan
        return h

    @property
    def capacity(self) -> int:
        return len(self.count)

    def grow(self, capacity: int) -> None:
        """Enlarge to ``capacity`` slots (new slots empty)."""
        extra = capacity - self.capacity
        if extra <= 0:
            return
        self.hist = np.concatenate([self.hist, self._empty(extra)])
        self.count = np.concatenate([self.count, np.zeros(extra, dtype=np.int64)])

    def reset(self, slots: np.ndarray) -> None:
        """Forget the histories of ``slots``."""
        self.count[slots] = 0
        self.hist[slots] = self._empty(len(slots))

    def update(
        self,
        slots: np.ndarray,
        t: np.ndarray,
        x: np.ndarray,
        y: np.ndarray,
        vx_given: np.ndarray | None = None,
        vy_given: np.ndarray | None = None,
    ) -> Kinematics:
        """Add one sample per slot (distinct slots) and return the kinematics of these samples."""
        cfg = self.cfg
        n = len(slots)
        if cfg.use_given_velocity and vx_given is not None and vy_given is not None:
            use_given = True
            vxg, vyg = _f64(vx_given), _f64(vy_given)
        else:
            use_given = False
            vxg = vyg = np.full(n, np.nan)
        out = np.empty((6, n))
        brk = np.empty(n, dtype=np.bool_)
        _stream_update(
            self.hist, self.count, np.ascontiguousarray(slots, dtype=np.int64), _f64(t),
            _f64(x), _f64(y), vxg, vyg, use_given, cfg.max_gap_s, cfg.max_jump_mps,
            cfg.window_s, cfg.accel_window_s, out, brk,
        )  # fmt: skip
        xs, ys, vx, vy, speed, accel = out
        given = np.isfinite(vxg) & np.isfinite(vyg)
        return Kinematics(
            x=xs, y=ys, vx=vx, vy=vy, speed=speed, accel=accel, segment_start=brk, given=given
        )
