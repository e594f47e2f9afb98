"""The hybrid detector: rules on every frame, the image verifier only around their candidates.

Modes (the paper's two rows plus their combination):

* ``rules``: the rule detector alone (:func:`roadwatch.pipeline.detect.detect`).
* ``vision``: the image detector alone, on every frame of every camera: detections at
  ``confidence`` linked from frame to frame by overlap, an accident where a chain reaches
  ``min_consecutive_frames``; its place is the ground point below the box (through the camera
  calibration), chains of several cameras close in space and time are one event.
* ``hybrid``: the rules run on every frame; each counting rule event of a type in
  ``candidate_types`` (accidents — with ``check_withdrawn`` also those the rules withdrew — and
  e.g. standing vehicles) is checked by the
  :class:`~roadwatch.vision.verify.Verifier` in a window around it. A rule accident the images
  confirm is ``confirmed`` with ``sources ["rules", "vision"]``; one that cameras saw without
  evidence is ``withdrawn``; one no camera could see keeps the rules' verdict — a camera on
  which the candidate's place is less than ``min_region_px`` tall in the network input, or
  clipped by the image border to less than ``min_visible_share``, does not count as seeing it
  (:class:`~roadwatch.vision.verify.Visibility`; its detections may still confirm). A confirmed
  non-accident candidate (a vehicle standing in a lane after a crash) adds an accident event.
  A candidate raised at the place of an accident the images confirmed (within
  ``merge_distance_m``), up to ``site_hold_s`` after the confirmation, is that accident —
  wrecks stay; a standing vehicle there, or the same wreck under a new track id, is not a new
  accident — and costs no images. The verifier's cost
  scales with the number of candidates, not with the frames.

Fused confidence (hybrid): ``1 - (1 - c_rules) (1 - c_vision)`` (noisy-or; a rule event without a
confidence counts :data:`RULES_PRIOR`).
"""

from __future__ import annotations

from collections.abc import MutableMapping, Sequence
from dataclasses import dataclass

import numpy as np

from roadwatch.config import Config, VisionConfig
from roadwatch.events import Event
from roadwatch.recording import Recording
from roadwatch.vision.camera import Camera
from roadwatch.vision.decode import Detections
from roadwatch.vision.verify import (
    CacheKey,
    Candidate,
    Detector,
    ImageSource,
    Verification,
    Verifier,
    overlap_share,
)

MODES: tuple[str, ...] = ("rules", "vision", "hybrid")
#: Confidence of a rule event that carries none, 0..1 (for the fused confidence).
RULES_PRIOR = 0.5
#: Radius around a vision event's ground point within which vehicles are named in it, m.
TRACK_RADIUS_M = 6.0
SOURCE_RULES, SOURCE_VISION = "rules", "vision"


@dataclass(frozen=True)
class HybridResult:
    """Events of one run and what the image stage cost: ``frames_verified`` distinct frames the
    image detector ran on, ``images_run`` images (frames x cameras), ``candidates`` checked."""

    events: list[Event]
    mode: str
    frames_total: int
    frames_verified: int
    images_run: int
    candidates: int

    @property
    def verified_share(self) -> float:
        """Share of the recording's frames the image detector ran on, 0..1."""
        return self.frames_verified / self.frames_total if self.frames_total else 0.0


def fuse(rule_conf: float | None, vision_conf: float) -> float:
    """Noisy-or of the two confidences, 0..1."""
    c = RULES_PRIOR if rule_conf is None else float(rule_conf)
    return float(1.0 - (1.0 - c) * (1.0 - float(vision_conf)))


def frame_at(recording: Recording, time_s: float) -> int:
    """Position of the recording frame nearest ``time_s``."""
    t = recording.frame_times
    k = int(np.clip(np.searchsorted(t, time_s), 0, len(t) - 1))
    if k > 0 and abs(t[k - 1] - time_s) <= abs(t[k] - time_s):
        k -= 1
    return k


