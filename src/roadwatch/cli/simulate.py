"""``roadwatch simulate``: generate a SUMO scenario with ground truth."""

from __future__ import annotations

import time
from pathlib import Path

import typer

from roadwatch.cli.common import console, err_console
from roadwatch.errors import InputError

#: Exit code when the simulation itself cannot run (SUMO missing or failing).
EXIT_SIM_FAILED = 1
#: Driving lanes the simulated carriageway may have.
MIN_LANES, MAX_LANES = 2, 4


def simulate(
    outdir: Path = typer.Argument(..., help="Output folder (created)."),
    kind: str = typer.Option(
        ...,
        "--kind",
        help="normal, rear_end, pileup, side_swipe, breakdown_shoulder, breakdown_lane, jam, "
        "near_miss, wrong_way, lane_closure, unmapped_beside (traffic on unmapped roads beside "
        "the map), on_ramp (merge waits at an acceleration lane's end), breakdown_ramp (a "
        "breakdown on it) or crash_and_breakdown (both incidents in one run).",
    ),
    seed: int = typer.Option(0, "--seed", help="Random seed (same seed, same files)."),
    duration: float = typer.Option(120.0, "--duration", help="Recording length in s (30..3600)."),
    hz: int = typer.Option(10, "--hz", help="Frame rate in Hz (10 or 25); SUMO step = 1/hz."),
    noise: str = typer.Option("clean", "--noise", help="Perception noise: clean, moderate, heavy."),
    lanes: int = typer.Option(3, "--lanes", help="Driving lanes of the carriageway (2..4)."),
    radius: float = typer.Option(
        0.0,
        "--radius",
        help="Bend radius of the road around the FOV in m (0: straight; > 0 bends left, < 0 "
        "right; |radius| 200..50000, the FOV at most half a circle).",
    ),
    heading: float = typer.Option(
        0.0, "--heading", help="Direction of travel at the FOV's middle, degrees from +x (ccw)."
    ),
    fov_length: float = typer.Option(
        400.0,
        "--fov-length",
        help="Length of the sensors' field of view along the road, m "
        "(50..1000; the road runs 600 m beyond it).",
    ),
    openlabel: bool = typer.Option(
        False, "--openlabel", help="Also write the recording as OpenLABEL (openlabel/, per frame)."
    ),
) -> None:
    """Simulate a highway scenario in Eclipse SUMO, with its ground truth.

    Writes OUTDIR/tracks.parquet, lanes.geojson, truth.jsonl and meta.json.
    """
    from roadwatch.sim.network import geometry_problem
    from roadwatch.sim.noise import noise_params
    from roadwatch.sim.scenarios import validate_request

    try:
        validate_request(kind, duration, hz)
        noise_params(noise)
        if not MIN_LANES <= lanes <= MAX_LANES:
            raise InputError(
                f"expected {MIN_LANES}..{MAX_LANES} driving lanes, got {lanes}", field="lanes"
            )
        problem = geometry_problem(radius, heading, fov_length)
        if problem:
            raise InputError(problem[1], field=problem[0])
    except InputError as err:
        raise InputError(err.reason, source=f"--{err.field}") from None
    from roadwatch.sumo import SumoUnavailable

    started = time.perf_counter()
    try:
        from roadwatch.sim.export import write_scenario
        from roadwatch.sim.network import RoadSpec
        from roadwatch.sim.simulate import simulate as run

        scenario = run(
            kind,
            seed=seed,
            duration_s=duration,
            rate_hz=hz,
            noise=noise,
            road=RoadSpec.with_fov(fov_length, n_lanes=lanes, radius_m=radius, heading_deg=heading),
        )
        write_scenario(scenario, outdir, openlabel=openlabel)
    except SumoUnavailable as err:  # the 'sim' extra is missing: bad usage, exit 2
        raise InputError(str(err)) from None
    except RuntimeError as err:
        err_console.print(f"error: {err}", markup=False)
        raise typer.Exit(EXIT_SIM_FAILED) from None
    rec = scenario.recording
    types = ", ".join(sorted({e.type for e in scenario.events})) or "none"
    console.print(
        f"wrote {outdir}: {kind} seed {seed}, {duration:g} s at {hz} Hz, noise {noise}; "
        f"{rec.n_rows:,} detections, {rec.n_tracks} tracks, {len(scenario.events)} events "
        f"({types}) in {time.perf_counter() - started:.1f} s",
        highlight=False,
    )
