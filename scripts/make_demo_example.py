"""Make the bundled demo recording ``src/roadwatch/examples/demo/`` (``roadwatch demo`` runs on it).

A ``crash_and_breakdown`` scenario of the simulator (SUMO, the ``sim`` extra): a vehicle breaks
down on the hard shoulder early, a rear-end crash happens in a driving lane later, ordinary
traffic around. Fixed seed, moderate perception noise, 10 Hz, 170 s. The same command always
writes byte-identical files::

    .venv/bin/python scripts/make_demo_example.py [--seed 3] [--out src/roadwatch/examples/demo]
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np
import pyarrow as pa

from roadwatch.recording import Recording
from roadwatch.sim.export import write_scenario
from roadwatch.sim.simulate import Scenario, simulate

KIND = "crash_and_breakdown"
#: The seed of the bundled example (chosen so that the ``default`` preset finds the accident and
#: the breakdown and raises no false accident; see docs/simulation.md).
SEED = 3
DURATION_S = 170.0
RATE_HZ = 10
NOISE = "moderate"
#: Decimals the bundled table keeps per column (a sensor's output precision: 1 cm, 1 cm/s,
#: 0.001 rad, 0.001 score; far below the noise). Rounded values repeat, so Parquet's dictionary
#: encoding stores the table in about a tenth of the space of full float64 noise.
DECIMALS: dict[str, int] = {
    "x": 2,
    "y": 2,
    "z": 2,
    "yaw": 3,
    "length": 2,
    "width": 2,
    "height": 2,
    "vx": 2,
    "vy": 2,
    "score": 3,
}
OUT = Path(__file__).resolve().parents[1] / "src" / "roadwatch" / "examples" / "demo"

README = """# Bundled demo recording (synthetic)

This recording is **synthetic**: it was simulated with roadwatch's own SUMO scenario generator
(`roadwatch.sim`, Eclipse SUMO 1.28), not measured on a real road. `roadwatch demo` runs the
detector on it and scores the result against `truth.jsonl`.

What happens: a straight 3-lane motorway with a hard shoulder, seen over 400 m (x = 1000..1400 m).
A vehicle breaks down on the hard shoulder early in the recording and stands there until the end;
later a leader brakes abruptly in a driving lane and its follower crashes into it (rear-end); both
wrecks stand afterwards while ordinary traffic passes or queues behind them.

| | |
|---|---|
| scenario kind | `{kind}` (docs/simulation.md) |
| seed | {seed} |
| length, rate | {duration:g} s at {hz} Hz |
| perception noise | `{noise}` |
| detections, tracks | {rows:,}, {tracks} |
| truth | {truth} |

Files: `tracks.parquet` (the trajectory table; positions and sizes rounded to 1 cm, speeds to
1 cm/s, yaw to 0.001 rad, scores to 0.001 to keep the file small), `lanes.geojson` (the lane map), `truth.jsonl`
(what really happened), `meta.json` (kind, seed, absent types, counts).

Remake it (byte-identical; needs `pip install 'roadwatch[sim]'`):

    python scripts/make_demo_example.py --seed {seed}

(the same as `roadwatch simulate DIR --kind {kind} --seed {seed} --duration {duration:g}
--hz {hz} --noise {noise}`, with the table rounded as above).
"""


def rounded(scenario: Scenario) -> Scenario:
    """The scenario with its recording's columns rounded to :data:`DECIMALS`."""
    table = scenario.recording.to_arrow()
    for name, digits in DECIMALS.items():
        if name in table.column_names:
            i = table.column_names.index(name)
            col = np.round(table.column(name).to_numpy(zero_copy_only=False), digits)
            table = table.set_column(i, name, pa.array(col, pa.float64(), from_pandas=True))
    rec = Recording.from_arrow(table, source=scenario.recording.source)
    return dataclasses.replace(scenario, recording=rec)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=SEED)
    ap.add_argument("--out", type=Path, default=OUT)
    a = ap.parse_args()
    scenario = simulate(KIND, seed=a.seed, duration_s=DURATION_S, rate_hz=RATE_HZ, noise=NOISE)
    scenario = rounded(scenario)
    paths = write_scenario(scenario, a.out)
    truth = ", ".join(
        f"{e.type} {e.start_time:.1f}-{e.end_time:.1f} s (lane {e.lane_id})"
        for e in scenario.events
    )
    rec = scenario.recording
    (a.out / "README.md").write_text(
        README.format(
            kind=KIND,
            seed=a.seed,
            duration=DURATION_S,
            hz=RATE_HZ,
            noise=NOISE,
            rows=rec.n_rows,
            tracks=rec.n_tracks,
            truth=truth,
        )
    )
    size = sum(p.stat().st_size for p in a.out.iterdir() if p.is_file())
    print(f"wrote {a.out} ({size / 1e6:.2f} MB): {', '.join(sorted(paths))}, README.md; {truth}")


if __name__ == "__main__":
    main()
