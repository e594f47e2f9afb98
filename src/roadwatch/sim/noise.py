"""Perception noise: what a roadside tracker makes of the true tracks.

:func:`apply_noise` turns a clean :class:`~roadwatch.recording.Recording` into the output of an
imperfect detector + tracker, seeded and vectorised. In order:

1. **ID switches** — each track switches to a new id at Poisson times (``id_switch_per_min``
   per track-minute): the rest of the track continues under the new id.
2. **Short gaps** — each track loses every detection in Poisson-placed gaps
   (``gaps_per_min`` per track-minute, lengths uniform in ``gap_s``), e.g. occlusions.
3. **Dropped detections** — each remaining detection is lost with probability ``drop_prob``.
4. **Position, size, yaw, velocity noise** — Gaussian: ``pos_sigma_m`` per axis,
   ``yaw_sigma_rad``, ``vel_sigma_mps`` per axis; sizes are scaled by a per-track bias
   (relative sigma ``size_bias_rel``) and a per-detection jitter (``size_jitter_rel``).
5. **Ghost tracks** — ``ghosts_per_min`` spurious short tracks (duration uniform in ``ghost_s``)
   that start near a real detection (offset ``ghost_offset_m``) and move with a fraction
   (``ghost_speed_ratio``) of its velocity, like multipath reflections or clutter.
6. **Scores** — true detections get ``score_true`` ± ``score_sigma``, ghosts ``score_ghost``
   (uniform range), clipped to 0..1.

Finally all ids are renamed ``"1"``, ``"2"``, … in order of first appearance, as a tracker
numbers its tracks. The returned :class:`IdMap` tells which output id belongs to which source id
and when, so that ground truth can name the ids as they appear in the output.

Units: s, m, rad, m/s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from roadwatch.classes import CLASS_NAMES
from roadwatch.errors import InputError
from roadwatch.recording import Recording


@dataclass(frozen=True)
class NoiseParams:
    """Parameters of the perception noise model (see the module docstring for each step)."""

    pos_sigma_m: float = 0.0
    yaw_sigma_rad: float = 0.0
    vel_sigma_mps: float = 0.0
    size_bias_rel: float = 0.0
    size_jitter_rel: float = 0.0
    drop_prob: float = 0.0
    gaps_per_min: float = 0.0
    gap_s: tuple[float, float] = (0.3, 1.0)
    id_switch_per_min: float = 0.0
    ghosts_per_min: float = 0.0
    ghost_s: tuple[float, float] = (0.3, 2.0)
    ghost_offset_m: float = 4.0
    ghost_speed_ratio: tuple[float, float] = (0.5, 1.1)
    score_true: float = 1.0
    score_sigma: float = 0.0
    score_ghost: tuple[float, float] = (0.2, 0.6)

    def __post_init__(self) -> None:
        if not 0.0 <= self.drop_prob < 1.0:
            raise ValueError(f"drop_prob must be in [0, 1), got {self.drop_prob}")
        for name in ("pos_sigma_m", "yaw_sigma_rad", "vel_sigma_mps", "size_bias_rel",
                     "size_jitter_rel", "gaps_per_min", "id_switch_per_min", "ghosts_per_min",
                     "ghost_offset_m", "score_sigma"):  # fmt: skip
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        for name in ("gap_s", "ghost_s", "ghost_speed_ratio", "score_ghost"):
            lo, hi = getattr(self, name)
            if not 0 <= lo <= hi:
                raise ValueError(f"{name} must be a range 0 <= lo <= hi, got {(lo, hi)}")


#: The documented noise levels.
NOISE_LEVELS: dict[str, NoiseParams] = {
    "clean": NoiseParams(),
    "moderate": NoiseParams(
        pos_sigma_m=0.15,
        yaw_sigma_rad=0.02,
        vel_sigma_mps=0.2,
        size_bias_rel=0.04,
        size_jitter_rel=0.02,
        drop_prob=0.02,
        gaps_per_min=1.0,
        gap_s=(0.2, 1.0),
        id_switch_per_min=0.3,
        ghosts_per_min=3.0,
        ghost_s=(0.3, 1.5),
        score_true=0.85,
        score_sigma=0.07,
    ),
    "heavy": NoiseParams(
        pos_sigma_m=0.5,
        yaw_sigma_rad=0.08,
        vel_sigma_mps=0.6,
        size_bias_rel=0.10,
        size_jitter_rel=0.05,
        drop_prob=0.08,
        gaps_per_min=4.0,
        gap_s=(0.3, 3.0),
        id_switch_per_min=1.5,
        ghosts_per_min=15.0,
        ghost_s=(0.3, 3.0),
        score_true=0.7,
        score_sigma=0.12,
    ),
}


def noise_params(level: str | NoiseParams) -> NoiseParams:
    """The parameters of a level name (``clean``, ``moderate``, ``heavy``) or the params given."""
    if isinstance(level, NoiseParams):
        return level
    try:
        return NOISE_LEVELS[level]
    except KeyError:
        raise InputError(
            f"unknown noise level {level!r} (expected one of {', '.join(NOISE_LEVELS)})",
            field="noise",
        ) from None


@dataclass(frozen=True)
class IdMap:
    """Which output track id shows which source track, and when (s).

    Parallel arrays, one entry per output id: ``output_id``, ``source_id`` (``""`` for a ghost),
    ``first_time``, ``last_time`` (first and last detection under that id).
    """

    output_id: np.ndarray
    source_id: np.ndarray
    first_time: np.ndarray
    last_time: np.ndarray

    def sources(self) -> dict[str, str]:
        """Output id -> the source id it shows (``""`` for a ghost)."""
        return dict(zip(self.output_id.tolist(), self.source_id.tolist(), strict=True))

    def ids_of(self, source_id: str, t0: float, t1: float) -> tuple[str, ...]:
        """Output ids of ``source_id`` that have detections within ``[t0, t1]``, in id order."""
        m = (self.source_id == source_id) & (self.first_time <= t1) & (self.last_time >= t0)
        return tuple(sorted(self.output_id[m].tolist(), key=_id_key))


def _id_key(s: str) -> tuple[int, str]:
    return (int(s), s) if s.isdigit() else (1 << 62, s)


@dataclass(frozen=True)
class NoisyRecording:
    """The noisy recording, its id map, and what the noise did (counts)."""

    recording: Recording
    id_map: IdMap
    counts: dict[str, int]


def _poisson_events(
    rng: np.random.Generator, t0: np.ndarray, t1: np.ndarray, rate_per_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """Poisson times on each interval ``[t0[i], t1[i]]``: (interval index, time), sorted."""
    n = rng.poisson(rate_per_s * np.maximum(t1 - t0, 0.0))
    owner = np.repeat(np.arange(len(t0)), n)
    times = t0[owner] + rng.random(owner.size) * (t1 - t0)[owner]
    order = np.lexsort((times, owner))
    return owner[order], times[order]


def apply_noise(recording: Recording, level: str | NoiseParams, seed: int) -> NoisyRecording:
    """Apply the noise model to ``recording`` (seeded: the same seed gives the same output)."""
    p = noise_params(level)
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x401E]))
    rec = recording
    n = rec.n_rows
    track = rec.track.astype(np.int64)
    ts = rec.timestamp
    offs = rec.track_offsets
    t_first = ts[offs[:-1]]
    t_last = ts[offs[1:] - 1]
    span = float(ts.max() - ts.min()) + 1.0
    key = track * span + (ts - ts.min())  # increasing along the (track, time) row order

    # 1. id switches: segment number within the track
    sw_owner, sw_time = _poisson_events(rng, t_first, t_last, p.id_switch_per_min / 60.0)
    sw_key = sw_owner * span + (sw_time - ts.min())
    seg_global = np.searchsorted(sw_key, key, side="right")  # switches before this row, all tracks
    seg_start = np.searchsorted(sw_owner, track, side="left")  # switches of earlier tracks
    segment = seg_global - seg_start

    # 2. gaps and 3. drops
    keep = np.ones(n, dtype=bool)
    gap_owner, gap_start = _poisson_events(rng, t_first, t_last, p.gaps_per_min / 60.0)
    gap_len = rng.uniform(p.gap_s[0], p.gap_s[1], gap_owner.size)
    if gap_owner.size:
        g_key = gap_owner * span + (gap_start - ts.min())
        j = np.searchsorted(g_key, key, side="right") - 1
        valid = j >= 0
        jj = np.where(valid, j, 0)
        inside = valid & (gap_owner[jj] == track) & (ts < gap_start[jj] + gap_len[jj])
        keep &= ~inside
    if p.drop_prob > 0:
        keep &= rng.random(n) >= p.drop_prob
    if not keep.any():
        keep[0] = True  # never an empty recording

    # 4. measurement noise on the kept detections
    rows = np.flatnonzero(keep)
    m = rows.size
    x = rec.x[rows] + rng.normal(0.0, 1.0, m) * p.pos_sigma_m
    y = rec.y[rows] + rng.normal(0.0, 1.0, m) * p.pos_sigma_m
    yaw = rec.yaw[rows] + rng.normal(0.0, 1.0, m) * p.yaw_sigma_rad
    yaw = np.pi - np.mod(np.pi - yaw, 2.0 * np.pi)
    vx = rec.vx[rows] + rng.normal(0.0, 1.0, m) * p.vel_sigma_mps
    vy = rec.vy[rows] + rng.normal(0.0, 1.0, m) * p.vel_sigma_mps
    bias = np.exp(rng.normal(0.0, 1.0, (rec.n_tracks, 3)) * p.size_bias_rel)
    jitter = np.exp(rng.normal(0.0, 1.0, (m, 3)) * p.size_jitter_rel)
    size = np.stack([rec.length[rows], rec.width[rows], rec.height[rows]], axis=1)
    size = size * bias[track[rows]] * jitter
    score = np.clip(p.score_true + rng.normal(0.0, 1.0, m) * p.score_sigma, 0.0, 1.0)
    src_names = rec.track_names[track[rows]].astype(str)
    seg = segment[rows]
    label = np.char.add(np.char.add(src_names, "\x00"), seg.astype(str))

    # 5. ghosts, seeded by real detections
    times = np.unique(rec.frame_times)
    dt = float(np.median(np.diff(times))) if times.size > 1 else 0.1
    duration = float(times[-1] - times[0]) + dt
    n_ghost = int(rng.poisson(p.ghosts_per_min / 60.0 * duration))
    g_parts: dict[str, list[np.ndarray]] = {
        k: [] for k in ("t", "frame", "x", "y", "yaw", "vx", "vy", "cls", "size", "score", "label")
    }
    frame_of_time = dict(zip(rec.frame_times.tolist(), rec.frame_ids.tolist(), strict=True))
    for g in range(n_ghost):
        seed_row = int(rng.integers(0, n))
        start_k = int(np.searchsorted(times, ts[seed_row]))
        length_k = max(1, round(rng.uniform(*p.ghost_s) / dt))
        ks = np.arange(start_k, min(start_k + length_k, times.size))
        ang = rng.uniform(-np.pi, np.pi)
        off = p.ghost_offset_m * np.array([np.cos(ang), np.sin(ang)])
        ratio = rng.uniform(*p.ghost_speed_ratio)
        gvx, gvy = rec.vx[seed_row], rec.vy[seed_row]
        gvx = 0.0 if not np.isfinite(gvx) else gvx * ratio
        gvy = 0.0 if not np.isfinite(gvy) else gvy * ratio
        gt = times[ks]
        el = gt - gt[0]
        k = ks.size
        g_parts["t"].append(gt)
        g_parts["frame"].append(np.array([frame_of_time[v] for v in gt.tolist()], dtype=np.int64))
        g_parts["x"].append(
            rec.x[seed_row] + off[0] + gvx * el + rng.normal(0, 1, k) * p.pos_sigma_m
        )
        g_parts["y"].append(
            rec.y[seed_row] + off[1] + gvy * el + rng.normal(0, 1, k) * p.pos_sigma_m
        )
        g_parts["yaw"].append(
            np.full(k, np.arctan2(gvy, gvx) if (gvx or gvy) else rec.yaw[seed_row])
        )
        g_parts["vx"].append(np.full(k, gvx))
        g_parts["vy"].append(np.full(k, gvy))
        g_parts["cls"].append(np.full(k, rec.cls[seed_row]))
        g_parts["size"].append(
            np.tile([rec.length[seed_row], rec.width[seed_row], rec.height[seed_row]], (k, 1))
            * rng.uniform(0.5, 1.0)
        )
        g_parts["score"].append(rng.uniform(*p.score_ghost, k))
        g_parts["label"].append(np.full(k, f"\x01ghost\x00{g}"))
    if n_ghost:
        cat = {k: np.concatenate(v) for k, v in g_parts.items()}
        ts_all = np.concatenate([ts[rows], cat["t"]])
        frame_all = np.concatenate([rec.frame[rows], cat["frame"]])
        x = np.concatenate([x, cat["x"]])
        y = np.concatenate([y, cat["y"]])
        yaw = np.concatenate([yaw, cat["yaw"]])
        vx = np.concatenate([vx, cat["vx"]])
        vy = np.concatenate([vy, cat["vy"]])
        cls = np.concatenate([rec.cls[rows], cat["cls"]])
        size = np.concatenate([size, cat["size"]])
        score = np.concatenate([score, cat["score"]])
        label = np.concatenate([label, cat["label"]])
        src_all = np.concatenate([src_names, np.full(cat["t"].size, "")])
    else:
        ts_all, frame_all, cls, src_all = ts[rows], rec.frame[rows], rec.cls[rows], src_names

    # renumber: "1", "2", ... by first appearance (time, then label)
    uniq, inv = np.unique(label, return_inverse=True)
    inv = inv.reshape(-1)
    first_t = np.full(uniq.size, np.inf)
    np.minimum.at(first_t, inv, ts_all)
    last_t = np.full(uniq.size, -np.inf)
    np.maximum.at(last_t, inv, ts_all)
    order = np.lexsort((uniq, first_t))
    number = np.empty(uniq.size, dtype=np.int64)
    number[order] = np.arange(1, uniq.size + 1)
    out_ids = number.astype(str)
    src_of = np.empty(uniq.size, dtype=object)
    src_of[inv] = src_all
    z = rec.z[rows] if np.isfinite(rec.z).any() else None
    if z is not None and n_ghost:
        z = np.concatenate([z, cat["size"][:, 2] / 2.0])
    noisy = Recording.from_columns(
        ts_all,
        out_ids[inv],
        x,
        y,
        classes=np.asarray(CLASS_NAMES, dtype=object)[cls],
        frame=frame_all,
        z=z,
        yaw=yaw,
        length=size[:, 0],
        width=size[:, 1],
        height=size[:, 2],
        vx=vx,
        vy=vy,
        score=score,
        source=rec.source,
    )
    id_map = IdMap(
        output_id=out_ids[order],
        source_id=src_of[order].astype(str),
        first_time=first_t[order],
        last_time=last_t[order],
    )
    counts = {
        "detections_dropped": int(n - m),
        "id_switches": int(sw_owner.size),
        "gaps": int(gap_owner.size),
        "ghost_tracks": n_ghost,
        "ghost_detections": int(ts_all.size - m),
    }
    return NoisyRecording(noisy, id_map, counts)
