"""Time the scenario simulator: a 10-minute scenario at 10 and 25 Hz, SUMO run vs the rest.

Run: ``.venv/bin/python benchmarks/simulate.py [KIND] [DURATION_S]`` (needs ``roadwatch[sim]``).
Prints wall-clock seconds per stage and the ratio of simulated to wall-clock time.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

from roadwatch.sim.export import write_scenario
from roadwatch.sim.noise import apply_noise
from roadwatch.sim.run import run_plan
from roadwatch.sim.scenarios import plan_scenario
from roadwatch.sim.tracks import sim_tracks
from roadwatch.sim.truth import build_truth


def main() -> None:
    kind = sys.argv[1] if len(sys.argv) > 1 else "rear_end"
    duration = float(sys.argv[2]) if len(sys.argv) > 2 else 600.0
    from roadwatch.sim.simulate import simulate

    for hz in (10, 25):
        plan = plan_scenario(kind, 1, duration, hz)
        t0 = time.perf_counter()
        out = run_plan(plan)
        t1 = time.perf_counter()
        tracks = sim_tracks(out.fcd, plan, out.log["collisions"])
        build_truth(plan, tracks, out.log)
        clean = tracks.to_recording()
        t2 = time.perf_counter()
        apply_noise(clean, "heavy", 1)
        t3 = time.perf_counter()
        sc = simulate(kind, 1, duration, hz, "moderate")
        with tempfile.TemporaryDirectory() as tmp:
            t4 = time.perf_counter()
            write_scenario(sc, Path(tmp))
            t5 = time.perf_counter()
        total = (t1 - t0) + (t2 - t1) + (t5 - t4)
        print(
            f"{kind} {duration:g} s at {hz} Hz: SUMO {t1 - t0:.1f} s ({out.fcd.num_rows:,} FCD rows), "
            f"tracks+truth {t2 - t1:.2f} s, heavy noise {t3 - t2:.2f} s, write {t5 - t4:.2f} s; "
            f"{clean.n_rows:,} detections in the FOV; simulated/wall = {duration / total:.1f}x"
        )


if __name__ == "__main__":
    main()