def track_boxes(recording: Recording, track_ids: Sequence[str], time_s: float) -> np.ndarray:
    """Boxes ``(k, 7)`` (centre x, y, z m, yaw rad, length, width, height m) of the named tracks
    at their detection nearest ``time_s``; z is the box centre (height / 2 above the road when the
    recording gives no z); yaw from the motion where the recording gives none."""
    names = recording.track_names.astype(str)
    index = {n: i for i, n in enumerate(names)}
    out = []
    for tid in track_ids:
        i = index.get(str(tid))
        if i is None:
            continue
        sl = recording.track_slice(i)
        ts = recording.timestamp[sl]
        j = sl.start + int(np.argmin(np.abs(ts - time_s)))
        yaw = recording.yaw[j]
        if not np.isfinite(yaw):
            vx, vy = recording.vx[j], recording.vy[j]
            yaw = float(np.arctan2(vy, vx)) if np.isfinite(vx) and np.isfinite(vy) else 0.0
        z = recording.z[j]
        zc = z if np.isfinite(z) else recording.height[j] / 2
        out.append(
            [
                recording.x[j],
                recording.y[j],
                zc,
                yaw,
                recording.length[j],
                recording.width[j],
                recording.height[j],
            ]
        )
    return np.asarray(out, dtype=np.float64).reshape(-1, 7)


#: Times across the verification window at which the involved vehicles' boxes are taken.
WINDOW_SAMPLES = 6


def candidate_of(recording: Recording, event: Event, cfg: VisionConfig | None = None) -> Candidate:
    """The verifier's candidate for a rule event: raised at ``candidate_time`` (else
    ``detected_time``, else ``start_time``), at the event's place, with its vehicles' boxes at
    :data:`WINDOW_SAMPLES` times across the verification window of ``cfg`` (wrecks slide after
    the impact: the region covers their path), or at that time only without ``cfg``."""
    t = event.candidate_time if event.candidate_time is not None else event.detected_time
    if t is None:
        t = event.start_time
    if cfg is None:
        boxes = track_boxes(recording, event.track_ids, t)
    else:
        times = np.linspace(t - cfg.window_before_s, t + cfg.window_after_s, WINDOW_SAMPLES)
        boxes = np.vstack([track_boxes(recording, event.track_ids, float(u)) for u in times])
    return Candidate(
        frame=frame_at(recording, t),
        time_s=float(t),
        x=event.x,
        y=event.y,
        boxes=boxes,
    )


def _types(cfg: VisionConfig) -> tuple[str, ...]:
    return tuple(t.strip() for t in cfg.candidate_types.split(",") if t.strip())


