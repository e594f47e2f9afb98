"""The perception noise model on hand-built recordings (no SUMO needed)."""

from __future__ import annotations

import numpy as np
import pytest

from roadwatch.errors import InputError
from roadwatch.recording import Recording
from roadwatch.sim.noise import NOISE_LEVELS, NoiseParams, apply_noise, noise_params

RATE_HZ = 10
DURATION_S = 60.0


def straight_tracks(n_tracks: int = 4, duration_s: float = DURATION_S) -> Recording:
    """``n_tracks`` cars at 20 + 2k m/s along +x, lane offset 3.75 k m, all frames present."""
    n_frames = round(duration_s * RATE_HZ)
    t = np.arange(n_frames) / RATE_HZ
    cols: dict[str, list[np.ndarray]] = {k: [] for k in ("t", "id", "x", "y", "vx", "frame")}
    for k in range(n_tracks):
        v = 20.0 + 2.0 * k
        cols["t"].append(t)
        cols["frame"].append(np.arange(n_frames))
        cols["id"].append(np.full(n_frames, f"veh{k}"))
        cols["x"].append(10.0 * k + v * t)
        cols["y"].append(np.full(n_frames, 3.75 * k))
        cols["vx"].append(np.full(n_frames, v))
    c = {k: np.concatenate(v) for k, v in cols.items()}
    return Recording.from_columns(
        c["t"],
        c["id"],
        c["x"],
        c["y"],
        frame=c["frame"],
        yaw=np.zeros(c["t"].size),
        vx=c["vx"],
        vy=np.zeros(c["t"].size),
        z=np.full(c["t"].size, 0.75),
    )


def test_clean_keeps_every_detection_and_renames_by_first_appearance():
    rec = straight_tracks()
    out = apply_noise(rec, "clean", seed=3)
    noisy = out.recording
    assert noisy.n_rows == rec.n_rows
    assert out.counts == {
        "detections_dropped": 0,
        "id_switches": 0,
        "gaps": 0,
        "ghost_tracks": 0,
        "ghost_detections": 0,
    }
    # all four tracks start at t = 0: numbering follows the source names veh0..veh3
    assert sorted(noisy.track_names.tolist()) == ["1", "2", "3", "4"]
    assert out.id_map.ids_of("veh2", 0.0, 1.0) == ("3",)
    back = dict(zip(out.id_map.output_id, out.id_map.source_id, strict=True))
    for i in range(noisy.n_tracks):
        rows = noisy.track_slice(i)
        src = back[noisy.track_names[i]]
        ref = rec.track_slice(int(np.flatnonzero(rec.track_names == src)[0]))
        np.testing.assert_array_equal(noisy.x[rows], rec.x[ref])
        np.testing.assert_array_equal(noisy.timestamp[rows], rec.timestamp[ref])
    assert np.all(noisy.score == 1.0)


def test_drop_probability_matches_binomial():
    rec = straight_tracks()
    p = 0.1
    out = apply_noise(rec, NoiseParams(drop_prob=p), seed=1)
    n = rec.n_rows  # 2400
    dropped = n - out.recording.n_rows
    sd = np.sqrt(n * p * (1 - p))  # 14.7
    assert abs(dropped - n * p) < 5 * sd
    assert out.counts["detections_dropped"] == dropped


def test_position_and_yaw_noise_have_the_given_sigma():
    rec = straight_tracks()
    out = apply_noise(rec, NoiseParams(pos_sigma_m=0.5, yaw_sigma_rad=0.05), seed=2)
    noisy = out.recording
    back = dict(zip(out.id_map.output_id, out.id_map.source_id, strict=True))
    # both recordings are sorted by (track, time) with the same track order (veh0 -> "1", ...)
    assert [back[n] for n in noisy.track_names] == rec.track_names.tolist()
    dx = noisy.x - rec.x
    dyaw = noisy.yaw - rec.yaw
    # sample sd of 2400 normals: relative standard error 1/sqrt(2*2400) = 1.4 %
    assert abs(dx.std() - 0.5) < 0.05
    assert abs(dyaw.std() - 0.05) < 0.005
    assert abs(dx.mean()) < 5 * 0.5 / np.sqrt(rec.n_rows)


def test_size_bias_is_constant_per_track():
    rec = straight_tracks()
    out = apply_noise(rec, NoiseParams(size_bias_rel=0.1), seed=5)
    noisy = out.recording
    for i in range(noisy.n_tracks):
        lengths = noisy.length[noisy.track_slice(i)]
        assert np.ptp(lengths) < 1e-9  # no jitter: one scale for the whole track
    assert np.ptp(noisy.length) > 0  # but different scales for different tracks


