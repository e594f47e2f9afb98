"""Lane assignment throughput: ``LaneMap.locate`` on 1,000,000 random points.

Maps: a straight 6-lane carriageway (5 driving lanes + hard shoulder, 2 km, two vertices per
lane) and a curved one (the same lanes along a 2 km S-curve, one vertex every 2 m). Point sets:
``road`` - uniform over the road surface plus 2 m either side (almost all on a lane);
``box`` - uniform over the map's bounding box (mostly off-road on the curved map).

Run: ``.venv/bin/python benchmarks/lanes.py [--points N] [--repeat K]``. Prints the best of K
runs in seconds and points per second. The build time of the spatial index (first call) is
printed separately, and the time of one call with a frame-sized batch of 50 points.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from roadwatch.road.lanes import Lane, LaneMap, straight_road

N_DRIVING = 5
LANE_WIDTH_M = 3.75
SHOULDER_WIDTH_M = 3.5
ROAD_LENGTH_M = 2000.0
VERTEX_SPACING_M = 2.0
#: m: lateral amplitude and wavelength of the S-curve
CURVE_AMPLITUDE_M = 150.0
CURVE_WAVELENGTH_M = 1500.0
EXTRA_SIDE_M = 2.0
#: points per call and calls for the per-frame latency figure
SMALL_BATCH = 50
SMALL_REPEAT = 2000


def curved_map() -> LaneMap:
    """Six lanes (shoulder + 5) offset from a sine-shaped reference line (the right road edge)."""
    n = int(ROAD_LENGTH_M / VERTEX_SPACING_M) + 1
    t = np.linspace(0.0, ROAD_LENGTH_M, n)
    ref = np.column_stack([t, CURVE_AMPLITUDE_M * np.sin(2 * np.pi * t / CURVE_WAVELENGTH_M)])
    tang = np.gradient(ref, axis=0)
    tang /= np.linalg.norm(tang, axis=1)[:, None]
    left = np.column_stack([-tang[:, 1], tang[:, 0]])
    lanes = [
        Lane(
            lane_id="shoulder",
            width=SHOULDER_WIDTH_M,
            kind="shoulder",
            xy=ref + SHOULDER_WIDTH_M / 2 * left,
        )
    ]
    for k in range(N_DRIVING):
        off = SHOULDER_WIDTH_M + (k + 0.5) * LANE_WIDTH_M
        lanes.append(Lane(lane_id=str(k + 1), width=LANE_WIDTH_M, xy=ref + off * left))
    return LaneMap(lanes)


def road_points(lane_map: LaneMap, n: int, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    """Uniform over the road surface (+ EXTRA_SIDE_M either side), via the shoulder lane frame."""
    ref = lane_map.lane(lane_map.index_of("shoulder"))
    total = SHOULDER_WIDTH_M + N_DRIVING * LANE_WIDTH_M
    s = rng.uniform(0.0, ref.length, n)
    d = rng.uniform(-EXTRA_SIDE_M, total + EXTRA_SIDE_M, n) - SHOULDER_WIDTH_M / 2
    return ref.point_at(s, d)


def box_points(lane_map: LaneMap, n: int, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    x0, y0, x1, y1 = lane_map.bounds
    return rng.uniform(x0, x1, n), rng.uniform(y0, y1, n)


def bench(lane_map: LaneMap, x: np.ndarray, y: np.ndarray, repeat: int) -> tuple[float, float]:
    best = np.inf
    on = 0.0
    for _ in range(repeat):
        t0 = time.perf_counter()
        loc = lane_map.locate(x, y)
        best = min(best, time.perf_counter() - t0)
        on = float(loc.on_lane.mean())
    return best, on


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=1_000_000)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    maps = {
        "straight": straight_road(
            n_lanes=N_DRIVING,
            lane_width=LANE_WIDTH_M,
            shoulder_width=SHOULDER_WIDTH_M,
            length=ROAD_LENGTH_M,
            heading=0.4,
        ),
        "curved": curved_map(),
    }
    print(f"LaneMap.locate, {args.points:,} points, best of {args.repeat}")
    print(f"{'map':<9} {'points':<5} {'segments':>8} {'on lane':>8} {'s':>8} {'points/s':>12}")
    for name, lane_map in maps.items():
        t0 = time.perf_counter()
        lane_map.locate([0.0], [0.0])
        build = time.perf_counter() - t0
        n_seg = sum(len(lane.xy) - 1 for lane in lane_map)
        for kind, make in (("road", road_points), ("box", box_points)):
            x, y = make(lane_map, args.points, rng)
            secs, on = bench(lane_map, x, y, args.repeat)
            print(
                f"{name:<9} {kind:<5} {n_seg:>8,} {on:>8.1%} {secs:>8.3f} "
                f"{args.points / secs:>12,.0f}"
            )
        x, y = road_points(lane_map, SMALL_BATCH, rng)
        t0 = time.perf_counter()
        for _ in range(SMALL_REPEAT):
            lane_map.locate(x, y)
        per_call = (time.perf_counter() - t0) / SMALL_REPEAT
        print(
            f"{'':<9} index build {build * 1e3:.1f} ms; one frame of {SMALL_BATCH} points "
            f"{per_call * 1e6:.0f} us per call"
        )


if __name__ == "__main__":
    main()
