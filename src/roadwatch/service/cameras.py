"""The hybrid, live: camera images per site and camera, and the image verifier of ``vision/``
on the rule candidates, exactly as ``roadwatch detect --images`` applies it.

Images arrive as JPEG bodies with their timestamps (``POST …/cameras/{camera}/images``) and
wait in an :class:`ImageRing` per camera: the last images, at most ``image_buffer_bytes`` in
all (the oldest dropped), in memory only — images are evidence for a verdict, not a record;
the verdict is what the store keeps. A candidate of a ``vision.candidate_types`` type is
verified once the site's data clock has passed its verification window (``window_after_s``
after it was raised): the frames of the window, read back from the frame log, make a small
:class:`~roadwatch.recording.Recording`; each buffered image is matched to its nearest frame
(within half the median frame interval, as :mod:`roadwatch.io.images` matches files), and
:func:`roadwatch.vision.hybrid.verify_events` with the site's ONNX model gives the verdict.
"""

from __future__ import annotations

import io
import threading
import time
import warnings
from collections import deque
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image, UnidentifiedImageError

from roadwatch.config import VisionConfig
from roadwatch.errors import InputError
from roadwatch.events import Event
from roadwatch.recording import Recording
from roadwatch.vision.camera import Camera

#: Margin (s) of frames read around a verification window (for the vehicles' boxes).
WINDOW_MARGIN_S = 0.5
JPEG_MAGIC = b"\xff\xd8\xff"


def check_jpeg(data: bytes, max_pixels: int) -> None:
    """Raise :class:`InputError` (field ``body``) unless ``data`` is a readable JPEG of at most
    ``max_pixels`` pixels (its header's width x height, checked before anything is decoded)."""
    if not data.startswith(JPEG_MAGIC):
        raise InputError("not a JPEG image (expected FF D8 FF at the start)", field="body")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            with Image.open(io.BytesIO(data)) as im:
                w, h = im.size
                if w * h > max_pixels:
                    raise InputError(
                        f"image of {w} x {h} px is over the limit of {max_pixels} pixels",
                        field="body",
                    )
                im.verify()
    except Image.DecompressionBombError as err:  # header far over PIL's own limit
        raise InputError(
            f"image over the limit of {max_pixels} pixels ({err})", field="body"
        ) from None
    except (UnidentifiedImageError, OSError, SyntaxError) as err:
        raise InputError(f"not a readable JPEG ({err})", field="body") from None


def decode(data: bytes) -> np.ndarray:
    """A JPEG as an ``(H, W, 3)`` uint8 RGB array."""
    with Image.open(io.BytesIO(data)) as im:
        return np.asarray(im.convert("RGB"))


class ImageRing:
    """The last images of one camera, ``(timestamp s, JPEG bytes)`` in time order, at most
    ``max_bytes`` of JPEG in all (the oldest are dropped first). Thread-safe."""

    def __init__(self, max_bytes: int) -> None:
        self.max_bytes = max_bytes
        self._items: deque[tuple[float, bytes]] = deque()
        self.bytes = 0
        self.last_t: float | None = None
        #: wall clock (Unix s) of the last image accepted (None: none yet)
        self.last_at: float | None = None
        self._lock = threading.Lock()

    def __len__(self) -> int:
        return len(self._items)

    def add(self, t: float, data: bytes) -> None:
        """Buffer an image; its timestamp must be after the camera's last (else
        :class:`InputError`, field ``timestamp``), and it must fit in the ring."""
        if len(data) > self.max_bytes:
            raise InputError(
                f"an image of {len(data)} bytes does not fit the buffer of {self.max_bytes}",
                field="body",
            )
        with self._lock:
            if self.last_t is not None and not t > self.last_t:
                raise InputError(
                    f"{t!r} is not after the camera's last image {self.last_t!r}",
                    field="timestamp",
                )
            self._items.append((t, data))
            self.bytes += len(data)
            self.last_t = t
            self.last_at = time.time()
            while self.bytes > self.max_bytes:
                _, old = self._items.popleft()
                self.bytes -= len(old)

    def between(self, t0: float, t1: float) -> list[tuple[float, bytes]]:
        """The buffered images with ``t0 <= t <= t1`` (s), in time order."""
        with self._lock:
            return [(t, d) for t, d in self._items if t0 <= t <= t1]


class WindowImages:
    """An :class:`~roadwatch.vision.verify.ImageSource` over the buffered images of a window:
    each image at the frame of ``frame_times`` nearest its timestamp, within half the median
    frame interval (farther ones are left out; two on one frame: the nearer)."""

    def __init__(
        self,
        cameras: Mapping[str, Camera],
        images: Mapping[str, Sequence[tuple[float, bytes]]],
        frame_times: np.ndarray,
    ) -> None:
        self._cameras = dict(cameras)
        times = np.asarray(frame_times, dtype=np.float64)
        tol = float(np.median(np.diff(times))) / 2 if times.size > 1 else 0.0
        self._at: dict[str, dict[int, tuple[float, bytes]]] = {}
        for name in self._cameras:
            at: dict[int, tuple[float, bytes]] = {}
            for t, data in images.get(name, ()):
                k = int(np.clip(np.searchsorted(times, t), 0, max(times.size - 1, 0)))
                if k > 0 and abs(times[k - 1] - t) <= abs(times[k] - t):
                    k -= 1
                if times.size == 0 or abs(times[k] - t) > tol + 1e-9:
                    continue
                if k not in at or abs(times[k] - t) < abs(times[k] - at[k][0]):
                    at[k] = (t, data)
            self._at[name] = at

    @property
    def cameras(self) -> Mapping[str, Camera]:
        return self._cameras

    def frames(self, camera: str) -> np.ndarray:
        return np.array(sorted(self._at[camera]), dtype=np.int64)

    def load(self, camera: str, frame: int) -> np.ndarray:
        return decode(self._at[camera][int(frame)][1])

    @property
    def n_images(self) -> int:
        return sum(len(a) for a in self._at.values())


