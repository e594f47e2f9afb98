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
confirm.

A camera *sees* the candidate when the candidate's place — the disc of ``region_radius_m``
from the road up to :data:`REGION_HEIGHT_M` — lies in front of it, at least
``min_visible_share`` of that place's image rectangle falls inside the image, and the
rectangle must be at least ``min_region_px`` tall in the *network input* (image pixels times the
letterbox scale ``min(imgsz / width, imgsz / height)``). A camera on which the place is a few
pixels tall, or that shows only a sliver of it at the image border, could not have seen a wreck
there: its silence is "could not see it", not "saw no accident". Such a camera is still asked
(its detections may confirm: a wreck found there is evidence), but it does not make the
candidate *seen*; when no camera can see the candidate and none confirms, the verdict is
``seen = False`` and the rules' verdict stands.

The verifier only reads the frames in a window around each candidate, caches the detections of
every (camera, frame) it has run, stops a candidate as soon as it is decided, and runs the
detector on all cameras of one frame in one batch. It does not run every frame of the window:
any run of ``k = min_consecutive_frames`` consecutive frames holds exactly one frame of every
``k``-th (counted from the window's first frame), so only those are searched, and a supported
one is extended to its neighbours (at most ``k - 1`` frames each way). The verdict and the
confirmation frame are those of checking every frame; a candidate without support costs ``1/k``
of its window. It knows no files: images come from an :class:`ImageSource` (a folder reader
lives in :mod:`roadwatch.io.images`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, MutableMapping, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from roadwatch.config import VisionConfig
from roadwatch.vision.camera import Camera
from roadwatch.vision.decode import Detections
from roadwatch.vision.letterbox import Letterbox

#: Points on the disc around a candidate's location that are projected (its outline), count.
DISC_POINTS = 12
#: Height of the candidate region above the road, m (vehicles, debris, smoke).
REGION_HEIGHT_M = 2.0
#: How far a box's bottom edge may lie outside the candidate's ground band, as a share of the
#: box's height (loose boxes, occluded wheels).
BOTTOM_TOLERANCE = 0.25

Detector = Callable[[Sequence[np.ndarray]], list[Detections]]
#: Key of one image in a detection cache: (camera name, frame index of the image source).
CacheKey = tuple[str, int]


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
class Visibility:
    """How well one camera shows a candidate's place (the disc of ``region_radius_m`` up to
    :data:`REGION_HEIGHT_M`): ``height_px`` the height of its image rectangle inside the image,
    in network-input pixels (image pixels x letterbox scale; 0 when none of it is visible),
    ``visible_share`` the share of the rectangle's area inside the image (0..1; 0 when part of
    the place is behind the camera)."""

    camera: str
    height_px: float
    visible_share: float

    def sees(self, config: VisionConfig) -> bool:
        """Whether the camera counts as able to see the candidate under ``config``
        (``min_region_px``, ``min_visible_share``)."""
        return bool(
            self.visible_share > 0.0
            and self.height_px >= config.min_region_px
            and self.visible_share >= config.min_visible_share
        )


@dataclass(frozen=True)
class CameraEvidence:
    """One camera's answer: ``frames`` checked, ``best_run`` longest run of supported consecutive
    frames among those checked, ``confirmed_frame`` the frame where a run first reached the
    required length (``None`` when none did), ``score`` mean best supporting score over the
    supported frames checked (0..1)."""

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
    ``cameras`` the evidence per camera that was asked; ``frames_run`` detector calls it cost;
    ``not_seeing`` the cameras that show part of the candidate's place but too small or too
    clipped to count as seeing it (see :class:`Visibility`): asked, they may confirm, but their
    silence does not make the candidate ``seen``."""

    confirmed: bool
    seen: bool
    confidence: float
    confirmed_frame: int | None
    cameras: tuple[CameraEvidence, ...]
    frames_run: int
    not_seeing: tuple[Visibility, ...] = ()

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
            "not_seeing": {
                v.camera: {
                    "height_px": round(v.height_px, 2),
                    "visible_share": round(v.visible_share, 3),
                }
                for v in self.not_seeing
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


def input_scale(camera: Camera, input_px: int | None) -> float:
    """Letterbox scale from ``camera``'s image pixels to a network input of size ``input_px``
    (long side; square or rectangular, the scale is the same):
    ``min(input_px / width, input_px / height)``; 1.0 without an input size."""
    if not input_px:
        return 1.0
    return Letterbox.fit(camera.width_px, camera.height_px, int(input_px)).scale


def place_visibility(
    camera: Camera, cand: Candidate, *, radius_m: float, input_px: int | None = None
) -> Visibility:
    """How ``camera`` shows the candidate's place: the disc of ``radius_m`` around its location
    from the road up to :data:`REGION_HEIGHT_M` (not the vehicles' boxes, which may span their
    whole path through the window). Its rectangle is the hull of the projected points; its height
    inside the image is scaled to the network input of ``input_px`` px (see :func:`input_scale`).
    A place partly behind the camera has ``visible_share`` 0."""
    a = np.linspace(0.0, 2 * np.pi, DISC_POINTS, endpoint=False)
    ring = np.column_stack([cand.x + radius_m * np.cos(a), cand.y + radius_m * np.sin(a)])
    pts = np.vstack(
        [
            np.column_stack([ring, np.full(DISC_POINTS, cand.z)]),
            np.column_stack([ring, np.full(DISC_POINTS, cand.z + REGION_HEIGHT_M)]),
        ]
    )
    uv, front, _ = camera.project(pts)
    if not front.all():
        return Visibility(camera.name, 0.0, 0.0)
    (x1, y1), (x2, y2) = uv.min(axis=0), uv.max(axis=0)
    area = (x2 - x1) * (y2 - y1)
    cx1, cx2 = max(0.0, x1), min(float(camera.width_px), x2)
    cy1, cy2 = max(0.0, y1), min(float(camera.height_px), y2)
    if cx2 <= cx1 or cy2 <= cy1 or area <= 0:
        return Visibility(camera.name, 0.0, 0.0)
    share = float((cx2 - cx1) * (cy2 - cy1) / area)
    return Visibility(camera.name, float((cy2 - cy1) * input_scale(camera, input_px)), share)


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
    the config's windows in seconds into frames; ``input_px``: the detector's network input
    size (long side), px (for ``min_region_px``; ``None``: the region is measured in image pixels);
    ``cache``: a mapping (camera, frame) -> detections to share between verifiers on the same
    images (a fresh dict by default).
    """

    def __init__(
        self,
        detector: Detector,
        source: ImageSource,
        config: VisionConfig,
        frame_times: np.ndarray,
        *,
        input_px: int | None = None,
        cache: MutableMapping[CacheKey, Detections] | None = None,
    ) -> None:
        self.detector = detector
        self.source = source
        self.config = config
        self.frame_times = np.asarray(frame_times, dtype=np.float64)
        self.input_px = int(input_px) if input_px else None
        self._cache: MutableMapping[CacheKey, Detections] = {} if cache is None else cache
        self._frames = {
            name: np.asarray(source.frames(name), dtype=np.int64) for name in source.cameras
        }
        self._needed: set[CacheKey] = set()
        #: Images the detector actually ran on here (the others came from a shared ``cache``).
        self.images_computed = 0
        #: Distinct frames this verifier needed detections of (whether computed or cached).
        self.frames_run: set[int] = set()

    @property
    def images_run(self) -> int:
        """Distinct images (camera, frame) this verifier needed detections of: the detector's
        cost when its cache is its own."""
        return len(self._needed)

    def detections(self, frame: int, cameras: Sequence[str]) -> dict[str, Detections]:
        """Detections of ``frame`` in ``cameras`` (one batched detector call for the missing ones)."""
        frame = int(frame)
        todo = [c for c in cameras if (c, frame) not in self._cache]
        if todo:
            images = [self.source.load(c, frame) for c in todo]
            for c, det in zip(todo, self.detector(images), strict=True):
                self._cache[(c, frame)] = det
            self.images_computed += len(todo)
        if cameras:
            self._needed.update((c, frame) for c in cameras)
            self.frames_run.add(frame)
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
        blind: list[Visibility] = []
        for name, cam in self.source.cameras.items():
            region = candidate_region(cam, cand, radius_m=cfg.region_radius_m)
            if region is None:
                continue
            vis = place_visibility(cam, cand, radius_m=cfg.region_radius_m, input_px=self.input_px)
            if vis.height_px <= 0:  # the place is behind the camera or out of the image
                continue
            fr = self._frames[name]
            fr = fr[(fr >= 0) & (fr < len(self.frame_times))]
            fr = fr[(self.frame_times[fr] >= t0) & (self.frame_times[fr] <= t1)]
            if not vis.sees(cfg):
                blind.append(vis)
            if fr.size:
                regions[name], frames[name] = region, fr
                bands[name] = ground_band(cam, cand, radius_m=cfg.region_radius_m)
        before = self.images_run
        blind_names = {b.camera for b in blind}
        seeing = [c for c in regions if c not in blind_names]
        if not regions:
            return Verification(False, False, 0.0, None, (), 0, tuple(blind))
        all_frames = np.unique(np.concatenate(list(frames.values())))
        k = max(1, cfg.min_consecutive_frames)
        need = max(1, cfg.min_cameras)
        # Any run of k consecutive frame indices holds exactly one index = first (mod k): only
        # those frames are searched, and a supported one is extended to its neighbours.
        samples = all_frames[(all_frames - all_frames[0]) % k == 0]
        has_image = {c: set(frames[c].tolist()) for c in regions}
        score_at: dict[str, dict[int, float]] = {c: {} for c in regions}
        confirmed_at: dict[str, int] = {}

        def support(c: str, f: int, det: Detections | None = None) -> float:
            if f not in score_at[c]:
                det = det if det is not None else self.detections(f, [c])[c]
                score_at[c][f] = support_score(
                    det,
                    regions[c],
                    confidence=cfg.confidence,
                    min_overlap=cfg.min_overlap,
                    ground=bands[c],
                )
            return score_at[c][f]

        def supported(c: str, f: int) -> bool:
            return f in has_image[c] and support(c, f) > 0

        decided_frame: int | None = None
        for s in samples.tolist():
            open_cams = [c for c in regions if c not in confirmed_at and s in has_image[c]]
            dets = self.detections(s, [c for c in open_cams if s not in score_at[c]])
            for c in open_cams:
                if support(c, s, dets.get(c)) <= 0:
                    continue
                # a run through s starts at most k - 1 frames earlier (one reaching further
                # back holds the previous sample, and would have confirmed there)
                a = s
                while s - a < k - 1 and supported(c, a - 1):
                    a -= 1
                e = s
                while e - a < k - 1 and supported(c, e + 1):
                    e += 1
                if e - a + 1 >= k:
                    confirmed_at[c] = a + k - 1
            if len(confirmed_at) >= need:
                # cameras not confirmed yet can only confirm at or after the next sample
                decided_frame = sorted(confirmed_at.values())[need - 1]
                break
            # cannot reach min_cameras any more: stop early
            remaining = [c for c in regions if c not in confirmed_at and frames[c][-1] > s]
            if len(confirmed_at) + len(remaining) < need:
                break
        evidence = []
        for c in regions:
            checked = np.array(sorted(score_at[c]), dtype=np.int64)
            sc = np.array([score_at[c][f] for f in checked.tolist()], dtype=np.float64)
            best, _ = confirm_run(checked, sc > 0, k)
            mean = float(sc[sc > 0].mean()) if (sc > 0).any() else 0.0
            evidence.append(CameraEvidence(c, checked.size, best, confirmed_at.get(c), mean))
        confirmed = len(confirmed_at) >= need
        conf_scores = [e.score for e in evidence if e.confirmed_frame is not None]
        if conf_scores:
            confidence = float(np.mean(conf_scores))
        else:
            confidence = max((max(v.values()) for v in score_at.values() if v), default=0.0)
        return Verification(
            confirmed=confirmed,
            seen=bool(seeing) or confirmed,
            confidence=confidence,
            confirmed_frame=decided_frame if confirmed else None,
            cameras=tuple(evidence),
            frames_run=self.images_run - before,
            not_seeing=tuple(blind),
        )
