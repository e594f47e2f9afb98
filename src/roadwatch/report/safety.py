"""The report's traffic and safety section: the fundamental diagram per lane, speed profiles
along the road, TTC and PET histograms, the conflict map, and conflicts per million vehicle-km
per lane and hour (hot spots normalised by exposure).

Figures come from :mod:`roadwatch.traffic.detectors` (a cross-section every
:data:`SECTION_SPACING_M` along the longest driving lane, so the diagram has enough points) and
:mod:`roadwatch.traffic.conflicts`. Exposure: the distance the vehicles drove on each lane
(their speed times the frame interval, summed). Units: km/h, veh/h, veh/km, s, m.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence

import numpy as np

from roadwatch.config import Config
from roadwatch.recording import Recording
from roadwatch.report.data import LanePositions
from roadwatch.report.html import Card, FigureItem, Section, Table
from roadwatch.report.style import new_figure
from roadwatch.road.lanes import LaneMap
from roadwatch.rules.ssm import SEVERITIES, Conflict
from roadwatch.traffic.conflicts import recording_conflicts
from roadwatch.traffic.detectors import (
    LaneInterval,
    VirtualDetector,
    detector_crossings,
    lane_statistics,
)

#: m between the cross-sections of the fundamental diagram.
SECTION_SPACING_M = 100.0
#: s: interval of the diagram's points.
DIAGRAM_INTERVAL_S = 60.0
#: m: bins of the speed profile along the lanes.
PROFILE_BIN_M = 25.0
#: s: the TTC histogram's range.
TTC_RANGE_S = 5.0
#: The conflict map keeps metres equal on both axes up to this length-to-width ratio.
MAP_MAX_ASPECT = 8.0
SEVERITY_COLOURS = {"low": "#1f77b4", "medium": "#ff7f0e", "high": "#d62728"}
_KMH = 3.6


def _sections(lanes: LaneMap) -> list[VirtualDetector]:
    driving = [ln for ln in lanes if ln.kind == "driving"] or list(lanes)
    lane = max(driving, key=lambda ln: ln.length)
    n = max(1, int(lane.length // SECTION_SPACING_M))
    out = []
    for k in range(n):
        x, y = lane.point_at((k + 0.5) * lane.length / n)
        out.append(VirtualDetector(f"s{k}", float(x), float(y)))
    return out


def diagram_rows(rec: Recording, lanes: LaneMap) -> list[LaneInterval]:
    """Per cross-section, lane and minute: the points of the fundamental diagram."""
    rows: list[LaneInterval] = []
    for sec in _sections(lanes):
        c = detector_crossings(rec, lanes, sec)
        if len(c):
            rows += lane_statistics(c, lanes, interval_s=DIAGRAM_INTERVAL_S)
    return [r for r in rows if r.vehicles > 0 and math.isfinite(r.density_veh_km)]


def exposure_km(rec: Recording, pos: LanePositions, n_lanes: int) -> np.ndarray:
    """Vehicle-km driven per lane (index = lane; speed x the time to the track's next row)."""
    dt = np.zeros(rec.n_rows)
    same = rec.track[1:] == rec.track[:-1]
    dt[:-1] = np.where(same, np.diff(rec.timestamp), 0.0)
    on = (pos.lane >= 0) & np.isfinite(pos.speed)
    metres = np.bincount(pos.lane[on], weights=(pos.speed * dt)[on], minlength=n_lanes)
    return metres / 1000.0


def hot_spots(
    conflicts: Sequence[Conflict], exposure: np.ndarray, lanes: LaneMap, t0: float
) -> Table:
    """Conflicts per million vehicle-km per lane and hour (hour 0 = the recording's first)."""
    rows = []
    hours = sorted({int((c.time - t0) // 3600) for c in conflicts}) or [0]
    for i, lane_id in enumerate(lanes.lane_ids):
        km = float(exposure[i])
        mine = [c for c in conflicts if c.lane_id == lane_id]
        if not mine and km <= 0:
            continue
        per_hour = Counter(int((c.time - t0) // 3600) for c in mine)
        for h in hours:
            n = per_hour.get(h, 0)
            rate = n / km * 1e6 if km > 0 else math.nan
            rows.append((lane_id, str(h), str(n), f"{km:.2f}", f"{rate:,.0f}"))
    return Table(
        ("lane", "hour", "conflicts", "vehicle-km (whole recording)", "per million veh-km"),
        tuple(rows),
        "conflicts normalised by exposure (the lane's vehicle-km over the recording)",
    )


def _fundamental(rows: list[LaneInterval]) -> FigureItem:
    fig = new_figure(3.0)
    ax_q, ax_v = fig.subplots(1, 2)
    for lane_id in sorted({r.lane_id for r in rows}):
        mine = [r for r in rows if r.lane_id == lane_id]
        k = [r.density_veh_km for r in mine]
        ax_q.scatter(k, [r.flow_veh_h for r in mine], s=10, label=f"lane {lane_id}")
        ax_v.scatter(k, [r.space_mean_speed_kmh for r in mine], s=10, label=f"lane {lane_id}")
    ax_q.set(xlabel="density (veh/km)", ylabel="flow (veh/h)", title="flow-density")
    ax_v.set(xlabel="density (veh/km)", ylabel="space-mean speed (km/h)", title="speed-density")
    if rows:
        ax_q.legend(fontsize=7)
    return FigureItem(
        "fundamental-diagram",
        fig,
        f"one point per cross-section (every {SECTION_SPACING_M:g} m), lane and minute",
    )


def _profile(rec: Recording, lanes: LaneMap, pos: LanePositions) -> FigureItem:
    fig = new_figure(2.6)
    ax = fig.subplots()
    on = (pos.lane >= 0) & np.isfinite(pos.speed)
    for i, lane in enumerate(lanes):
        if lane.kind != "driving":
            continue
        m = on & (pos.lane == i)
        if not m.any():
            continue
        b = np.floor(pos.s[m] / PROFILE_BIN_M).astype(np.int64)
        n = np.bincount(b)
        tot = np.bincount(b, weights=pos.speed[m] * _KMH)
        has = n > 0
        ax.plot(
            (np.flatnonzero(has) + 0.5) * PROFILE_BIN_M,
            tot[has] / n[has],
            label=f"lane {lane.lane_id}",
        )
    ax.set(xlabel="position along the lane (m)", ylabel="mean speed (km/h)")
    ax.legend(fontsize=7)
    return FigureItem("speed-profile", fig, f"mean speed per {PROFILE_BIN_M:g} m along each lane")


def _histograms(conflicts: Sequence[Conflict], cfg: Config) -> FigureItem:
    fig = new_figure(2.6)
    ax_t, ax_p = fig.subplots(1, 2)
    ttc = [c.min_ttc_s for c in conflicts if math.isfinite(c.min_ttc_s)]
    ax_t.hist(ttc, bins=np.linspace(0.0, max(TTC_RANGE_S, cfg.safety.ttc_max_s), 26))
    ax_t.axvline(cfg.safety.ttc_max_s, ls=":", color="grey")
    ax_t.set(xlabel="minimum TTC (s)", ylabel="conflicts", title="TTC")
    pet = [c.pet_s for c in conflicts if math.isfinite(c.pet_s)]
    ax_p.hist(pet, bins=20)
    ax_p.set(xlabel="PET (s)", title="PET (lane changes)")
    return FigureItem("ttc-pet", fig, "the conflicts' minimum TTC and, for lane changes, PET")


def _map(conflicts: Sequence[Conflict], lanes: LaneMap) -> FigureItem:
    fig = new_figure(3.0)
    ax = fig.subplots()
    for lane in lanes:
        ax.plot(lane.xy[:, 0], lane.xy[:, 1], color="#bbbbbb", lw=1.0)
    for sev in SEVERITIES:
        mine = [c for c in conflicts if c.severity == sev]
        if mine:
            ax.scatter([c.x for c in mine], [c.y for c in mine], s=18,
                       color=SEVERITY_COLOURS[sev], label=f"{sev} ({len(mine)})")  # fmt: skip
    ax.set(xlabel="x (m)", ylabel="y (m)")
    x0, y0, x1, y1 = lanes.bounds
    if max(x1 - x0, y1 - y0) < MAP_MAX_ASPECT * max(min(x1 - x0, y1 - y0), 1.0):
        ax.set(aspect="equal", adjustable="datalim")  # a long straight road: stretched across
    if conflicts:
        ax.legend(fontsize=7)
    return FigureItem("conflict-map", fig, "conflicts at their minimum TTC, by severity")


def safety_section(rec: Recording, lanes: LaneMap, cfg: Config, pos: LanePositions) -> Section:
    """The traffic and safety section of a recording's report."""
    found = recording_conflicts(rec, lanes, cfg)
    rows = diagram_rows(rec, lanes)
    exposure = exposure_km(rec, pos, len(lanes))
    by_type = Counter(c.type for c in found)
    card = Card(
        "traffic and conflicts",
        (
            (
                "conflicts",
                f"{len(found)} (TTC <= {cfg.safety.ttc_max_s:g} s or PET <= "
                f"{cfg.safety.pet_max_s:g} s)",
            ),
            ("by type", ", ".join(f"{n} {t}" for t, n in sorted(by_type.items())) or "none"),
            ("vehicle-km", f"{exposure.sum():.1f}"),
        ),
        (hot_spots(found, exposure, lanes, float(rec.timestamp.min())),),
        (
            _fundamental(rows),
            _profile(rec, lanes, pos),
            _histograms(found, cfg),
            _map(found, lanes),
        ),
    )
    return Section("traffic and safety", (card,), "see docs/safety.md for the definitions")
