"""Stops continued under a new track id: a standing vehicle whose tracker switched its id.

A tracker that loses a standing vehicle (occlusion, a missed detection, an id switch) often picks
it up again under a new id. Without stitching the stop restarts: its standing time counts from
zero (a breakdown needs ``breakdown.min_s`` under one id) and it raises a second event. Both
drivers use the rule below, with the same values, so they stitch the same tracks.

A new standing run of track ``b`` that starts at time ``t`` **continues** the stop of track
``a`` when

* ``a``'s last sample before ``t`` with a known speed is at ``t_a``, with
  ``0 < t - t_a <= stitch_gap_s``; ``a`` stood there, and has no sample at ``t`` (it is gone,
  not standing beside ``b``);
* ``a``'s position at ``t_a`` is within ``stitch_radius_m`` of ``b``'s at ``t``;
* that last sample of ``a`` has not been continued by another track already.

Several such pairs in one frame are taken greedily by distance (then by the names of ``b`` and
``a``), one successor per lost stop. ``b``'s standing run then starts when ``a``'s did, so a
breakdown counts the whole stop; if ``a`` was at the scene of an accident, so is ``b`` in that
run (a wreck under a new id raises no breakdown), and if ``a`` was one of its vehicles, so is
``b``; ``b``'s stop keeps ``a``'s last explained sample (a queued vehicle under a new id stays
queued, :mod:`roadwatch.rules.standing`); ``b``'s stop events (:data:`STOP_TYPES`) in
that run name both tracks and carry ``details["continues"]`` (``a``) and
``details["stop_start_s"]``; and :func:`merge_continued` joins each with ``a``'s event of the
same type in the same stop, so a stop under two ids is one event.

Within one track, a stop survives a gap of up to ``stitch_gap_s`` without samples: the standing
run and the runs of the stop events break only at a longer gap (other runs at
``kinematics.max_gap_s``). ``stitch_radius_m = 0`` turns both off.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from roadwatch.config import Config, StandingConfig
from roadwatch.events import Event
from roadwatch.recording import Recording
from roadwatch.rules.temporal import Runs

#: The event types of a stop, which a continued stop carries over.
STOP_TYPES = frozenset({"standing_vehicle", "standing_shoulder", "breakdown"})
#: The event types :func:`merge_continued` joins: stops, and wrong-way drivers continued under
#: a new id (:mod:`roadwatch.pipeline.stages.wrong_way`).
CONTINUED_TYPES = STOP_TYPES | {"wrong_way"}
#: The standing types :func:`merge_continued` rejoins across an interrupted stop.
REJOINED_STANDING = frozenset({"standing_vehicle", "standing_shoulder"})


def stop_gap_s(cfg: Config) -> float:
    """The gap without samples (s) that a stop survives within one track: ``stitch_gap_s`` when
    stitching is on (and longer than ``kinematics.max_gap_s``), else ``max_gap_s``."""
    gap = cfg.kinematics.max_gap_s
    st = cfg.standing
    return max(gap, st.stitch_gap_s) if st.stitch_radius_m > 0 else gap


def assign_stitches(
    q_names: Sequence[str],
    q_xy: np.ndarray,
    c_names: Sequence[str],
    c_xy: np.ndarray,
    radius_m: float,
) -> list[tuple[int, int]]:
    """One frame's stitches: new standing runs ``q`` (names, positions ``(n, 2)`` m) against the
    lost stops ``c`` that qualify in time (see the module docstring); pairs within ``radius_m``,
    greedily by (distance, q name, c name), each q and c used once. Returns (q index, c index)."""
    if not len(q_names) or not len(c_names) or radius_m <= 0:
        return []
    q = np.asarray(q_xy, dtype=np.float64).reshape(-1, 2)
    c = np.asarray(c_xy, dtype=np.float64).reshape(-1, 2)
    d = np.hypot(q[:, None, 0] - c[None, :, 0], q[:, None, 1] - c[None, :, 1])
    qi, ci = np.nonzero(d <= radius_m)
    order = sorted(
        zip(d[qi, ci].tolist(), qi.tolist(), ci.tolist(), strict=True),
        key=lambda p: (p[0], q_names[p[1]], c_names[p[2]]),
    )
    used_q: set[int] = set()
    used_c: set[int] = set()
    out = []
    for _, i, j in order:
        if i not in used_q and j not in used_c:
            used_q.add(i)
            used_c.add(j)
            out.append((i, j))
    return out


def stitch_batch(
    rec: Recording,
    fi: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    speed: np.ndarray,
    stand: np.ndarray,
    rn: Runs,
    in_accident: np.ndarray,
    participant: np.ndarray,
    last_explained: np.ndarray,
    cfg: StandingConfig,
    wrong_way: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The batch driver's stitches over a whole recording (rows sorted by track, time; ``fi``
    frame index per row, ``x, y`` m the filtered positions, ``speed`` m/s (NaN: not known yet),
    ``stand`` and its runs ``rn``, ``in_accident`` the rows at an accident's scene,
    ``participant`` the rows of an accident's vehicles, ``last_explained`` the time of the
    stop's last explained sample so far, s).
    Returns per row: the standing-run start
    with continued stops starting where their predecessor's did (s, NaN outside runs); the
    predecessor's track code in a continued run (-1 elsewhere); ``in_accident`` and
    ``participant`` extended to the continued runs of vehicles that were at an accident's scene
    / one of its vehicles (a wreck under a new id is still the accident's, not a breakdown);
    and ``last_explained`` carried over to the continued runs; and ``wrong_way`` (the rows of a
    vehicle caught driving the wrong way; none if not given) extended the same way. Loops over
    the frames where a standing run starts."""
    start = rn.start.copy()
    link = np.full(len(start), -1, dtype=np.int64)
    wreck = in_accident.copy()
    part = participant.copy()
    expl = last_explained.copy()
    ww = np.zeros(len(start), dtype=bool) if wrong_way is None else wrong_way.copy()
    new_rows = np.flatnonzero(rn.new)
    if cfg.stitch_radius_m <= 0 or not len(new_rows):
        return start, link, wreck, part, expl, ww
    ft, order, off = rec.frame_times, rec.frame_order, rec.frame_offsets
    key, names = rec.track, rec.track_names
    t = ft[fi]
    gap = cfg.stitch_gap_s
    # last row of every standing run (run ids increase with the row)
    true_rows = np.flatnonzero(rn.run >= 0)
    last_of_run = true_rows[np.r_[rn.run[true_rows][1:] != rn.run[true_rows][:-1], True]]
    claimed = np.zeros(len(start), dtype=bool)
    by_frame = new_rows[np.argsort(fi[new_rows], kind="stable")]
    bounds = np.flatnonzero(np.r_[True, np.diff(fi[by_frame]) != 0, True])
    for g in range(len(bounds) - 1):
        q = by_frame[bounds[g] : bounds[g + 1]]
        k = int(fi[q[0]])
        k0 = int(np.searchsorted(ft, ft[k] - 2.0 * gap, side="left"))
        window = order[off[k0] : off[k]][::-1]  # the frames before, latest first
        window = window[np.isfinite(speed[window])]  # samples that tell standing from moving
        if not len(window):
            continue
        _, first = np.unique(key[window], return_index=True)
        last = window[first]  # every track's last row before frame k
        present = np.isin(key[last], key[order[off[k] : off[k + 1]]])
        ok = (ft[k] - t[last] <= gap) & stand[last] & ~claimed[last] & ~present
        c = last[ok]
        pairs = assign_stitches(
            names[key[q]].tolist(),
            np.column_stack([x[q], y[q]]),
            names[key[c]].tolist(),
            np.column_stack([x[c], y[c]]),
            cfg.stitch_radius_m,
        )
        for i, j in pairs:
            b, a = int(q[i]), int(c[j])
            claimed[a] = True
            rows = np.arange(b, last_of_run[rn.run[b]] + 1)
            rows = rows[rn.run[rows] == rn.run[b]]
            start[rows] = start[a]
            link[rows] = key[a]
            wreck[rows] |= wreck[a]
            part[rows] |= part[a]
            expl[rows] = np.maximum(expl[rows], expl[a])
            ww[rows] |= ww[a]
    return start, link, wreck, part, expl, ww


