"""Wrong-way drivers beyond doubt: false alarms beside unmapped roads, recall and delay of real
wrong-way drivers, on straight and curved roads (issue 11, item 4).

Run: ``.venv/bin/python benchmarks/wrong_way.py [--seeds 2,3,4,5,6,7] [--rates 10,25]
[--duration 120] [--preset default]`` (needs ``roadwatch[sim]``). One SUMO run per kind, seed,
rate and road serves all three noise levels. Prints, per noise level and road: the
``wrong_way``/``accident``/``breakdown`` alarms raised in ``unmapped_beside`` (traffic on roads
the lane map leaves out, skimming the inner lane's edge; all false), the ``wrong_way`` recall and
mean / max detection delay in ``wrong_way``, and the alarms on the NGSIM excerpts in
``../shared/data/ngsim`` (if present). Tune on seeds 2..7, never on the suite's 11..13.
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from roadwatch.config import load_config
from roadwatch.evaluate.metrics import evaluate
from roadwatch.pipeline.detect import detect
from roadwatch.sim.noise import NOISE_LEVELS, noise_params
from roadwatch.sim.scenarios import road_for
from roadwatch.sim.simulate import stage, with_noise

ALARMS = ("wrong_way", "accident", "breakdown")
NGSIM = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "ngsim"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="2,3,4,5,6,7")
    ap.add_argument("--rates", default="10,25")
    ap.add_argument("--roads", default="straight,curved")
    ap.add_argument("--kinds", default="unmapped_beside,wrong_way")
    ap.add_argument("--duration", type=float, default=120.0)
    ap.add_argument("--preset", default="default")
    a = ap.parse_args()
    cfg = load_config(a.preset)
    seeds = [int(s) for s in a.seeds.split(",")]
    rates = [int(r) for r in a.rates.split(",")]
    alarms: dict[tuple[str, str], dict[str, int]] = defaultdict(lambda: dict.fromkeys(ALARMS, 0))
    ww: dict[tuple[str, str], list] = defaultdict(list)
    t0 = time.perf_counter()
    for kind in a.kinds.split(","):
        for road_name in a.roads.split(","):
            for seed in seeds:
                for hz in rates:
                    road = road_for(road_name, kind, seed)
                    try:
                        staged = stage(kind, seed, a.duration, hz, road)
                    except RuntimeError as err:  # the simulator could not stage it
                        print(f"  skipped {kind} s{seed} {hz} Hz {road_name}: {err}")
                        continue
                    for noise in NOISE_LEVELS:
                        sc = with_noise(staged, noise, noise_params(noise))
                        pred = detect(sc.recording, sc.lanes, cfg)
                        key = (noise, road_name)
                        if kind == "unmapped_beside":
                            alarms[key]
                            for e in pred:
                                if e.counts and e.type in ALARMS:
                                    alarms[key][e.type] += 1
                                    print(
                                        f"  alarm {e.type} {kind} s{seed} {hz} Hz {noise} "
                                        f"{road_name}: t={e.start_time:.1f} ids={e.track_ids}"
                                    )
                        else:
                            ww[key].append(
                                evaluate(pred, sc.events, types=("wrong_way",)).row("wrong_way")
                            )
                    print(
                        f"[{time.perf_counter() - t0:6.0f} s] {kind} s{seed} {hz} Hz {road_name} "
                        f"(R {road.radius_m:g} m, heading {road.heading_deg:g}, "
                        f"FOV {road.fov_length_m:g} m)",
                        flush=True,
                    )
    print(f"\npreset {a.preset}, seeds {seeds}, {rates} Hz, {a.duration:g} s each")
    for key in sorted(alarms):
        print(f"unmapped_beside {key[0]:9s} {key[1]:8s}: alarms {alarms[key]}")
    for key in sorted(ww):
        rows = ww[key]
        tp, fn, fp = (sum(getattr(r, f) for r in rows) for f in ("tp", "fn", "fp"))
        delays = [r.mean_delay_s for r in rows if r.mean_delay_s is not None]
        maxes = [r.max_delay_s for r in rows if r.max_delay_s is not None]
        recall = tp / (tp + fn) if tp + fn else float("nan")
        print(
            f"wrong_way       {key[0]:9s} {key[1]:8s}: recall {recall:.3f} ({tp}/{tp + fn}), "
            f"fp {fp}, delay mean {np.mean(delays) if delays else float('nan'):.2f} s, "
            f"max {max(maxes) if maxes else float('nan'):.2f} s"
        )
    if NGSIM.is_dir():
        from roadwatch.io.lanes import read_lanes
        from roadwatch.io.table import read_table

        for d in sorted(p for p in NGSIM.iterdir() if (p / "tracks.csv").exists()):
            pred = detect(read_table(d / "tracks.csv"), read_lanes(d / "lanes.geojson"), cfg)
            n = {t: sum(e.counts and e.type == t for e in pred) for t in ALARMS}
            print(f"NGSIM {d.name}: alarms {n}")


if __name__ == "__main__":
    main()
