"""A site's traffic statistics and conflicts over a recent window (the service's ``GET
/api/v1/sites/{id}/traffic``): the statistics of ``roadwatch stats`` at the mid-view
cross-section, computed on request from the frame log, and the conflicts its live detector found
and stored (those whose encounters ended by then)."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from roadwatch.service.cameras import window_recording
from roadwatch.service.site import SiteRunner
from roadwatch.traffic.detectors import default_detector, detector_crossings, lane_statistics


def site_traffic(
    site: SiteRunner, last_t: float | None, window_s: float, interval_s: float, limit: int
) -> dict[str, Any]:
    """``{site, start, end, interval_s, section, traffic: [...], conflicts: [...]}`` over the
    ``window_s`` before the site's last accepted frame ``last_t`` (s, data clock; ``start`` the
    first frame the log holds in the window), at most ``limit`` conflicts; NaN values are
    null."""
    out: dict[str, Any] = {"site": site.id, "interval_s": interval_s, "section": "mid"}
    if last_t is None:
        return {**out, "start": None, "end": None, "traffic": [], "conflicts": []}
    start = float(last_t) - window_s
    rec = window_recording(site.store.frames_between(site.id, start, float(last_t)))
    out.update(start=start, end=float(last_t))
    conflicts = site.store.conflicts_between(site.id, start, float(last_t), limit)
    if rec is None:
        return {**out, "traffic": [], "conflicts": conflicts}
    out["start"] = max(start, float(rec.timestamp.min()))  # what the log holds of the window
    lanes = site.spec.lanes
    det = default_detector(lanes)
    rows = lane_statistics(
        detector_crossings(rec, lanes, det),
        lanes,
        interval_s=interval_s,
        t0=math.floor(start / interval_s) * interval_s,
    )
    return {**out, "traffic": [_clean(dataclasses.asdict(r)) for r in rows], "conflicts": conflicts}


def _clean(row: dict[str, Any]) -> dict[str, Any]:
    return {k: None if isinstance(v, float) and not math.isfinite(v) else v for k, v in row.items()}
