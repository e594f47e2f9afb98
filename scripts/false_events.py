"""Where the detector's false ``speeding`` and ``standing_vehicle`` events come from.

Simulates scenarios in memory (SUMO), runs the detector (``--preset``), scores against the truth
and, for each false positive of those types, looks up the vehicle behind the predicted track
(the noise's id map) and its clean SUMO state during the event: a ghost track, a vehicle the truth
says was not speeding (its clean top speed, km/h) or not standing, and so on. Prints one line per
false event and a summary by cause.

    python scripts/false_events.py --kinds normal,jam --seeds 2,3 --noises heavy --rate 10 \\
        --duration 90
"""

from __future__ import annotations

import argparse
from collections import Counter

from roadwatch.evaluate.matching import match_events
from roadwatch.pipeline.detect import detect
from roadwatch.sim.simulate import simulate
from roadwatch.sim.truth import SPEEDING_BAND_KMH, SPEEDING_TOLERANCE_KMH

TYPES = ("speeding", "standing_vehicle")
#: Types whose missed true events are listed too.
MISSED_TYPES = ("speeding", "standing_vehicle", "traffic_jam")


def source_of(sc, track_id: str) -> str:
    m = sc.id_map.output_id == track_id
    return str(sc.id_map.source_id[m][0]) if m.any() else ""


def classify(sc, ev) -> tuple[str, str]:
    """(cause, detail) of one false event."""
    tr = sc.tracks
    src = [source_of(sc, t) for t in ev.track_ids]
    src = [s for s in src if s]
    if not src:
        return "ghost track", ""
    rows = tr.rows_of(src[0])
    rows = rows[(tr.t[rows] >= ev.start_time - 0.5) & (tr.t[rows] <= ev.end_time + 0.5)]
    if rows.size == 0:
        return "vehicle not there", src[0]
    top = float(tr.speed[rows].max() * 3.6)
    low = float(tr.speed[rows].min())
    if ev.type == "speeding":
        limit = sc.plan.road.speed_limit_kmh + SPEEDING_TOLERANCE_KMH
        if top > limit:
            return "truly over the threshold (split or time off)", f"{src[0]} top {top:.1f} km/h"
        if top > limit - SPEEDING_BAND_KMH:
            return "in the band (should be don't care)", f"{src[0]} top {top:.1f} km/h"
        return "clean speed below the band: noisy speed", f"{src[0]} top {top:.1f} km/h"
    if low >= 1.0:
        return "clean speed never below 1 m/s", f"{src[0]} min {low:.2f} m/s"
    return "stood, not queued by the truth", f"{src[0]} min {low:.2f} m/s"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kinds", default="normal,jam")
    ap.add_argument("--seeds", default="2,3")
    ap.add_argument("--noises", default="heavy")
    ap.add_argument("--rate", type=int, default=10)
    ap.add_argument("--duration", type=float, default=90.0)
    ap.add_argument("--preset", default="default")
    args = ap.parse_args()
    causes: Counter = Counter()
    for kind in args.kinds.split(","):
        for seed in map(int, args.seeds.split(",")):
            for noise in args.noises.split(","):
                sc = simulate(kind, seed, args.duration, args.rate, noise)
                pred = [e for e in detect(sc.recording, sc.lanes, args.preset) if e.counts]
                truth = list(sc.events)
                m = match_events(pred, truth)
                for i, e in enumerate(pred):
                    if e.type not in TYPES or m.pred_match[i] >= 0 or m.pred_dont_care[i]:
                        continue
                    cause, detail = classify(sc, e)
                    causes[(e.type, cause)] += 1
                    print(
                        f"{kind}-s{seed}-{noise}: {e.type} {e.start_time:.1f}-{e.end_time:.1f} s "
                        f"x={e.x:.0f} tracks={list(e.track_ids)}: {cause} {detail}"
                    )
                for j, t in enumerate(truth):
                    if t.type in MISSED_TYPES and m.truth_match[j] < 0 and not m.truth_dont_care[j]:
                        causes[(t.type, "missed")] += 1
                        print(
                            f"{kind}-s{seed}-{noise}: MISSED {t.type} "
                            f"{t.start_time:.1f}-{t.end_time:.1f} s x={t.x:.0f} "
                            f"source={t.details.get('source_ids')} "
                            f"{ {k: v for k, v in t.details.items() if k in ('max_speed_kmh', 'cause')} }"
                        )
                        near = [
                            f"{e.type} {e.start_time:.1f}-{e.end_time:.1f} {list(e.track_ids)}"
                            for e in pred
                            if e.type == t.type
                            and e.end_time >= t.start_time - 30
                            and e.start_time <= t.end_time + 30
                        ]
                        print(f"    predictions of that type near in time: {near}")
    print("\nfalse events by cause:")
    for (typ, cause), n in sorted(causes.items(), key=lambda kv: (-kv[1], kv[0])):
        print(f"  {n:4d}  {typ}: {cause}")
    if not causes:
        print("  none")


if __name__ == "__main__":
    main()
