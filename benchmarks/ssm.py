"""Conflicts against SUMO's SSM device at every noise level (issue: traffic statistics and
surrogate safety measures).

For each scenario (kind, seed) SUMO runs once with every vehicle carrying the SSM device (TTC,
DRAC, PET; TTC logged up to 3 s) and the scenario's tracks are seen clean and at each noise
level; ``roadwatch.traffic.conflicts.recording_conflicts`` finds the conflicts at a TTC
threshold of 1.5 s (SSAM) and 3.0 s (SSM's default), and
``roadwatch.evaluate.conflicts.agreement`` scores them against SSM's log: recall over SSM's
conflicts whose minimum lies in the field of view (10 m from its ends), precision over ours,
and the error of the minimum TTC. SUMO runs are cached in ``~/.cache/roadwatch/ssm``.

    .venv/bin/python benchmarks/ssm.py                              # jam 2 + near_miss 1, ~5 min
    .venv/bin/python benchmarks/ssm.py --runs jam:2:180,normal:3:300 --noises clean,moderate
"""

from __future__ import annotations

import argparse
import pickle
import sys
import time
from pathlib import Path

from roadwatch.config import load_config
from roadwatch.evaluate.conflicts import agreement
from roadwatch.sim.noise import apply_noise
from roadwatch.sim.run import run_plan, ssm_reference
from roadwatch.sim.scenarios import plan_scenario
from roadwatch.sim.tracks import sim_tracks
from roadwatch.traffic.conflicts import recording_conflicts

CACHE = Path.home() / ".cache" / "roadwatch" / "ssm"
THRESHOLDS = (1.5, 3.0)


def sumo_run(kind: str, seed: int, duration: float, rate: int):
    plan = plan_scenario(kind, seed, duration, rate)
    path = CACHE / f"{kind}-{seed}-{duration:g}-{rate}.pkl"
    if path.is_file():
        return plan, pickle.loads(path.read_bytes())
    t0 = time.perf_counter()
    out = run_plan(plan, ssm=True)
    print(f"  SUMO {kind} seed {seed}: {time.perf_counter() - t0:.0f} s", flush=True)
    CACHE.mkdir(parents=True, exist_ok=True)
    path.write_bytes(pickle.dumps(out))
    return plan, out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", default="jam:2:180,near_miss:1:120", help="KIND:SEED:DURATION,...")
    ap.add_argument("--noises", default="clean,moderate,heavy")
    ap.add_argument("--rate", type=int, default=10)
    a = ap.parse_args()
    print(f"{'run':>16} {'noise':>9} {'TTC<=':>5} {'SSM':>4} {'found':>5} {'R':>5} "
          f"{'ours':>5} {'P':>5} {'TTC err max':>11} {'mean':>6} {'s':>5}")  # fmt: skip
    pooled: dict[tuple[str, float], list[int]] = {}
    for spec in a.runs.split(","):
        kind, seed, duration = spec.split(":")
        plan, out = sumo_run(kind, int(seed), float(duration), a.rate)
        clean = sim_tracks(out.fcd, plan, out.log["collisions"]).to_recording()
        lanes = plan.road.straight_lane_map()
        in_view = ssm_reference(out.ssm, plan, edge_margin_m=10.0)
        logged = ssm_reference(out.ssm, plan)
        for noise in a.noises.split(","):
            rec, source = clean, None
            if noise != "clean":
                noisy = apply_noise(clean, noise, int(seed))
                rec, names = noisy.recording, noisy.id_map.sources()
                source = lambda s, names=names: names.get(s, s)  # noqa: E731
            for thr in THRESHOLDS:
                cfg = load_config().with_(safety={"ttc_max_s": thr})
                t0 = time.perf_counter()
                ours = recording_conflicts(rec, lanes, cfg)
                dt = time.perf_counter() - t0
                g = agreement(ours, in_view, logged, ttc_max_s=thr, source_of=source)
                p = pooled.setdefault((noise, thr), [0, 0, 0, 0])
                p[0] += g.reference
                p[1] += g.found
                p[2] += g.ours
                p[3] += g.matched
                print(f"{kind + ':' + seed:>16} {noise:>9} {thr:5.1f} {g.reference:4d} "
                      f"{g.found:5d} {g.recall:5.2f} {g.ours:5d} {g.precision:5.2f} "
                      f"{g.ttc_error_max_s:11.3f} {g.ttc_error_mean_s:6.3f} {dt:5.2f}")  # fmt: skip
    print("pooled:")
    for (noise, thr), (ref, found, ours, matched) in pooled.items():
        r = found / ref if ref else float("nan")
        p = matched / ours if ours else float("nan")
        print(f"  {noise:>9} TTC <= {thr:.1f} s: recall {r:.2f} ({found}/{ref}), "
              f"precision {p:.2f} ({matched}/{ours})")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