def test_id_switches_split_tracks_into_segments():
    rec = straight_tracks(n_tracks=4)
    rate = 3.0  # per track-minute; 4 tracks x 1 min (59.9 s) -> 12 expected
    out = apply_noise(rec, NoiseParams(id_switch_per_min=rate), seed=7)
    noisy = out.recording
    switches = out.counts["id_switches"]
    assert noisy.n_rows == rec.n_rows  # nothing lost
    assert noisy.n_tracks == rec.n_tracks + switches
    assert abs(switches - 4 * rate * 59.9 / 60) < 5 * np.sqrt(12.0)
    # every output id belongs to one source vehicle and covers a contiguous time span
    for oid, src, t0, t1 in zip(
        *(getattr(out.id_map, a) for a in ("output_id", "source_id", "first_time", "last_time")),
        strict=True,
    ):
        rows = noisy.track_slice(int(np.flatnonzero(noisy.track_names == oid)[0]))
        assert src.startswith("veh")
        assert noisy.timestamp[rows][0] == t0 and noisy.timestamp[rows][-1] == t1
        np.testing.assert_allclose(np.diff(noisy.timestamp[rows]), 0.1, atol=1e-9)
    # the ids of one vehicle over the whole recording are its segments
    assert sum(len(out.id_map.ids_of(f"veh{k}", 0.0, 60.0)) for k in range(4)) == noisy.n_tracks


def test_gaps_remove_contiguous_stretches_of_the_given_length():
    rec = straight_tracks(n_tracks=1)
    out = apply_noise(rec, NoiseParams(gaps_per_min=5.0, gap_s=(1.0, 1.0)), seed=11)
    t = out.recording.timestamp
    dt = np.diff(t)
    holes = dt[dt > 0.15]
    assert out.counts["gaps"] > 0
    # a 1.0 s gap starting between two frames removes 10 frames: an interval of 1.1 s
    # (two gaps may overlap, giving a longer hole; none is shorter)
    assert holes.size >= 1
    assert np.all(holes >= 1.0 - 1e-9)
    removed = rec.n_rows - out.recording.n_rows
    assert removed >= 10 * holes.size - 1e-9


def test_ghost_tracks_are_short_low_score_and_sourceless():
    rec = straight_tracks()
    params = NoiseParams(ghosts_per_min=20.0, ghost_s=(0.5, 1.0), score_ghost=(0.2, 0.4))
    out = apply_noise(rec, params, seed=4)
    n_ghost = out.counts["ghost_tracks"]
    assert abs(n_ghost - 20.0) < 5 * np.sqrt(20.0)
    ghosts = out.id_map.output_id[out.id_map.source_id == ""]
    assert len(ghosts) == n_ghost
    noisy = out.recording
    for g in ghosts:
        rows = noisy.track_slice(int(np.flatnonzero(noisy.track_names == g)[0]))
        assert (noisy.timestamp[rows][-1] - noisy.timestamp[rows][0]) <= 1.0 + 1e-9
        assert np.all((noisy.score[rows] >= 0.2) & (noisy.score[rows] <= 0.4))
    assert noisy.n_rows == rec.n_rows + out.counts["ghost_detections"]


def test_same_seed_same_output_other_seed_differs():
    rec = straight_tracks()
    a = apply_noise(rec, "heavy", seed=9).recording.to_arrow()
    b = apply_noise(rec, "heavy", seed=9).recording.to_arrow()
    c = apply_noise(rec, "heavy", seed=10).recording.to_arrow()
    assert a.equals(b)
    assert not a.equals(c)


@pytest.mark.parametrize("level", ["clean", "moderate", "heavy"])
def test_levels_exist_and_grow(level):
    p = noise_params(level)
    assert p is NOISE_LEVELS[level]
    order = ["clean", "moderate", "heavy"]
    i = order.index(level)
    if i:
        prev = NOISE_LEVELS[order[i - 1]]
        assert p.pos_sigma_m > prev.pos_sigma_m and p.drop_prob > prev.drop_prob


def test_bad_levels_and_params():
    with pytest.raises(InputError, match="unknown noise level 'loud'"):
        noise_params("loud")
    with pytest.raises(ValueError, match="drop_prob"):
        NoiseParams(drop_prob=1.0)
    with pytest.raises(ValueError, match="pos_sigma_m"):
        NoiseParams(pos_sigma_m=-1.0)
    with pytest.raises(ValueError, match="gap_s"):
        NoiseParams(gap_s=(2.0, 1.0))
