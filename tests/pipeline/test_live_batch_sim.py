"""Live (stream) and batch give identical final events on simulated scenarios of every kind, at
10 and 25 Hz and every noise level (issue 11; the suite checks the same with ``--check-live``).

Affordable in the default run: one short SUMO run per kind (10 Hz, seed 1), built once per
module; its clean trajectories are also resampled to 25 Hz (linear interpolation per track, the
frame grid of a 25 Hz recording), and each of the 2 x 3 recordings gets the simulator's noise
model of its level (``sim/noise.py``: id switches, occlusions, jitter, ghosts).
"""

from __future__ import annotations

import numpy as np
import pytest

from roadwatch.config import load_config
from roadwatch.evaluate.suite import SIM_KINDS, SIM_NOISE_LEVELS, SIM_RATES_HZ, events_diff
from roadwatch.pipeline.detect import detect, run_stream
from roadwatch.recording import Recording

pytestmark = [pytest.mark.sim, pytest.mark.slow, pytest.mark.xdist_group("live_batch_sim")]

#: Recording length per kind (s): the shortest the simulator stages the kind's incident in.
DURATION_S = {"jam": 60.0}
SHORT_S = 30.0


def resample(rec: Recording, hz: int) -> Recording:
    """``rec`` on a ``hz`` frame grid: each track's columns interpolated linearly at the grid's
    times within its span (heading unwrapped)."""
    cols: dict[str, list[np.ndarray]] = {k: [] for k in ("t", "id", "cls", "x", "y", "yaw",
                                                          "vx", "vy", "l", "w", "h")}  # fmt: skip
    names, classes = rec.track_id, rec.class_name
    for k in range(rec.n_tracks):
        sl = rec.track_slice(k)
        t = rec.timestamp[sl]
        grid = np.arange(np.ceil(t[0] * hz), np.floor(t[-1] * hz) + 1) / hz
        if len(grid) < 2:
            continue
        cols["t"].append(grid)
        cols["id"].append(np.full(len(grid), names[sl][0]))
        cols["cls"].append(np.full(len(grid), classes[sl][0]))
        for key, src in (("x", rec.x), ("y", rec.y), ("vx", rec.vx), ("vy", rec.vy)):
            cols[key].append(np.interp(grid, t, src[sl]))
        cols["yaw"].append(np.interp(grid, t, np.unwrap(rec.yaw[sl])))
        for key, src in (("l", rec.length), ("w", rec.width), ("h", rec.height)):
            cols[key].append(np.full(len(grid), src[sl][0]))
    c = {k: np.concatenate(v) for k, v in cols.items()}
    return Recording.from_columns(
        c["t"], c["id"], c["x"], c["y"], classes=c["cls"],
        frame=np.round(c["t"] * hz).astype(np.int64), yaw=c["yaw"], vx=c["vx"], vy=c["vy"],
        length=c["l"], width=c["w"], height=c["h"], source=f"<resampled {hz} Hz>",
    )  # fmt: skip


@pytest.fixture(scope="module")
def scenarios():
    """kind -> (lane map, {rate: clean recording}); one SUMO run per kind."""
    pytest.importorskip("libsumo")
    from roadwatch.sim.simulate import simulate

    out = {}
    for kind in SIM_KINDS:
        sc = simulate(kind, seed=1, duration_s=DURATION_S.get(kind, SHORT_S), rate_hz=10)
        clean = sc.tracks.to_recording(source=f"<sim {kind}>")
        out[kind] = (sc.lanes, {10: clean, 25: resample(clean, 25)})
    return out


def test_the_rates_and_levels_are_the_simulators():
    assert SIM_RATES_HZ == (10, 25)
    assert SIM_NOISE_LEVELS == ("clean", "moderate", "heavy")


@pytest.mark.parametrize("kind", SIM_KINDS)
def test_live_equals_batch_on_every_kind_rate_and_noise_level(scenarios, kind):
    from roadwatch.sim.noise import apply_noise

    cfg = load_config()
    lanes, by_rate = scenarios[kind]
    checked = 0
    for rate, clean in by_rate.items():
        assert clean.frame_rate().rate_hz == pytest.approx(rate, rel=0.01)
        for level in SIM_NOISE_LEVELS:
            rec = apply_noise(clean, level, seed=1).recording
            batch = detect(rec, lanes, cfg)
            live = run_stream(rec, lanes, cfg)
            assert events_diff(batch, live) == "", f"{kind} {rate} Hz {level}"
            checked += 1
    assert checked == 6