def verify_events(
    recording: Recording,
    events: Sequence[Event],
    verifier: Verifier,
    cfg: VisionConfig,
) -> tuple[list[Event], int]:
    """Apply the image verdicts to rule events (see the module docstring); returns the events and
    the number of candidates checked."""
    types = _types(cfg)
    out: list[Event] = []
    added: list[Event] = []
    n = 0
    checked: list[tuple[Candidate, Verification]] = []
    # places the images confirmed an accident at: (x, y, time confirmed s, list, index)
    sites: list[tuple[float, float, float, list[Event], int]] = []
    order = sorted(range(len(events)), key=lambda i: _raised_at(events[i]))
    for i in order:
        ev = events[i]
        # accidents the rules withdrew are re-checked with ``check_withdrawn`` (the rules may
        # have withdrawn a true one); other candidates only while they count
        recheck = ev.type == "accident" and cfg.check_withdrawn
        if ev.type not in types or (not ev.counts and not recheck):
            out.append(ev if ev.sources else ev.with_(sources=(SOURCE_RULES,)))
            continue
        site = _site_of(ev, sites, cfg)
        if site is not None:
            # a candidate at a confirmed accident's place, later: that accident (no new images)
            lst, k = site
            acc = lst[k]
            tracks = acc.track_ids
            if ev.type == "accident":
                tracks = tuple(dict.fromkeys(acc.track_ids + ev.track_ids))
            lst[k] = acc.with_(
                track_ids=tracks,
                end_time=max(acc.end_time, ev.end_time),
                details={
                    **acc.details,
                    "site_candidates": acc.details.get("site_candidates", 0) + 1,
                },
            )
            if ev.type != "accident":
                site_note = {"vision": {"site_of_accident_at": round(acc.start_time, 3)}}
                out.append(
                    ev.with_(
                        sources=ev.sources or (SOURCE_RULES,), details={**ev.details, **site_note}
                    )
                )
            continue
        cand = candidate_of(recording, ev, cfg)
        v = _covered(cand, checked, verifier, cfg)
        if v is None:
            n += 1
            v = verifier.verify(cand)
            checked.append((cand, v))
        details = {**ev.details, "vision": v.to_details()}
        t_conf = (
            float(recording.frame_times[v.confirmed_frame])
            if v.confirmed_frame is not None
            else None
        )
        if ev.type == "accident":
            if v.confirmed:
                detected = max(
                    ev.detected_time if ev.detected_time is not None else ev.start_time, t_conf
                )
                out.append(
                    ev.with_(
                        status="confirmed",
                        sources=(SOURCE_RULES, SOURCE_VISION),
                        confidence=fuse(ev.confidence, v.confidence),
                        detected_time=detected,
                        end_time=max(ev.end_time, detected),
                        details=details,
                    )
                )
                sites.append((ev.x, ev.y, float(t_conf), out, len(out) - 1))
            elif v.seen:
                out.append(
                    ev.with_(
                        status="withdrawn", sources=(SOURCE_RULES, SOURCE_VISION), details=details
                    )
                )
            else:
                out.append(ev.with_(sources=ev.sources or (SOURCE_RULES,), details=details))
            continue
        out.append(ev.with_(sources=ev.sources or (SOURCE_RULES,), details=details))
        if v.confirmed and t_conf is not None:
            added.append(
                Event(
                    type="accident",
                    track_ids=ev.track_ids,
                    start_time=ev.start_time,
                    end_time=max(ev.end_time, t_conf),
                    x=ev.x,
                    y=ev.y,
                    detected_time=t_conf,
                    status="confirmed",
                    candidate_time=ev.detected_time
                    if ev.detected_time is not None
                    else ev.start_time,
                    lane_id=ev.lane_id,
                    confidence=fuse(ev.confidence, v.confidence),
                    sources=(SOURCE_RULES, SOURCE_VISION),
                    details={"candidate": ev.type, "vision": v.to_details()},
                )
            )
            sites.append((ev.x, ev.y, t_conf, added, len(added) - 1))
    return merge_accidents(out + added, cfg), n


def _site_of(
    ev: Event, sites: Sequence[tuple[float, float, float, list[Event], int]], cfg: VisionConfig
) -> tuple[list[Event], int] | None:
    """The confirmed accident whose place ``ev`` is at (within ``merge_distance_m``), raised after
    its confirmation and within ``site_hold_s`` of it; ``None`` when there is none."""
    t = _raised_at(ev)
    for x, y, t_conf, lst, k in sites:
        if (
            t_conf <= t <= t_conf + cfg.site_hold_s
            and np.hypot(ev.x - x, ev.y - y) <= cfg.merge_distance_m
        ):
            return lst, k
    return None


def _raised_at(ev: Event) -> float:
    for t in (ev.candidate_time, ev.detected_time):
        if t is not None:
            return t
    return ev.start_time


def _covered(
    cand: Candidate,
    checked: Sequence[tuple[Candidate, Verification]],
    verifier: Verifier,
    cfg: VisionConfig,
) -> Verification | None:
    """The verdict of an already checked candidate within ``merge_distance_m`` whose window holds
    this one's time (the same images answer both), else ``None``."""
    for prev, v in checked:
        t0, t1 = verifier.window(prev)
        if (
            t0 <= cand.time_s <= t1
            and np.hypot(cand.x - prev.x, cand.y - prev.y) <= cfg.merge_distance_m
        ):
            return v
    return None


def merge_accidents(events: Sequence[Event], cfg: VisionConfig) -> list[Event]:
    """Merge counting accident events that are one accident: intervals within ``merge_gap_s`` and
    places within ``merge_distance_m`` (or a shared track). Others pass unchanged, in order."""
    acc = [e for e in events if e.type == "accident" and e.counts]
    rest = [e for e in events if not (e.type == "accident" and e.counts)]
    acc.sort(key=lambda e: e.start_time)
    merged: list[Event] = []
    for e in acc:
        for k, m in enumerate(merged):
            near = np.hypot(e.x - m.x, e.y - m.y) <= cfg.merge_distance_m or bool(
                set(e.track_ids) & set(m.track_ids)
            )
            if near and e.start_time <= m.end_time + cfg.merge_gap_s:
                merged[k] = _union(m, e)
                break
        else:
            merged.append(e)
    return rest + merged


