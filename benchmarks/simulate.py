"""Time the scenario simulator end to end: a 10-minute scenario at 10 and 25 Hz.

Run: ``.venv/bin/python benchmarks/simulate.py [KIND [DURATION_S [RATES [ROAD [SEED]]]]]``
(needs ``roadwatch[sim]``; RATES e.g. ``10,25``; ROAD ``straight`` or ``curved``, the suite's
road variants, drawn from kind and SEED, default 1). Prints wall-clock seconds of the SUMO run and of the
rest (tracks, truth, noise), of writing the files, and the ratio of simulated to wall-clock time.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import roadwatch.sim.simulate as sim
from roadwatch.sim.export import write_scenario
from roadwatch.sim.scenarios import road_for


def main() -> None:
    kind = sys.argv[1] if len(sys.argv) > 1 else "rear_end"
    duration = float(sys.argv[2]) if len(sys.argv) > 2 else 600.0
    rates = [int(r) for r in (sys.argv[3] if len(sys.argv) > 3 else "10,25").split(",")]
    road_name = sys.argv[4] if len(sys.argv) > 4 else "straight"
    seed = int(sys.argv[5]) if len(sys.argv) > 5 else 1
    road = road_for(road_name, kind, seed)
    sumo_s: list[float] = []
    run_plan = sim.run_plan

    def timed_run_plan(plan):  # the SUMO part of simulate(), timed
        t0 = time.perf_counter()
        out = run_plan(plan)
        sumo_s.append(time.perf_counter() - t0)
        return out

    sim.run_plan = timed_run_plan
    for hz in rates:
        sumo_s.clear()
        t0 = time.perf_counter()
        sc = sim.simulate(kind, seed, duration, hz, "moderate", road=road)
        t1 = time.perf_counter()
        with tempfile.TemporaryDirectory() as tmp:
            write_scenario(sc, Path(tmp))
        t2 = time.perf_counter()
        sumo = sum(sumo_s)
        print(
            f"{kind} s{seed} {road_name} (R {road.radius_m:g} m, FOV {road.fov_length_m:g} m) "
            f"{duration:g} s at {hz} Hz: SUMO {sumo:.1f} s ({len(sumo_s)} attempt(s)), "
            f"tracks+truth+noise {t1 - t0 - sumo:.1f} s, write {t2 - t1:.2f} s, "
            f"total {t2 - t0:.1f} s; {sc.recording.n_rows:,} detections, "
            f"{sc.recording.n_tracks} tracks; simulated/wall = {duration / (t2 - t0):.1f}x"
        )


if __name__ == "__main__":
    main()
