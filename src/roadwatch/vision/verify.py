"""Image verification of accident candidates: per-camera evidence, temporal confirmation, fusion.

The rules raise a candidate at a place and time (and name the vehicles involved). For each camera
the candidate's 3D region (the involved vehicles' boxes and a disc of ``region_radius_m`` around
its location) is projected through the camera's calibration into an image rectangle; an image
detection *supports* the candidate only where it overlaps that rectangle (intersection over the
smaller of the two boxes at least ``min_overlap``), its bottom edge stands on the candidate's
footprint on the road (so a box of something nearer or farther along the same line of sight does
not count) and its score is at least ``confidence`` (the paper: 0.8). A camera *confirms* when it supports the candidate in at least
``min_consecutive_frames`` consecutive frames (the paper: 3; a frame without support, or without
an image, breaks the run). The candidate is confirmed when at least ``min_cameras`` cameras
confirm. Cameras that cannot see the region are not asked.

The verifier only reads the frames in a window around each candidate, caches the detections of
every (camera, frame) it has run, stops a candidate as soon as it is decided, and runs the
detector on all cameras of one frame in one batch. It knows no files: images come from an
:class:`ImageSource` (a folder reader lives in :mod:`roadwatch.io.images`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from roadwatch.config import VisionConfig
from roadwatch.vision.camera import Camera
from roadwatch.vision.decode import Detections

#: Points on the disc around a candidate's location that are projected (its outline), count.
DISC_POINTS = 12
#: Height of the candidate region above the road, m (vehicles, debris, smoke).
REGION_HEIGHT_M = 2.0
#: How far a box's bottom edge may lie outside the candidate's ground band, as a share of the
#: box's height (loose boxes, occluded wheels).
BOTTOM_TOLERANCE = 0.25

Detector = Callable[[Sequence[np.ndarray]], list[Detections]]


class ImageSource(Protocol):
    """Where the verifier gets images: calibrated cameras and their frames.

    ``cameras``: name -> :class:`Camera` (label frame = the recording's map frame);
    ``frames(camera)``: sorted int64 array of the frames that have an image, as positions ``k``
    into the recording's frames (``recording.frame_ids[k]``, ``recording.frame_times[k]``);
    ``load(camera, frame)``: that image as ``(H, W, 3)`` uint8 RGB.
    """

    @property
    def cameras(self) -> Mapping[str, Camera]: ...

    def frames(self, camera: str) -> np.ndarray: ...

    def load(self, camera: str, frame: int) -> np.ndarray: ...


@dataclass(frozen=True, eq=False)
class Candidate:
    """What the verifier checks: ``frame`` / ``time_s`` where the rules raised it, location ``x, y``
    (``z``) m in the map frame, and the involved vehicles' boxes ``(k, 7)``: centre x, y, z m,
    yaw rad, length, width, height m (may be empty)."""

    frame: int
    time_s: float
    x: float
    y: float
    z: float = 0.0
    boxes: np.ndarray = field(default_factory=lambda: np.zeros((0, 7)))


@dataclass(frozen=True)
class CameraEvidence:
    """One camera's answer: ``frames`` checked, ``best_run`` longest run of supported consecutive
    frames, ``confirmed_frame`` the frame where the run reached the required length (``None``
    when it did not), ``score`` mean best supporting score over that run (0..1)."""

    camera: str
    frames: int
    best_run: int
    confirmed_frame: int | None
    score: float


@dataclass(frozen=True)
class Verification:
    """The verdict on one candidate: ``confirmed``; ``seen`` (some camera saw the region and had
    images in the window); ``confidence`` 0..1 (mean score of the confirming cameras, else the
    best score seen); ``confirmed_frame`` the frame where the last needed camera confirmed;
    ``cameras`` the evidence per camera that was asked; ``frames_run`` detector calls it cost."""

    confirmed: bool
    seen: bool
    confidence: float
    confirmed_frame: int | None
    cameras: tuple[CameraEvidence, ...]
    frames_run: int

    def to_details(self) -> dict:
        return {
            "confirmed": self.confirmed,
            "seen": self.seen,
            "confidence": round(self.confidence, 4),
            "confirmed_frame": self.confirmed_frame,
            "cameras": {
                c.camera: {
                    "frames": c.frames,
                    "best_run": c.best_run,
                    "confirmed_frame": c.confirmed_frame,
                }
                for c in self.cameras
            },
        }


# ------------------------------------------------------------------------------- pure functions


def overlap_share(boxes: np.ndarray, region: np.ndarray) -> np.ndarray:
    """Intersection of each box ``(n, 4)`` with ``region`` ``(4,)`` (x1, y1, x2, y2 px) over the
    smaller of the two areas; 0..1, 0 where either is empty."""
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    r = np.asarray(region, dtype=np.float64).reshape(4)
    w = np.clip(np.minimum(b[:, 2], r[2]) - np.maximum(b[:, 0], r[0]), 0.0, None)
    h = np.clip(np.minimum(b[:, 3], r[3]) - np.maximum(b[:, 1], r[1]), 0.0, None)
    inter = w * h
    area_b = np.clip(b[:, 2] - b[:, 0], 0, None) * np.clip(b[:, 3] - b[:, 1], 0, None)
    area_r = max(0.0, r[2] - r[0]) * max(0.0, r[3] - r[1])
    smaller = np.minimum(area_b, area_r)
    out = np.zeros(len(b))
    np.divide(inter, smaller, out=out, where=smaller > 0)
    return out


def support_score(
    det: Detections,
    region: np.ndarray,
    *,
    confidence: float,
    min_overlap: float,
    ground: tuple[float, float] | None = None,
) -> float:
    """Best score of the detections that support ``region`` (score >= ``confidence``, overlap
    share >= ``min_overlap`` and, with ``ground`` = the image rows (v_min, v_max) px where the
    candidate meets the road, the box's bottom edge within them up to :data:`BOTTOM_TOLERANCE`
    of its height: a box standing on the road nearer or farther away is another object);
    0.0 when none does."""
    if len(det) == 0:
        return 0.0
    ok = (det.scores >= confidence) & (overlap_share(det.boxes, region) >= min_overlap)
    if ground is not None:
        tol = BOTTOM_TOLERANCE * (det.boxes[:, 3] - det.boxes[:, 1])
        ok &= (det.boxes[:, 3] >= ground[0] - tol) & (det.boxes[:, 3] <= ground[1] + tol)
    return float(det.scores[ok].max()) if ok.any() else 0.0


def ground_band(camera: Camera, cand: Candidate, *, radius_m: float) -> tuple[float, float] | None:
    """Image rows (v_min, v_max) px of the candidate's footprint on the road: the disc of
    ``radius_m`` and the bottoms of its vehicles' boxes; ``None`` when none of it is in front."""
    a = np.linspace(0.0, 2 * np.pi, DISC_POINTS, endpoint=False)
    pts = np.column_stack(
        [cand.x + radius_m * np.cos(a), cand.y + radius_m * np.sin(a), np.full(DISC_POINTS, cand.z)]
    )
    if len(cand.boxes):
        b = np.asarray(cand.boxes, dtype=np.float64).reshape(-1, 7)
        corners = Camera.box_corners(*b.T)
        bottoms = corners[:, :, 2] <= corners[:, :, 2].min(axis=1, keepdims=True) + 1e-9
        pts = np.vstack([pts, corners[bottoms]])
    uv, front, _ = camera.project(pts)
    if not front.any():
        return None
    v = uv[front, 1]
    return float(v.min()), float(v.max())


def candidate_region(camera: Camera, cand: Candidate, *, radius_m: float) -> np.ndarray | None:
    """The candidate's image rectangle (x1, y1, x2, y2 px, clipped to the image) in ``camera``:
    the involved boxes and a disc of ``radius_m`` around the location, from the road up to
    :data:`REGION_HEIGHT_M`. ``None`` when no part of it is in front of the camera and in the image."""
    a = np.linspace(0.0, 2 * np.pi, DISC_POINTS, endpoint=False)
    ring = np.column_stack([cand.x + radius_m * np.cos(a), cand.y + radius_m * np.sin(a)])
    pts = np.vstack(
        [
            np.column_stack([ring, np.full(DISC_POINTS, cand.z)]),
            np.column_stack([ring, np.full(DISC_POINTS, cand.z + REGION_HEIGHT_M)]),
        ]
    )
    if len(cand.boxes):
        b = np.asarray(cand.boxes, dtype=np.float64).reshape(-1, 7)
        pts = np.vstack([pts, Camera.box_corners(*b.T).reshape(-1, 3)])
    uv, front, _ = camera.project(pts)
    if not front.any():
        return None
    uv = uv[front]
    x1, y1 = uv.min(axis=0)
    x2, y2 = uv.max(axis=0)
    x1, x2 = max(0.0, x1), min(float(camera.width_px), x2)
    y1, y2 = max(0.0, y1), min(float(camera.height_px), y2)
    if x2 <= x1 or y2 <= y1:
        return None
    return np.array([x1, y1, x2, y2])


def confirm_run(
    frames: np.ndarray, supported: np.ndarray, min_consecutive: int
) -> tuple[int, int | None]:
    """Temporal confirmation over one camera's checked ``frames`` (sorted int indices) with a
    ``supported`` flag each. A run is a stretch of supported frames whose indices follow one
    another (+1); a missing index or an unsupported frame ends it. Returns (longest run, frame
    index where a run first reached ``min_consecutive``, or ``None``)."""
    f = np.asarray(frames, dtype=np.int64)
    s = np.asarray(supported, dtype=bool)
    if f.size == 0:
        return 0, None
    # run id increases wherever the chain breaks
    breaks = np.ones(f.size, dtype=bool)
    breaks[1:] = (np.diff(f) != 1) | ~s[1:] | ~s[:-1]
    run_id = np.cumsum(breaks)
    # position within the run (only meaningful where supported)
    start_idx = np.flatnonzero(breaks)
    pos = np.arange(f.size) - start_idx[run_id - 1] + 1
    length = np.where(s, pos, 0)
    best = int(length.max())
    hit = np.flatnonzero(length >= max(1, int(min_consecutive)))
    return best, (int(f[hit[0]]) if hit.size else None)


# --------------------------------------------------------------------------------- the verifier


class Verifier:
    """Verifies candidates against images; ``stats`` counts the frames and detector images run.

    ``detector``: images -> detections (e.g. :meth:`OnnxDetector.detect`); ``source``: the
    :class:`ImageSource`; ``frame_times``: timestamp (s) of each recording frame index, to turn
    the config's windows in seconds into frames.
    """

    def __init__(
        self,
        detector: Detector,
        source: ImageSource,
        config: VisionConfig,
        frame_times: np.ndarray,
    ) -> None:
        self.detector = detector
        self.source = source
        self.config = config
        self.frame_times = np.asarray(frame_times, dtype=np.float64)
        self._cache: dict[tuple[str, int], Detections] = {}
        self._frames = {
            name: np.asarray(source.frames(name), dtype=np.int64) for name in source.cameras
        }
        self.images_run = 0
        self.frames_run: set[int] = set()

    def detections(self, frame: int, cameras: Sequence[str]) -> dict[str, Detections]:
        """Detections of ``frame`` in ``cameras`` (one batched detector call for the missing ones)."""
        todo = [c for c in cameras if (c, frame) not in self._cache]
        if todo:
            images = [self.source.load(c, frame) for c in todo]
            for c, det in zip(todo, self.detector(images), strict=True):
                self._cache[(c, frame)] = det
            self.images_run += len(todo)
            self.frames_run.add(int(frame))
        return {c: self._cache[(c, frame)] for c in cameras}

    def window(self, cand: Candidate) -> tuple[float, float]:
        return cand.time_s - self.config.window_before_s, cand.time_s + self.config.window_after_s

    def verify(self, cand: Candidate) -> Verification:
        """Check one candidate (see the module docstring)."""
        cfg = self.config
        t0, t1 = self.window(cand)
        regions: dict[str, np.ndarray] = {}
        bands: dict[str, tuple[float, float] | None] = {}
        frames: dict[str, np.ndarray] = {}
        for name, cam in self.source.cameras.items():
            region = candidate_region(cam, cand, radius_m=cfg.region_radius_m)
            if region is None:
                continue
            fr = self._frames[name]
            fr = fr[(fr >= 0) & (fr < len(self.frame_times))]
            fr = fr[(self.frame_times[fr] >= t0) & (self.frame_times[fr] <= t1)]
            if fr.size:
                regions[name], frames[name] = region, fr
                bands[name] = ground_band(cam, cand, radius_m=cfg.region_radius_m)
        before = self.images_run
        if not regions:
            return Verification(False, False, 0.0, None, (), 0)
        all_frames = np.unique(np.concatenate(list(frames.values())))
        scores: dict[str, list[float]] = {c: [] for c in regions}
        checked: dict[str, list[int]] = {c: [] for c in regions}
        confirmed_at: dict[str, int] = {}
        need = max(1, cfg.min_cameras)
        has_image = {c: set(frames[c].tolist()) for c in regions}
        decided_frame: int | None = None
        for f in all_frames.tolist():
            open_cams = [c for c in regions if c not in confirmed_at and f in has_image[c]]
            if not open_cams:
                continue
            dets = self.detections(int(f), open_cams)
            for c in open_cams:
                checked[c].append(int(f))
                scores[c].append(
                    support_score(
                        dets[c],
                        regions[c],
                        confidence=cfg.confidence,
                        min_overlap=cfg.min_overlap,
                        ground=bands[c],
                    )
                )
                _best, at = confirm_run(
                    np.array(checked[c]), np.array(scores[c]) > 0, cfg.min_consecutive_frames
                )
                if at is not None:
                    confirmed_at[c] = at
            if len(confirmed_at) >= need:
                decided_frame = int(f)
                break
            # cannot reach min_cameras any more: stop early
            remaining = [c for c in regions if c not in confirmed_at and frames[c][-1] > f]
            if len(confirmed_at) + len(remaining) < need:
                break
        evidence = []
        for c in regions:
            ok = np.array(scores[c]) > 0
            best, at = confirm_run(
                np.array(checked[c], dtype=np.int64), ok, cfg.min_consecutive_frames
            )
            run_scores = np.array(scores[c])[ok]
            evidence.append(
                CameraEvidence(
                    c, len(checked[c]), best, at, float(run_scores.mean()) if ok.any() else 0.0
                )
            )
        confirmed = len(confirmed_at) >= need
        conf_scores = [e.score for e in evidence if e.confirmed_frame is not None]
        if conf_scores:
            confidence = float(np.mean(conf_scores))
        else:
            confidence = float(max((max(s) for s in scores.values() if s), default=0.0))
        return Verification(
            confirmed=confirmed,
            seen=True,
            confidence=confidence,
            confirmed_frame=decided_frame if confirmed else None,
            cameras=tuple(evidence),
            frames_run=self.images_run - before,
        )