def _union(a: Event, b: Event) -> Event:
    def first(x, y):
        vals = [v for v in (x, y) if v is not None]
        return min(vals) if vals else None

    tracks = tuple(dict.fromkeys(a.track_ids + b.track_ids))
    sources = tuple(dict.fromkeys(a.sources + b.sources))
    conf = max((c for c in (a.confidence, b.confidence) if c is not None), default=None)
    return a.with_(
        track_ids=tracks,
        start_time=min(a.start_time, b.start_time),
        end_time=max(a.end_time, b.end_time),
        detected_time=first(a.detected_time, b.detected_time),
        candidate_time=first(a.candidate_time, b.candidate_time),
        confidence=conf,
        sources=sources,
        details={
            **b.details,
            **a.details,
            "merged": int(a.details.get("merged", 1)) + int(b.details.get("merged", 1)),
            "cameras": sorted(
                set(a.details.get("cameras", [])) | set(b.details.get("cameras", []))
            ),
        },
    )


# --------------------------------------------------------------------------------- vision only


def ground_point(camera: Camera, u: float, v: float, z: float = 0.0) -> tuple[float, float] | None:
    """Where the ray through pixel ``(u, v)`` meets the plane at height ``z`` (m), map frame;
    ``None`` when the ray does not reach it in front of the camera."""
    m = np.asarray(camera.matrix)
    a = np.column_stack([m[:, 0], m[:, 1], -np.array([u, v, 1.0])])
    b = -(m[:, 2] * z + m[:, 3])
    try:
        x, y, lam = np.linalg.solve(a, b)
    except np.linalg.LinAlgError:
        return None
    if lam <= 0:
        return None
    return float(x), float(y)


def vision_events(
    recording: Recording,
    detector: Detector,
    source: ImageSource,
    cfg: VisionConfig,
    *,
    cache: MutableMapping[CacheKey, Detections] | None = None,
) -> tuple[list[Event], Verifier]:
    """Vision-only accident events over every frame of every camera (module docstring);
    ``cache`` shares detections with other runs on the same images."""
    times = recording.frame_times
    verifier = Verifier(detector, source, cfg, times, cache=cache)
    cams = list(source.cameras)
    frames = {c: np.asarray(source.frames(c), dtype=np.int64) for c in cams}
    all_frames = (
        np.unique(np.concatenate([frames[c] for c in cams])) if cams else np.zeros(0, np.int64)
    )
    sets = {c: set(frames[c].tolist()) for c in cams}
    # chains per camera: [last_box, length, first_frame, last_frame, scores, boxes, confirmed_at]
    active: dict[str, list[list]] = {c: [] for c in cams}
    done: list[tuple[str, list]] = []
    for f in all_frames.tolist():
        here = [c for c in cams if f in sets[c]]
        dets = verifier.detections(f, here)
        for c in here:
            d = dets[c]
            keep = d.scores >= cfg.confidence
            boxes, scores = d.boxes[keep], d.scores[keep]
            alive = [ch for ch in active[c] if ch[3] == f - 1]
            done.extend((c, ch) for ch in active[c] if ch[3] != f - 1)
            used = np.zeros(len(boxes), dtype=bool)
            for ch in alive:
                if not len(boxes):
                    break
                share = np.where(used, 0.0, overlap_share(boxes, ch[0]))
                j = int(np.argmax(share))
                if share[j] >= cfg.min_overlap:
                    used[j] = True
                    ch[0], ch[1], ch[3] = boxes[j], ch[1] + 1, f
                    ch[4].append(float(scores[j]))
                    ch[5].append(boxes[j])
                    if ch[6] is None and ch[1] >= cfg.min_consecutive_frames:
                        ch[6] = f
            survivors = [ch for ch in alive if ch[3] == f]
            done.extend((c, ch) for ch in alive if ch[3] != f)
            for j in np.flatnonzero(~used):
                survivors.append(
                    [
                        boxes[j],
                        1,
                        f,
                        f,
                        [float(scores[j])],
                        [boxes[j]],
                        f if cfg.min_consecutive_frames <= 1 else None,
                    ]
                )
            active[c] = survivors
    for c in cams:
        done.extend((c, ch) for ch in active[c])
    raw: list[Event] = []
    for c, ch in done:
        if ch[6] is None:
            continue
        cam = source.cameras[c]
        b = np.median(np.asarray(ch[5]), axis=0)
        gp = ground_point(cam, (b[0] + b[2]) / 2, b[3])
        if gp is None:
            continue
        x, y = gp
        raw.append(
            Event(
                type="accident",
                track_ids=_tracks_near(recording, ch[2], x, y),
                start_time=float(times[ch[2]]),
                end_time=float(times[ch[3]]),
                x=x,
                y=y,
                detected_time=float(times[ch[6]]),
                status="confirmed",
                confidence=float(np.mean(ch[4])),
                sources=(SOURCE_VISION,),
                details={"cameras": [c], "frames": int(ch[1])},
            )
        )
    events = merge_accidents(raw, cfg)
    if cfg.min_cameras > 1:
        events = [e for e in events if len(set(e.details.get("cameras", []))) >= cfg.min_cameras]
    return events, verifier


