"""Kinematics per track: velocity, speed and acceleration from positions at irregular timestamps.

The estimator is causal, so the live stream and the batch driver compute the same numbers:

* the track is cut into **segments** at gaps longer than ``max_gap_s`` and at position jumps that
  imply more than ``max_jump_mps`` (ID switches, teleports);
* velocity at a sample is the least-squares slope of ``x(t)``, ``y(t)`` over the samples of the
  current segment within the last ``window_s`` seconds (at most ``max_samples``, the sample
  itself included; at least 2, else NaN);
* acceleration is the least-squares slope of the speed over the last ``accel_window_s``;
* where the input gives ``vx, vy`` (and ``use_given_velocity``) they are used instead.

Both drivers feed :func:`window_slopes` the same lag-major ``(K, n)`` matrices (lag 0 = the sample
itself) and it accumulates the sums strictly in lag order, so the results are bit-identical
whatever the batch size. Units: s, m, m/s, m/s².
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from roadwatch.config import KinematicsConfig

#: Rows per chunk in the batch estimator (bounds the (rows x max_samples) temporaries).
BATCH_CHUNK = 1 << 15
#: Rows up to which :func:`window_slopes` sums with one ``add.reduce`` call.
SMALL_ROWS = 512


def window_slopes(
    dt: np.ndarray, values: tuple[np.ndarray, ...], valid: np.ndarray
) -> tuple[np.ndarray, ...]:
    """Least-squares slopes d(value)/dt per row over the valid lags (see :func:`window_fit`)."""
    return window_fit(dt, values, valid)[0]


def window_fit(
    dt: np.ndarray, values: tuple[np.ndarray, ...], valid: np.ndarray
) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
    """Least-squares lines per row over the valid lags: (slopes, values at lag time 0).

    Lag-major arrays: ``dt`` (K, n): lag time minus the row's time (s, <= 0); ``values``: (K, n)
    arrays, each relative to the row's own value; ``valid`` (K, n) bool. Rows with fewer than two
    valid lags or no spread in time get NaN. Sums are accumulated lag by lag (lag 0 first), so a
    row's result does not depend on the other rows.
    """
    m = len(values)
    k = dt.shape[0]
    stack = np.empty((k, 3 + 2 * m, dt.shape[1]))
    stack[:, 0] = valid
    dtw = np.where(valid, dt, 0.0)
    stack[:, 1] = dtw
    np.multiply(dtw, dtw, out=stack[:, 2])
    for j, v in enumerate(values):
        vw = np.where(valid, v, 0.0)
        stack[:, 3 + 2 * j] = vw
        np.multiply(dtw, vw, out=stack[:, 4 + 2 * j])
    # sequential sums in lag order; both ways add the same numbers in the same order, so the
    # result is bit-identical (one call for small inputs, vector adds for large ones). A
    # reduction over the outer axis adds whole lag rows in order (pairwise summation applies
    # only along the contiguous axis); it is ~10x cheaper than a cumsum over it.
    if stack.shape[2] <= SMALL_ROWS:
        sums = np.add.reduce(stack, axis=0)
    else:
        sums = stack[0].copy()
        for lag in range(1, k):
            sums += stack[lag]
    n, st, stt = sums[0], sums[1], sums[2]
    den = n * stt - st * st
    ok = (n >= 2) & (den > 0)
    safe = np.where(ok, den, 1.0)
    n_safe = np.where(ok, n, 1.0)
    sv, stv = sums[3::2], sums[4::2]  # (m, rows): all values at once
    b = np.where(ok, (n * stv - st * sv) / safe, np.nan)
    at0 = np.where(ok, (sv - b * st) / n_safe, np.nan)
    return tuple(b), tuple(at0)


def _speed(vx: np.ndarray, vy: np.ndarray) -> np.ndarray:
    return np.sqrt(vx * vx + vy * vy)


def _smoothed(raw: np.ndarray, offset: np.ndarray) -> np.ndarray:
    return np.where(np.isfinite(offset), raw + offset, raw)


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


@dataclass(frozen=True, eq=False)
class Kinematics:
    """Per row: velocity ``vx, vy`` (m/s), ``speed`` (m/s), ``accel`` (m/s², along the speed),
    ``segment_start`` (bool); NaN where not estimable (first sample of a segment). ``x, y``:
    the smoothed position (m): the window fit's value at the sample (the raw one where there is
    no fit)."""

    x: np.ndarray
    y: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    speed: np.ndarray
    accel: np.ndarray
    segment_start: np.ndarray


def _lag_matrices(pos: np.ndarray, lo: int, hi: int, k: int) -> tuple[np.ndarray, np.ndarray]:
    """(K, rows) indices of lags 0..k-1 for rows lo..hi-1 and whether each lies in the segment."""
    rows = np.arange(lo, hi)
    lag = np.arange(k)
    idx = rows[None, :] - lag[:, None]
    in_seg = lag[:, None] <= pos[None, lo:hi]
    return np.where(in_seg, idx, rows[None, :]), in_seg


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
    n = len(t)
    starts = segment_starts(t, x, y, first, cfg)
    seg_first = np.maximum.accumulate(np.where(starts, np.arange(n), 0))
    pos = np.arange(n) - seg_first  # samples before this one in the segment
    k = cfg.max_samples
    vx = np.empty(n)
    vy = np.empty(n)
    xs = np.empty(n)
    ys = np.empty(n)
    for lo in range(0, n, BATCH_CHUNK):
        hi = min(lo + BATCH_CHUNK, n)
        idx, in_seg = _lag_matrices(pos, lo, hi, k)
        dt = t[idx] - t[None, lo:hi]
        valid = in_seg & (-dt <= cfg.window_s)
        (sx, sy), (ox, oy) = window_fit(
            dt, (x[idx] - x[None, lo:hi], y[idx] - y[None, lo:hi]), valid
        )
        vx[lo:hi] = sx
        vy[lo:hi] = sy
        xs[lo:hi] = _smoothed(x[lo:hi], ox)
        ys[lo:hi] = _smoothed(y[lo:hi], oy)
    if cfg.use_given_velocity and vx_given is not None and vy_given is not None:
        given = np.isfinite(vx_given) & np.isfinite(vy_given)
        vx = np.where(given, vx_given, vx)
        vy = np.where(given, vy_given, vy)
    speed = _speed(vx, vy)
    accel = np.empty(n)
    for lo in range(0, n, BATCH_CHUNK):
        hi = min(lo + BATCH_CHUNK, n)
        idx, in_seg = _lag_matrices(pos, lo, hi, k)
        dt = t[idx] - t[None, lo:hi]
        sv = speed[idx]
        valid = in_seg & (-dt <= cfg.accel_window_s) & np.isfinite(sv)
        (acc,) = window_slopes(dt, (sv - speed[None, lo:hi],), valid)
        accel[lo:hi] = acc
    return Kinematics(x=xs, y=ys, vx=vx, vy=vy, speed=speed, accel=accel, segment_start=starts)


class KinematicsState:
    """Per-track history for the live stream: the last ``max_samples`` samples of each slot.

    Slots are integer handles the stream assigns to tracks; :meth:`reset` frees one. The history
    is one ``(capacity, 4, max_samples)`` array (time, x, y, speed; lag 0 = the latest sample),
    gathered and stored back in one step per frame; its lag-major views go to the same
    :func:`window_fit` as the batch, so results equal :func:`track_kinematics` bit for bit.
    """

    def __init__(self, cfg: KinematicsConfig, capacity: int = 64) -> None:
        self.cfg = cfg
        self.hist = self._empty(capacity)
        self.count = np.zeros(capacity, dtype=np.int64)
        self._lag = np.arange(cfg.max_samples)[:, None]  # (K, 1) lag numbers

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
        k = cfg.max_samples
        h = self.hist.take(slots, axis=0)  # (n, 4, K) copy
        cnt = self.count[slots]
        # segment break against the previous sample of the slot
        dt_prev = t - h[:, 0, 0]
        dx = x - h[:, 1, 0]
        dy = y - h[:, 2, 0]
        reach = cfg.max_jump_mps * dt_prev
        with np.errstate(invalid="ignore"):
            brk = (cnt == 0) | (dt_prev > cfg.max_gap_s) | (dx * dx + dy * dy > reach * reach)
        cnt = np.where(brk, 1, np.minimum(cnt + 1, k))
        # shift the histories by one lag and put the new sample at lag 0
        h[:, :, 1:] = h[:, :, :-1]
        h[:, 0, 0] = t
        h[:, 1, 0] = x
        h[:, 2, 0] = y
        ht, hx, hy = h[:, 0].T, h[:, 1].T, h[:, 2].T  # lag-major (K, n) views
        in_seg = self._lag < cnt
        dt = np.where(in_seg, ht - t, 0.0)
        valid = in_seg & (dt >= -cfg.window_s)
        (vx, vy), (ox, oy) = window_fit(dt, (hx - x, hy - y), valid)
        if cfg.use_given_velocity and vx_given is not None and vy_given is not None:
            given = np.isfinite(vx_given) & np.isfinite(vy_given)
            vx = np.where(given, vx_given, vx)
            vy = np.where(given, vy_given, vy)
        speed = _speed(vx, vy)
        h[:, 3, 0] = speed
        sv = np.where(in_seg, h[:, 3].T, np.nan)
        valid_a = in_seg & (dt >= -cfg.accel_window_s) & np.isfinite(sv)
        (accel,) = window_slopes(dt, (sv - speed,), valid_a)
        self.hist[slots] = h
        self.count[slots] = cnt
        return Kinematics(
            x=_smoothed(x, ox),
            y=_smoothed(y, oy),
            vx=vx,
            vy=vy,
            speed=speed,
            accel=accel,
            segment_start=brk,
        )
