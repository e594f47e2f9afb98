"""Surrogate safety measures, the arithmetic both drivers share: TTC, DRAC, MTTC, the smoothed gap
and closing speed, the reductions of an encounter (minimum TTC, maximum DRAC, TET, TIT), the
PET crossing time, and a conflict's type and severity (FHWA SSAM's definitions; docs/safety.md).

The batch driver (:func:`roadwatch.pipeline.stages.conflicts.batch`) applies them to every
encounter of a recording at once, the live one
(:class:`roadwatch.pipeline.stages.conflicts.Live`) to the open encounters of each frame.

Units: s, m, m/s, m/s2; angles in degrees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, vectorize

from roadwatch.config import SafetyConfig

#: Conflict types (SSAM).
CONFLICT_TYPES: tuple[str, ...] = ("rear_end", "lane_change", "crossing")
#: Severity classes, mildest first.
SEVERITIES: tuple[str, ...] = ("low", "medium", "high")
#: Relative accelerations (m/s2) below this count as none in the MTTC.
_DA_EPS = 1e-6
#: Added to half the smoothing window (s): samples exactly that far apart are in it.
WINDOW_EPS_S = 1e-9
#: Closing speeds (m/s) at or below this are none, whatever ``min_closing_mps`` says.
_TINY = float(np.finfo(np.float64).tiny)


@dataclass(frozen=True, kw_only=True)
class Conflict:
    """One conflict (one pair and encounter). ``time`` s, ``x, y`` m (midway between the two
    vehicles at the minimum TTC), ``lane_id`` the follower's lane there; ``start_s`` /
    ``end_s`` the encounter's first and last frame; ``pet_s``, ``mttc_s`` NaN where not
    defined; ``tet_s`` s, ``tit_s2`` s2; ``gap_m`` and ``closing_mps`` at the minimum TTC, smoothed
    as the TTC is (``min_ttc_s`` = ``gap_m / closing_mps`` while closing)."""

    type: str
    severity: str
    follower: str
    leader: str
    time: float
    x: float
    y: float
    lane_id: str
    min_ttc_s: float
    pet_s: float
    max_drac_mps2: float
    mttc_s: float
    tet_s: float
    tit_s2: float
    gap_m: float
    closing_mps: float
    start_s: float
    end_s: float


@njit(cache=True)
def drac_1(gap_m: float, closing_mps: float) -> float:  # pragma: no cover - compiled
    """Deceleration rate to avoid the crash, m/s2: ``closing**2 / (2 gap)`` while closing with a
    positive gap, 0 when not closing, +inf once the boxes touch while closing."""
    if not (closing_mps > 0.0 and np.isfinite(gap_m)):
        return 0.0
    return closing_mps * closing_mps / (2.0 * gap_m) if gap_m > 0.0 else np.inf


@njit(cache=True)
def mttc_1(gap_m: float, closing_mps: float, rel_accel_mps2: float) -> float:  # pragma: no cover
    """Modified TTC, s: the smallest positive ``t`` with ``gap = closing t + 0.5 da t**2``
    (``da`` the follower's acceleration minus the leader's); +inf where the gap never closes,
    0 where it is closed already; with no known ``da`` (NaN) the plain TTC."""
    g, dv, da = gap_m, closing_mps, rel_accel_mps2
    if not (np.isfinite(g) and np.isfinite(dv)):
        return np.inf
    if g <= 0.0:
        return 0.0
    if np.isnan(da):
        da = 0.0
    if abs(da) < _DA_EPS:
        return g / dv if dv > 0.0 else np.inf
    disc = dv * dv + 2.0 * da * g
    if disc < 0.0:
        return np.inf
    root = np.sqrt(disc)
    best = np.inf
    for r in ((-dv + root) / da, (-dv - root) / da):
        if 0.0 < r < best:
            best = r
    return best


@vectorize(["float64(float64, float64)"], cache=True)
def drac(gap_m: float, closing_mps: float) -> float:  # pragma: no cover - compiled
    """:func:`drac_1` over arrays."""
    return drac_1(gap_m, closing_mps)


@vectorize(["float64(float64, float64, float64)"], cache=True)
def mttc(gap_m: float, closing_mps: float, rel_accel_mps2: float) -> float:  # pragma: no cover
    """:func:`mttc_1` over arrays."""
    return mttc_1(gap_m, closing_mps, rel_accel_mps2)


@njit(cache=True)
def frame_measures_1(
    gap_m: float, closing_mps: float, rel_accel_mps2: float, min_closing_mps: float
) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """One frame of an encounter, from its smoothed gap and closing speed: TTC (s; +inf unless
    closing at ``min_closing_mps`` with a known gap, 0 once the gap is closed), DRAC (m/s2) and
    MTTC (s)."""
    if not (closing_mps >= max(min_closing_mps, _TINY) and np.isfinite(gap_m)):
        return np.inf, 0.0, np.inf
    ttc = max(gap_m, 0.0) / closing_mps
    return ttc, drac_1(gap_m, closing_mps), mttc_1(gap_m, closing_mps, rel_accel_mps2)


@njit(cache=True)
def frame_measures(
    gap_m: np.ndarray, closing_mps: np.ndarray, rel_accel_mps2: np.ndarray, min_closing_mps: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """:func:`frame_measures_1` per row: TTC, DRAC, MTTC arrays."""
    n = len(gap_m)
    ttc, dr, mt = np.empty(n), np.empty(n), np.empty(n)
    for i in range(n):
        ttc[i], dr[i], mt[i] = frame_measures_1(
            gap_m[i], closing_mps[i], rel_accel_mps2[i], min_closing_mps
        )
    return ttc, dr, mt


@njit(cache=True)
def line_at(tl: np.ndarray, v: np.ndarray, tc: float, half: float) -> float:  # pragma: no cover
    """The least-squares line through the finite ``v`` of the samples within ``half`` of ``tc``
    (times ``tl``, in time order), read at ``tc``; the mean where the times do not determine a
    slope, NaN with no finite sample. Both drivers sum the same samples in the same order."""
    n = st = stt = sv = stv = 0.0
    for j in range(len(tl)):
        d = tl[j] - tc
        if abs(d) <= half and np.isfinite(v[j]):
            n += 1.0
            st += d
            stt += d * d
            sv += v[j]
            stv += d * v[j]
    if n == 0.0:
        return np.nan
    den = n * stt - st * st
    slope = (n * stv - st * sv) / den if den > 1e-12 * max(n * stt, 1.0) else 0.0
    return sv / n - slope * st / n


def under_threshold(ttc: np.ndarray, dt: np.ndarray, cfg: SafetyConfig) -> tuple[np.ndarray, ...]:
    """Per frame: its share of TET (s) and TIT (s2): ``dt`` (the time the frame stands for) and
    ``(ttc_max_s - TTC) dt`` while TTC <= ``ttc_max_s``, else 0."""
    under = ttc <= cfg.ttc_max_s
    tet = np.where(under, dt, 0.0)
    tit = np.where(under, cfg.ttc_max_s - np.where(under, ttc, 0.0), 0.0) * dt
    return tet, tit


def crossing_time(t: np.ndarray, pos: np.ndarray, p: float) -> float:
    """The time (s) ``pos`` first reaches ``p``, interpolated between rows (``pos`` made
    non-decreasing first: noise may step it back); NaN if it never does or starts beyond it."""
    pos = np.maximum.accumulate(pos)
    k = int(np.searchsorted(pos, p, side="left"))
    if k == 0 or k >= len(pos):
        return math.nan
    return interpolate_crossing(float(t[k - 1]), float(pos[k - 1]), float(t[k]), float(pos[k]), p)


def interpolate_crossing(t0: float, p0: float, t1: float, p1: float, p: float) -> float:
    """The time (s) between ``t0`` and ``t1`` a position going from ``p0`` to ``p1`` reaches
    ``p`` (linear; ``t1`` where it does not move)."""
    w = (p - p0) / (p1 - p0) if p1 > p0 else 1.0
    return t0 + w * (t1 - t0)


def angle_deg(ux1: np.ndarray, uy1: np.ndarray, ux2: np.ndarray, uy2: np.ndarray) -> np.ndarray:
    """The angle (degrees, 0..180) between two unit headings."""
    dot = ux1 * ux2 + uy1 * uy2
    return np.degrees(np.arccos(np.clip(dot, -1.0, 1.0)))


def is_conflict(min_ttc_s: float, tet_s: float, pet_s: float, cfg: SafetyConfig) -> bool:
    """An encounter is a conflict at min TTC <= ``ttc_max_s`` (held ``min_duration_s``) or PET
    <= ``pet_max_s``."""
    by_ttc = min_ttc_s <= cfg.ttc_max_s and (cfg.min_duration_s <= 0 or tet_s >= cfg.min_duration_s)
    return by_ttc or pet_s <= cfg.pet_max_s


def classify(
    angle: float, lane_change: bool, min_ttc_s: float, max_drac_mps2: float, cfg: SafetyConfig
) -> tuple[str, str]:
    """A conflict's SSAM type and severity class (module docstring of
    :mod:`roadwatch.pipeline.stages.conflicts`)."""
    if angle >= cfg.crossing_angle_deg:
        kind = "crossing"
    elif lane_change or angle >= cfg.lane_change_angle_deg:
        kind = "lane_change"
    else:
        kind = "rear_end"
    if min_ttc_s <= cfg.high_ttc_s or max_drac_mps2 >= cfg.high_drac_mps2:
        severity = "high"
    elif min_ttc_s <= cfg.medium_ttc_s:
        severity = "medium"
    else:
        severity = "low"
    return kind, severity
