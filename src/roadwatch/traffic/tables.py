"""The rows of ``roadwatch stats``' two tables (contract section 4), for the CLI, ``batch`` and
the service: traffic per cross-section, lane and interval, and one row per conflict. The
contract's columns come first, roadwatch's own after them."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

from roadwatch.config import Config
from roadwatch.pipeline.batch import usable_rows
from roadwatch.pipeline.stages.conflicts import conflicts
from roadwatch.recording import Recording
from roadwatch.road.lanes import LaneMap
from roadwatch.rules.features import Features
from roadwatch.traffic.conflicts import recording_conflicts
from roadwatch.traffic.detectors import VirtualDetector, detector_crossings, lane_statistics

#: ``traffic.csv``: the contract's columns first, then roadwatch's own.
TRAFFIC_COLUMNS: tuple[str, ...] = (
    "section",
    "lane_id",
    "interval_start",
    "interval_s",
    "vehicles",
    "flow_vph",
    "mean_speed_kmh",
    "heavy_vehicles",
    "space_mean_speed_kmh",
    "density_veh_km",
    "mean_headway_s",
    "v85_kmh",
)
#: ``conflicts.csv``: the contract's columns first, then roadwatch's own.
CONFLICT_COLUMNS: tuple[str, ...] = (
    "type",
    "follower",
    "leader",
    "time",
    "x",
    "y",
    "lane_id",
    "min_ttc_s",
    "pet_s",
    "max_drac_mps2",
    "severity",
    "mttc_s",
    "tet_s",
    "tit_s2",
    "gap_m",
    "closing_mps",
    "start_s",
    "end_s",
)


def traffic_rows(
    rec: Recording,
    lanes: LaneMap,
    sections: Sequence[VirtualDetector],
    interval_s: float,
    cfg: Config,
    t0: float | None = None,
) -> list[dict[str, Any]]:
    """Per cross-section (named by ``VirtualDetector.name``), lane and interval (s): the
    :data:`TRAFFIC_COLUMNS`, from the detections the detector uses (``input.min_score``: a
    tracker's low-score ghosts are not vehicles to count). ``t0`` (s): where the intervals
    start (default: whole multiples of the interval on the data clock)."""
    rec = usable_rows(rec, cfg)
    rows = []
    for sec in sections:
        crossings = detector_crossings(rec, lanes, sec)
        for r in lane_statistics(crossings, lanes, interval_s=interval_s, t0=t0):
            rows.append(
                {
                    "section": sec.name,
                    "lane_id": r.lane_id,
                    "interval_start": r.start_s,
                    "interval_s": interval_s,
                    "vehicles": r.vehicles,
                    "flow_vph": r.flow_veh_h,
                    "mean_speed_kmh": r.time_mean_speed_kmh,
                    "heavy_vehicles": r.heavy_vehicles,
                    "space_mean_speed_kmh": r.space_mean_speed_kmh,
                    "density_veh_km": r.density_veh_km,
                    "mean_headway_s": r.mean_headway_s,
                    "v85_kmh": r.v85_kmh,
                }
            )
    return rows


def conflict_rows(
    rec: Recording, lanes: LaneMap, cfg: Config, features: Features | None = None
) -> list[dict[str, Any]]:
    """One row of :data:`CONFLICT_COLUMNS` per conflict of ``rec`` (``cfg.safety``);
    ``features``: the detector's features of ``rec``'s usable rows where the caller has them
    (:func:`~roadwatch.pipeline.batch.run_stages`), so they are not computed again."""
    found = (
        recording_conflicts(rec, lanes, cfg)
        if features is None
        else conflicts(features, usable_rows(rec, cfg), cfg.safety)
    )
    return [dataclasses.asdict(c) for c in found]
