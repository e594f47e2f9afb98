"""Speed of event matching/metrics and image AP on synthetic data; prints figures, asserts nothing.

Run: .venv/bin/python benchmarks/evaluate_speed.py
"""

from __future__ import annotations

import time

import numpy as np

from roadwatch.evaluate import evaluate
from roadwatch.evaluate.images import image_ap
from roadwatch.events import Event

N_EVENTS = 20_000  # true events (one type), as many predictions
HOURS = 5.0
N_IMAGES = 5_000
GT_PER_IMAGE = 10


def _events(rng: np.random.Generator) -> tuple[list[Event], list[Event]]:
    starts = np.sort(rng.uniform(0, HOURS * 3600, N_EVENTS))
    xs = rng.uniform(0, 2000, (2, N_EVENTS))
    truth = [
        Event(
            type="speeding",
            track_ids=(f"v{i}",),
            start_time=float(s),
            end_time=float(s + 5),
            x=float(xs[0, i]),
            y=0.0,
        )
        for i, s in enumerate(starts)
    ]
    pred = [
        Event(
            type="speeding",
            track_ids=(f"v{i}",),
            start_time=float(s + 1),
            end_time=float(s + 7),
            x=float(xs[1, i]),
            y=0.0,
            confidence=float(rng.uniform()),
            detected_time=float(s + 2),
        )
        for i, s in enumerate(starts)
    ]
    return pred, truth


def main() -> None:
    rng = np.random.default_rng(0)
    pred, truth = _events(rng)
    t0 = time.perf_counter()
    rep = evaluate(pred, truth, duration_s=HOURS * 3600)
    dt = time.perf_counter() - t0
    print(
        f"events: {len(pred):,} pred x {len(truth):,} truth in {dt:.3f} s "
        f"({len(pred) / dt:,.0f} pred/s); TP {rep.overall.tp:,}, AP {rep.overall.ap:.4f}"
    )

    gi = np.repeat(np.arange(N_IMAGES), GT_PER_IMAGE)
    xy = rng.uniform(0, 1000, (len(gi), 2))
    gb = np.hstack([xy, xy + rng.uniform(20, 80, (len(gi), 2))])
    src = rng.integers(0, len(gi), 2 * len(gi))
    pb = gb[src] + rng.normal(0, 5, (len(src), 4))
    pb[:, 2:] = np.maximum(pb[:, 2:], pb[:, :2])
    scores = rng.uniform(size=len(src))
    t0 = time.perf_counter()
    ap = image_ap(pb, scores, gi[src], gb, gi)
    dt = time.perf_counter() - t0
    print(
        f"images: {len(src):,} boxes over {N_IMAGES:,} images ({len(gb):,} true) in {dt:.3f} s "
        f"({len(src) / dt:,.0f} boxes/s); AP@0.5 {ap:.4f}"
    )


if __name__ == "__main__":
    main()
