"""Write a simulated scenario: ``tracks.parquet``, ``lanes.geojson``, ``truth.jsonl``,
``meta.json`` and, on request, the same recording as TUMTraf OpenLABEL (``openlabel/``, one file
per frame). Every file is written atomically by the contract writers of :mod:`roadwatch.io`.
"""

from __future__ import annotations

from pathlib import Path

from roadwatch.io.events import write_events
from roadwatch.io.lanes import write_lanes
from roadwatch.io.meta import write_meta
from roadwatch.io.scenario_dir import LANES_FILE, META_FILE, TRACKS_FILE, TRUTH_FILE
from roadwatch.io.table import write_table
from roadwatch.sim.simulate import Scenario

#: File names inside the output folder.
OPENLABEL_DIR = "openlabel"


def write_scenario(
    scenario: Scenario, outdir: str | Path, *, openlabel: bool = False
) -> dict[str, Path]:
    """Write the scenario's files into ``outdir`` (created); returns name -> path."""
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {
        "tracks": write_table(scenario.recording, out / TRACKS_FILE),
        "lanes": write_lanes(scenario.lanes, out / LANES_FILE),
        "truth": write_events(out / TRUTH_FILE, scenario.events),
        "meta": write_meta(out / META_FILE, scenario.meta),
    }
    if openlabel:
        from roadwatch.io.openlabel import write_openlabel

        paths["openlabel"] = write_openlabel(
            scenario.recording, out / OPENLABEL_DIR, per_frame=True, events=scenario.events
        )
    return paths