def _tracks_near(recording: Recording, frame: int, x: float, y: float) -> tuple[str, ...]:
    rows = recording.frame_rows(frame)
    d = np.hypot(recording.x[rows] - x, recording.y[rows] - y)
    near = rows[d <= TRACK_RADIUS_M]
    return tuple(str(n) for n in recording.track_names[recording.track[near]])


# ------------------------------------------------------------------------------------- driver


def detector_input_px(detector: object, cfg: VisionConfig) -> int | None:
    """The detector's network input size (its long side), px: ``cfg.imgsz`` when set, else the ``imgsz`` of
    the detector object (or of the object a bound ``detect`` method belongs to, e.g.
    :class:`~roadwatch.vision.onnx_detector.OnnxDetector`); ``None`` when unknown (the verifier
    then measures regions in image pixels)."""
    if cfg.imgsz:
        return int(cfg.imgsz)
    for obj in (detector, getattr(detector, "__self__", None)):
        size = getattr(obj, "imgsz", None)
        if isinstance(size, int | np.integer) and size > 0:
            return int(size)
    return None


def run_hybrid(
    recording: Recording,
    lanes: object,
    config: Config,
    *,
    detector: Detector | None = None,
    images: ImageSource | None = None,
    mode: str = "hybrid",
    rule_events: Sequence[Event] | None = None,
    input_px: int | None = None,
    cache: MutableMapping[CacheKey, Detections] | None = None,
) -> HybridResult:
    """Run one mode on a recording (``lanes``: the :class:`~roadwatch.road.lanes.LaneMap`).

    ``rule_events`` reuses events the rules already produced (else they are computed);
    ``input_px`` is the detector's network input (default :func:`detector_input_px`);
    ``cache`` (camera, frame) -> detections shares the detector's work between runs on the
    same images (the result's ``frames_verified`` / ``images_run`` count what this run needed,
    whether computed or cached).
    """
    if mode not in MODES:
        raise ValueError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    n_frames = len(recording.frame_times)
    if mode != "rules" and (detector is None or images is None):
        raise ValueError(f"mode {mode!r} needs a detector and images")
    if mode == "vision":
        events, ver = vision_events(recording, detector, images, config.vision, cache=cache)
        return HybridResult(events, mode, n_frames, len(ver.frames_run), ver.images_run, 0)
    if rule_events is None:
        from roadwatch.pipeline.detect import detect

        rule_events = detect(recording, lanes, config)
    if mode == "rules":
        return HybridResult(list(rule_events), mode, n_frames, 0, 0, 0)
    if input_px is None:
        input_px = detector_input_px(detector, config.vision)
    verifier = Verifier(
        detector, images, config.vision, recording.frame_times, input_px=input_px, cache=cache
    )
    events, n = verify_events(recording, rule_events, verifier, config.vision)
    return HybridResult(events, mode, n_frames, len(verifier.frames_run), verifier.images_run, n)
