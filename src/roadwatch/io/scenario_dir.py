"""Read a scenario folder as the simulator writes it: ``tracks.parquet``, ``lanes.geojson``,
``truth.jsonl``, ``meta.json`` (the writer is :func:`roadwatch.sim.export.write_scenario`)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from roadwatch.errors import InputError
from roadwatch.events import Event
from roadwatch.io.events import read_events
from roadwatch.io.lanes import read_lanes
from roadwatch.io.meta import read_meta
from roadwatch.io.table import read_table
from roadwatch.recording import Recording
from roadwatch.road.lanes import LaneMap
from roadwatch.scenario import ScenarioMeta

#: File names inside a scenario folder (the same as ``roadwatch.sim.export``'s).
TRACKS_FILE = "tracks.parquet"
LANES_FILE = "lanes.geojson"
TRUTH_FILE = "truth.jsonl"
META_FILE = "meta.json"
SCENARIO_FILES: tuple[str, ...] = (TRACKS_FILE, LANES_FILE, TRUTH_FILE, META_FILE)


@dataclass(frozen=True)
class ScenarioFiles:
    """The contents of a scenario folder."""

    recording: Recording
    lanes: LaneMap
    truth: tuple[Event, ...]
    meta: ScenarioMeta


def is_scenario_dir(path: str | Path) -> bool:
    """True when ``path`` is a folder holding all four scenario files."""
    p = Path(path)
    return p.is_dir() and all((p / name).is_file() for name in SCENARIO_FILES)


def read_scenario_dir(path: str | Path) -> ScenarioFiles:
    """Read the four files of a scenario folder; a missing or bad one is an :class:`InputError`
    naming it."""
    p = Path(path)
    for name in SCENARIO_FILES:
        if not (p / name).is_file():
            raise InputError("missing scenario file", source=p / name)
    return ScenarioFiles(
        recording=read_table(p / TRACKS_FILE),
        lanes=read_lanes(p / LANES_FILE),
        truth=tuple(read_events(p / TRUTH_FILE)),
        meta=read_meta(p / META_FILE),
    )