def stop_event_ids(
    track: str, predecessor: str | None, details: dict, stop_start: float
) -> tuple[list[str], dict]:
    """The track ids and details of a stop event of ``track``: as they are, or, when the stop
    continues ``predecessor``'s, both ids and the details with ``continues`` (the
    predecessor's id) and ``stop_start_s`` (s)."""
    if predecessor is None:
        return [track], details
    extra = {"continues": predecessor, "stop_start_s": float(stop_start)}
    return sorted({track, predecessor}), {**details, **extra}


#: The stream's per-slot stitching state: the slot's last sample with a known speed (time ``t``
#: s, ``stand``ing, position ``x, y`` m, standing-run ``start`` s, at an accident's scene
#: ``acc``, one of its vehicles ``part``, the stop's last explained sample ``expl`` s,
#: ``claimed`` by a successor already) and whether its current standing run continues a stop at
#: an accident's scene (``wreck``) or of one of its vehicles (``part_run``); ``ww``: the sample's
#: vehicle was caught driving the wrong way, ``ww_run``: the current run continues such a stop.
STOP_STATE = np.dtype(
    [("t", "f8"), ("stand", "?"), ("x", "f8"), ("y", "f8"), ("start", "f8"), ("acc", "?"),
     ("part", "?"), ("expl", "f8"), ("claimed", "?"), ("wreck", "?"), ("part_run", "?"),
     ("ww", "?"), ("ww_run", "?")]
)  # fmt: skip