def window_recording(bodies: Sequence[dict[str, Any]]) -> Recording | None:
    """The logged frames (ingest bodies) of a window as a recording; None without rows."""
    from roadwatch.service.frames import parse_frame

    cols = [parse_frame(b).cols for b in bodies]
    cols = [c for c in cols if len(c["track_id"])]
    if not cols:
        return None
    cat = lambda k: np.concatenate([c[k] for c in cols])  # noqa: E731
    opt = lambda k: cat(k) if all(k in c for c in cols) else None  # noqa: E731
    from roadwatch.classes import CLASS_NAMES

    return Recording.from_columns(
        cat("timestamp"),
        np.array([t for c in cols for t in c["track_id"]], dtype=object),
        cat("x"),
        cat("y"),
        classes=np.array(CLASS_NAMES, dtype=object)[cat("cls")],
        length=cat("length"),
        width=cat("width"),
        yaw=opt("yaw"),
        vx=opt("vx"),
        vy=opt("vy"),
        score=opt("score"),
    )


class SiteVision:
    """A site's cameras, their rings and the verifier's model (loaded on first use).
    ``verify(event, bodies)`` returns the events :func:`verify_events` makes of ``event``
    (the verified event first), the number of images decoded and whether any camera had
    images in the window."""

    def __init__(
        self,
        cameras: Mapping[str, Camera],
        model: Path,
        config: VisionConfig,
        buffer_bytes: int,
    ) -> None:
        self.cameras = dict(cameras)
        self.model = model
        self.config = config
        self.rings = {name: ImageRing(buffer_bytes) for name in self.cameras}
        self._detector: Any = None
        self._lock = threading.Lock()

    @property
    def types(self) -> tuple[str, ...]:
        return tuple(t.strip() for t in self.config.candidate_types.split(",") if t.strip())

    def detector(self) -> Any:
        with self._lock:
            if self._detector is None:
                from roadwatch.vision.onnx_detector import OnnxDetector

                self._detector = OnnxDetector.for_verifier(self.model, self.config)
            return self._detector

    def warm_up(self) -> None:
        """Load the model and run it once on a blank image of each camera's size (the first
        inference of a session is slow)."""
        det = self.detector()
        det.detect(
            [np.zeros((c.height_px, c.width_px, 3), np.uint8) for c in self.cameras.values()]
        )

    def window(self, raised_t: float) -> tuple[float, float]:
        """The data-time span (s) of frames a candidate raised at ``raised_t`` needs."""
        c = self.config
        return raised_t - c.window_before_s - WINDOW_MARGIN_S, raised_t + c.window_after_s

    def verify(self, event: Event, bodies: Sequence[dict[str, Any]]) -> tuple[list[Event], int]:
        """The hybrid's verdict on ``event`` (see the module docstring): the events of
        :func:`~roadwatch.vision.hybrid.verify_events` and the images in the window."""
        from roadwatch.vision.hybrid import detector_input_px, verify_events
        from roadwatch.vision.verify import Verifier

        rec = window_recording(bodies)
        if rec is None:
            return [event], 0
        t0, t1 = float(rec.frame_times[0]), float(rec.frame_times[-1])
        source = WindowImages(
            self.cameras, {n: r.between(t0 - 1.0, t1 + 1.0) for n, r in self.rings.items()},
            rec.frame_times,
        )  # fmt: skip
        det = self.detector()
        verifier = Verifier(
            det.detect,
            source,
            self.config,
            rec.frame_times,
            input_px=detector_input_px(det.detect, self.config),
        )
        events, _ = verify_events(rec, [event], verifier, self.config)
        return events, source.n_images


def verdict_of(events: Sequence[Event], n_images: int) -> dict[str, Any]:
    """An incident's verdict (:attr:`~roadwatch.service.book.Incident.verdict`) from the events
    :meth:`SiteVision.verify` made: the verified event's status, sources, confidence and its
    ``vision`` details, the cameras that saw it (confirmed it, else had images of its place in
    the window), the images buffered for the window, and — for a non-accident candidate the
    images confirmed — the accident :func:`verify_events` adds (``details.vision_accident``)."""
    ev = events[0]
    vision = ev.details.get("vision", {})
    cams = vision.get("cameras", {})
    saw = sorted(c for c, e in cams.items() if e.get("confirmed_frame") is not None) or sorted(
        c for c, e in cams.items() if e.get("frames", 0) > 0
    )
    details: dict[str, Any] = {"vision": vision, "cameras": saw, "images_in_window": n_images}
    if len(events) > 1:
        details["vision_accident"] = events[1].to_dict()
    changed = ev.status if "vision" in ev.sources else None
    return {
        "status": changed,
        "sources": list(ev.sources),
        "confidence": ev.confidence if "vision" in ev.sources else None,
        "detected_time": ev.detected_time if vision.get("confirmed") else None,
        "details": details,
    }
