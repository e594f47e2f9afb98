"""One wrong-way event per wrong-way driver: a new wrong-way event that continues a lost one.

Under heavy noise a tracker loses a wrong-way driver (an id switch, a gap in its track longer
than ``kinematics.max_gap_s``) and picks it up again; the wrong-way rule then raises it a second
time. Both drivers use the rule below, with the same values, so they continue the same events.

A wrong-way event of track ``b`` detected at time ``t`` (its wrong-way run began at ``t0``, its
position at ``t`` is ``p``) **continues** the wrong-way driver of track ``a`` when

* ``a``'s last sample of a wrong-way event before ``t`` is at ``t_a`` with
  ``t - continue_s <= t_a < t``, on lane ``L`` at arc length ``s_a``, offset ``d_a``, speed
  ``v_a``;
* for ``a != b``: ``a`` is not driving the wrong way at ``t`` and was last seen doing so
  before ``b``'s run began (``t_a < t0``: two drivers seen the wrong way at once are two);
  ``a == b`` (the same id after a gap in its track, or after a lapse of the condition) needs
  only the gate below;
* ``p`` lies within ``continue_gate_m + continue_gate_mps * (t - t_a)`` of where ``a`` would be
  now: ``L.point_at(s_a - v_a * (t - t_a), d_a)`` (carried on along its lane against the lane's
  direction of travel at its speed).

The nearest such ``a`` (then the smallest name) is taken. ``b``'s event then carries
``details["continues"]`` (``a``) and :func:`~roadwatch.pipeline.stitch.merge_continued` joins it
with ``a``'s latest wrong-way event: one event listing both ids, ending when the later one does,
with the first one's start, detection, place and details (the first event's delay is unchanged).
The live service joins it the same way (a new version of the same incident). ``continue_s = 0``
turns it off. Memory: one record per track seen driving the wrong way in the last
``continue_s``.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from roadwatch.config import WrongWayConfig
from roadwatch.road.lanes import LaneMap
from roadwatch.rules.features import Features

#: A wrong-way driver's last sample: time (s), lane index, arc length s (m), offset d (m),
#: speed (m/s).
Last = tuple[float, int, float, float, float]


def last_samples(feat: Features, rows: np.ndarray) -> list[Last]:
    """The :data:`Last` records of ``rows`` (samples of open wrong-way events)."""
    fr = feat.frames
    return list(
        zip(
            fr.t[rows].tolist(),
            feat.lane[rows].tolist(),
            feat.s[rows].tolist(),
            feat.d[rows].tolist(),
            fr.speed[rows].tolist(),
            strict=True,
        )
    )


def predecessor(
    name: str,
    t: float,
    t0: float,
    x: float,
    y: float,
    candidates: Iterable[tuple[str, Last]],
    now: frozenset[str] | set[str],
    lanes: LaneMap,
    cfg: WrongWayConfig,
) -> str | None:
    """The track whose wrong-way event the event of ``name`` detected at ``t`` (s, run begun at
    ``t0``, position ``x, y`` m) continues, or None (see the module docstring). ``candidates``:
    per track its last wrong-way sample before ``t``; ``now``: the tracks driving the wrong way
    at ``t``."""
    if cfg.continue_s <= 0:
        return None
    best: tuple[float, str] | None = None
    for a, (ta, lane, s, d, v) in candidates:
        if not (t - cfg.continue_s <= ta < t) or lane < 0 or not np.isfinite(v):
            continue
        if a != name and (a in now or ta >= t0):
            continue
        dt = t - ta
        px, py = lanes.lane(int(lane)).point_at(s - v * dt, d)
        dist = float(np.hypot(x - float(px), y - float(py)))
        if dist <= cfg.continue_gate_m + cfg.continue_gate_mps * dt:
            key = (dist, a)
            if best is None or key < best:
                best = key
    return None if best is None else best[1]


def continued_details(details: dict, pred: str | None) -> dict:
    """The details of a wrong-way event, with ``continues`` when it continues ``pred``'s."""
    return details if pred is None else {**details, "continues": pred}


class LiveDrivers:
    """The stream's memory of wrong-way drivers: per track its last sample of an open wrong-way
    event, forgotten ``continue_s`` after it (bounded by the number of such drivers)."""

    def __init__(self, cfg: WrongWayConfig) -> None:
        self.cfg = cfg
        self.last: dict[str, Last] = {}

    def update(self, t: float, names: list[str], records: list[Last]) -> None:
        """After the frame at ``t`` (s): the wrong-way samples of this frame."""
        self.last.update(zip(names, records, strict=True))
        if self.last:
            limit = t - self.cfg.continue_s
            for a in [a for a, r in self.last.items() if r[0] < limit]:
                del self.last[a]


def batch_candidates(
    names: np.ndarray, t: np.ndarray, rows: np.ndarray, feat: Features, td: float, cs: float
) -> tuple[list[tuple[str, Last]], set[str]]:
    """For an event detected at ``td`` (s): per track its last sample among ``rows`` (the rows
    of wrong-way events, sorted by time; ``names`` and ``t`` per row) before ``td`` and at most
    ``cs`` s before it, and the tracks with such a row at ``td``."""
    lo = np.searchsorted(t[rows], td - cs, side="left")
    hi = np.searchsorted(t[rows], td, side="left")
    end = np.searchsorted(t[rows], td, side="right")
    now = set(names[rows[hi:end]].tolist())
    win = rows[lo:hi][::-1]  # latest first
    if not len(win):
        return [], now
    _, first = np.unique(names[win], return_index=True)
    last = win[np.sort(first)]
    return list(zip(names[last].tolist(), last_samples(feat, last), strict=True)), now