def stop_state(n: int) -> np.ndarray:
    """``n`` empty :data:`STOP_STATE` records (never seen)."""
    out = np.zeros(n, dtype=STOP_STATE)
    out["t"] = -np.inf
    out["x"] = out["y"] = out["start"] = np.nan
    out["expl"] = -np.inf
    return out


def merge_continued(
    events: Sequence[Event],
    rejoin_s: float = 0.0,
    radius_m: float = 0.0,
    standing_rejoin_s: float = 0.0,
) -> list[Event]:
    """One event per stop. Joins every stop event that continues another track's stop
    (``details["continues"]``) with that track's event of the same type in the same stop (it
    ended at or after the stop's start), so chains of id switches become one event; joins a
    breakdown with an earlier one of a shared track that has the same start (the same stop: a
    breakdown starts when its stop did, and its condition may lapse and hold again within the
    stop) or had not ended when it started (a vehicle has one breakdown at a time); and joins a breakdown that starts at most ``rejoin_s`` after an earlier breakdown
    ended, within ``radius_m`` of its place (the same broken-down vehicle, lost for longer than
    a stitch bridges: a live consumer sees it raised again); and joins a standing event that
    starts at most ``standing_rejoin_s`` after an earlier one of the same type and a shared track
    ended, within ``radius_m`` of its place (the same stop, broken by noisy speeds). The joined event keeps the first
    one's place, lane and details, spans both in time and names all tracks. Other events pass
    unchanged; the order of the input is kept (joined events at the place of the first)."""
    out: list[Event | None] = list(events)
    # the stop events of each (type, track) in ``out``, in the order they were raised
    by_track: dict[tuple[str, str], list[int]] = {}
    order = sorted(
        range(len(events)), key=lambda i: (events[i].detected_time or events[i].start_time, i)
    )
    for i in order:
        ev = events[i]  # each event is visited once, before anything joins it
        if ev.type not in CONTINUED_TYPES:
            continue
        target = _stop_of(ev, out, by_track, rejoin_s, radius_m, standing_rejoin_s)
        if target is None:
            target = i
        else:
            first = out[target]
            assert first is not None  # _stop_of finds a standing event
            out[target] = _join(first, ev)
            out[i] = None
        for tr in ev.track_ids:
            by_track.setdefault((ev.type, tr), []).append(target)
    return [e for e in out if e is not None]


def _stop_of(
    ev: Event,
    out: list[Event | None],
    by_track: dict[tuple[str, str], list[int]],
    rejoin_s: float,
    radius_m: float,
    standing_rejoin_s: float = 0.0,
) -> int | None:
    """Index in ``out`` of the earlier event of ``ev``'s stop (see :func:`merge_continued`)."""
    pred = ev.details.get("continues")
    if pred is not None and ev.type == "wrong_way":  # the driver's latest wrong-way event
        for j in reversed(by_track.get((ev.type, str(pred)), [])):
            if out[j] is not None:
                return j
        return None
    if pred is not None:
        since = float(ev.details.get("stop_start_s", ev.start_time))
        for j in reversed(by_track.get((ev.type, str(pred)), [])):
            prev = out[j]
            if prev is not None and since <= prev.end_time <= ev.end_time:
                return j
    if ev.type == "breakdown":
        for tr in ev.track_ids:
            for j in by_track.get((ev.type, tr), []):
                prev = out[j]
                # the same start: the same stop; or still going on: one vehicle, one breakdown
                if prev is not None and prev.start_time <= ev.start_time <= prev.end_time:
                    return j
        if rejoin_s > 0 and radius_m > 0:
            for (typ, _), js in by_track.items():
                for j in js:
                    prev = out[j]
                    if (
                        typ == "breakdown"
                        and prev is not None
                        and 0.0 <= ev.start_time - prev.end_time <= rejoin_s
                        and (prev.x - ev.x) ** 2 + (prev.y - ev.y) ** 2 <= radius_m**2
                    ):
                        return j
    if ev.type in REJOINED_STANDING and standing_rejoin_s > 0 and radius_m > 0:
        for tr in ev.track_ids:
            for j in reversed(by_track.get((ev.type, tr), [])):
                prev = out[j]
                if (
                    prev is not None
                    and 0.0 <= ev.start_time - prev.end_time <= standing_rejoin_s
                    and (prev.x - ev.x) ** 2 + (prev.y - ev.y) ** 2 <= radius_m**2
                ):
                    return j
    return None


def _join(first: Event, later: Event) -> Event:
    end = max(first.end_time, later.end_time)
    details = dict(first.details)
    if "duration_s" in details:
        details["duration_s"] = round(end - first.start_time, 3)
    detected = [d for d in (first.detected_time, later.detected_time) if d is not None]
    return replace(
        first,
        track_ids=tuple(sorted(set(first.track_ids) | set(later.track_ids))),
        end_time=end,
        detected_time=min(detected) if detected else None,
        details=details,
    )
