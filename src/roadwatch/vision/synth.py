"""Synthetic scenes for the image stage: random highway frames, and frames of simulated recordings.

Synthetic, and said so: see :mod:`roadwatch.vision.render`. Two sources of scenes:

- :func:`random_frame` draws a random motorway scene (both carriageways, traffic from free flow to
  jam, trucks, vehicles on the shoulder, lane changes) seen by a random TUMTraf-like gantry camera,
  with an accident (two or three vehicles turned across the lanes and pushed together, or one
  vehicle crashed alone, with debris) in about half of the frames. Used to train the demo model.
- :func:`scene_from_rows` turns the rows of one frame of a :class:`~roadwatch.recording.Recording`
  into a scene; the tracks in ``wrecks`` are drawn in a wreck pose (turned by a fixed angle per
  track, debris around them) from their impact time on. Used to render simulation scenarios for
  the hybrid detector.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from PIL import Image

from roadwatch.classes import CLASS_CODE
from roadwatch.events import Event
from roadwatch.recording import Recording
from roadwatch.road.lanes import LaneMap, straight_road
from roadwatch.vision.camera import Camera
from roadwatch.vision.render import (
    LIGHTINGS,
    PinholeView,
    Rendered,
    Scene,
    Style,
    look_at_view,
    render,
    render_road,
    to_camera,
)

#: TUMTraf Basler cameras: 1920 x 1200 px; focal lengths in px of the 8 mm and 16 mm lenses.
TUMTRAF_WIDTH_PX, TUMTRAF_HEIGHT_PX = 1920, 1200
FOCAL_8MM_PX, FOCAL_16MM_PX = 1300.0, 2700.0
#: Gantry camera height above the road, m, and downward pitch, rad (ranges drawn from).
CAMERA_HEIGHT_M = (6.0, 10.0)
CAMERA_PITCH_RAD = (math.radians(4.0), math.radians(13.0))
#: Range ahead of the camera where an accident is placed, m, for the 8 mm lens (it must be seen
#: well; scaled with the focal length for longer lenses: about 31-114 m for the 16 mm lens). Like a
#: TUMTraf camera, each camera watches its own section of road; an accident beyond it is another
#: camera's to see.
ACCIDENT_RANGE_M = (15.0, 55.0)
#: Smallest height of an accident's image box, px of the full 1920 x 1200 camera image (scaled
#: with the rendering): 24 px in the 960 x 600 training frames, about 10 px at a 416 px network
#: input (8 px at 320). A placement whose wreck zone (:data:`ACCIDENT_ZONE_M`) projects less tall
#: is redrawn, and a rendered label less tall (after occlusion) is dropped and its wrecks erased,
#: so no frame shows an accident no detector could see at the network's input.
MIN_ACCIDENT_HEIGHT_PX = 48.0
#: Half length / half width along the lane and height of the zone a wreck group and its debris
#: occupy, m (the placement test projects its corners).
ACCIDENT_ZONE_M = (4.0, 3.0, 1.5)
#: Fog's haze depth scale drawn per frame, m: at the far end of the 16 mm range (about 115 m) a
#: wreck keeps at least exp(-115 / 100) = 32 % of its contrast (meteorological visibility 300-750 m).
FOG_HAZE_RANGE_M = (100.0, 250.0)
#: Part of the image the accident's centre must fall in (share of width, share of height).
ACCIDENT_WINDOW = ((0.08, 0.92), (0.15, 0.95))
#: Tries to find an accident spot in view.
ACCIDENT_TRIES = 24
#: Yaw of a wreck against its lane, rad (magnitude range; sign random).
WRECK_YAW_RAD = (math.radians(28.0), math.radians(100.0))
#: Share of wrecks lying on their side.
ROLLOVER_SHARE = 0.12
#: Debris pieces per accident (range) and their scatter radius, m.
DEBRIS_COUNT = (6, 18)
DEBRIS_RADIUS_M = 4.0
#: Share of cars among generated vehicles (rest: trucks and vans).
CAR_SHARE = 0.78


@dataclass(frozen=True)
class FrameSpec:
    """What a random frame was drawn with (for the dataset's composition and the README)."""

    accident: bool
    lighting: str
    weather: str
    focal_px: float
    sequence: int
    #: Distance from the camera to the accident along the ground, m (NaN without one).
    distance_m: float = math.nan


def tumtraf_like_view(
    rng: np.random.Generator, road_length: float, total_width: float, *, scale: float = 0.5
) -> tuple[PinholeView, float]:
    """A random gantry camera over a road along +x; returns the view and the camera's x, m.

    ``scale`` is the rendered resolution relative to 1920 x 1200 (the intrinsics scale with it).
    """
    x0 = float(rng.uniform(0.2, 0.4) * road_length)
    forward = rng.random() < 0.5
    heading = (0.0 if forward else math.pi) + float(rng.normal(0.0, 0.06))
    if not forward:
        x0 = road_length - x0
    y0 = float(rng.uniform(-0.05, 1.05) * total_width)
    z0 = float(rng.uniform(*CAMERA_HEIGHT_M))
    pitch = float(rng.uniform(*CAMERA_PITCH_RAD))
    focal = FOCAL_8MM_PX if rng.random() < 0.6 else FOCAL_16MM_PX
    if focal == FOCAL_16MM_PX:
        pitch *= 0.6  # the long lens looks farther down the road
    view = look_at_view(
        (x0, y0, z0),
        heading,
        pitch,
        focal_px=focal * float(rng.uniform(0.95, 1.05)),
        width=TUMTRAF_WIDTH_PX,
        height=TUMTRAF_HEIGHT_PX,
        roll=float(rng.normal(0.0, 0.01)),
    )
    return view.scaled(scale), x0


def random_frame(
    seed: int,
    *,
    accident: bool | None = None,
    scale: float = 0.5,
    lighting: str | None = None,
    weather: str | None = None,
) -> tuple[Rendered, FrameSpec]:
    """Render one random motorway frame (deterministic for a ``seed``)."""
    rng = np.random.default_rng(seed)
    n_lanes = int(rng.integers(2, 5))
    length = 800.0
    lanes = straight_road(n_lanes=n_lanes, length=length, both_directions=True)
    total = 2 * (3.5 + n_lanes * 3.75)
    view, cam_x = tumtraf_like_view(rng, length, total, scale=scale)
    if accident is None:
        accident = bool(rng.random() < 0.5)
    direction = 1.0 if math.cos(_heading_of(view)) > 0 else -1.0
    scene, spot = _random_scene(rng, lanes, view, cam_x, direction, accident)
    lighting = lighting or str(rng.choice(LIGHTINGS, p=[0.55, 0.2, 0.25]))
    weather = weather or str(rng.choice(["clear", "rain", "fog"], p=[0.6, 0.25, 0.15]))
    style = Style(
        lighting=lighting,
        weather=weather,
        noise=float(rng.uniform(1.0, 6.0)),
        blur=float(rng.choice([0.0, 0.0, 0.6, 1.0])),
        seed=seed,
        haze_m=float(rng.uniform(*FOG_HAZE_RANGE_M)) if weather == "fog" else None,
    )
    min_h = MIN_ACCIDENT_HEIGHT_PX * view.width / TUMTRAF_WIDTH_PX
    out = render(scene, lanes, view, style, min_label_height_px=min_h)
    if len(out.boxes) == 0 and (scene.wreck >= 0).any():
        # hidden behind traffic or too small: draw the frame without the wrecks, so a frame
        # without a label never shows (part of) an accident
        scene = _without_wrecks(scene)
        out = render(scene, lanes, view, style, min_label_height_px=min_h)
    distance = math.nan
    if len(out.boxes):
        c = view.centre
        distance = math.hypot(spot[0] - c[0], spot[1] - c[1])
    spec = FrameSpec(
        accident=bool(len(out.boxes) > 0),
        lighting=lighting,
        weather=weather,
        focal_px=float(view.K[0, 0] / scale),
        sequence=seed,
        distance_m=distance,
    )
    return out, spec


def _without_wrecks(scene: Scene) -> Scene:
    keep = scene.wreck < 0
    return Scene(
        **{
            k: getattr(scene, k)[keep]
            for k in (
                "x",
                "y",
                "z",
                "yaw",
                "length",
                "width",
                "height",
                "colour",
                "truck",
                "wreck",
                "tilt",
            )
        },
        debris=np.zeros((0, 3)),
    )


def _zone_height_px(view: PinholeView, x: float, y: float, heading: float) -> float:
    """Image height, px, of the accident zone (:data:`ACCIDENT_ZONE_M`) centred at ``x, y`` m;
    0 when part of it is behind the camera."""
    hl, hw, ht = ACCIDENT_ZONE_M
    c, s = math.cos(heading), math.sin(heading)
    a, b, z = np.meshgrid([-hl, hl], [-hw, hw], [0.0, ht], indexing="ij")
    pts = np.column_stack(
        [x + a.ravel() * c - b.ravel() * s, y + a.ravel() * s + b.ravel() * c, z.ravel()]
    )
    cam = view.to_camera(pts)
    if (cam[:, 2] <= 1.0).any():
        return 0.0
    v = view.pixels(cam)[:, 1]
    return float(v.max() - v.min())


def _heading_of(view: PinholeView) -> float:
    fwd = view.world_to_camera[2, :3]
    return math.atan2(fwd[1], fwd[0])


def _random_scene(
    rng: np.random.Generator,
    lanes: LaneMap,
    view: PinholeView,
    cam_x: float,
    direction: float,
    accident: bool,
) -> tuple[Scene, tuple[float, float]]:
    """The vehicles of a random frame and the accident's centre x, y m (NaN without one)."""
    cols: dict[str, list] = {
        k: [] for k in ("x", "y", "yaw", "l", "w", "h", "col", "truck", "wreck", "tilt")
    }

    def add(x, y, yaw, kind, wreck=-1, tilt=0.0):
        if kind == "truck":
            ln, wd, ht = rng.uniform(10.0, 16.5), 2.5, rng.uniform(3.2, 4.0)
        elif kind == "van":
            ln, wd, ht = rng.uniform(5.0, 6.0), 2.0, rng.uniform(2.0, 2.6)
        else:
            ln, wd, ht = rng.uniform(4.0, 5.0), rng.uniform(1.7, 1.9), rng.uniform(1.4, 1.6)
        for key, v in zip(
            cols,
            (x, y, yaw, ln, wd, ht, rng.integers(0, 10), kind == "truck", wreck, tilt),
            strict=True,
        ):
            cols[key].append(v)

    def kind_of() -> str:
        r = rng.random()
        return "car" if r < CAR_SHARE else ("truck" if r < CAR_SHARE + 0.15 else "van")

    jam = rng.random() < 0.3
    lo, hi = cam_x + direction * 5.0, cam_x + direction * 400.0
    lo, hi = min(lo, hi), max(lo, hi)
    for lane in lanes:
        heading = float(lane.heading_at(0.0))
        if lane.kind == "shoulder":
            if rng.random() < 0.25:  # a vehicle parked on the shoulder (not an accident)
                x = rng.uniform(lo, hi)
                add(x, _y_at(lane, x), heading + rng.normal(0, 0.03), kind_of())
            continue
        gap = rng.uniform(8.0, 14.0) if jam else rng.uniform(25.0, 90.0)
        x = lo + rng.uniform(0.0, gap)
        while x < hi:
            kind = kind_of()
            yaw = heading + (rng.normal(0, 0.1) if rng.random() < 0.12 else rng.normal(0, 0.015))
            add(x, _y_at(lane, x) + rng.normal(0, 0.25), yaw, kind)
            x += gap * rng.uniform(0.6, 1.6) + (16.0 if kind == "truck" else 5.0)
    debris = np.zeros((0, 3))
    if accident:
        driving = [ln for ln in lanes if ln.kind == "driving"]
        reach = view.K[0, 0] / (FOCAL_8MM_PX * view.width / TUMTRAF_WIDTH_PX)
        min_h = MIN_ACCIDENT_HEIGHT_PX * view.width / TUMTRAF_WIDTH_PX
        (u0, u1), (v0, v1) = ACCIDENT_WINDOW
        for _try in range(ACCIDENT_TRIES):
            lane = driving[int(rng.integers(len(driving)))]
            ax = cam_x + direction * rng.uniform(*ACCIDENT_RANGE_M) * reach
            ay = _y_at(lane, ax)
            cam = view.to_camera(np.array([[ax, ay, 0.5]]))
            if cam[0, 2] <= 1.0:
                continue
            u, v = view.pixels(cam)[0]
            if (
                u0 * view.width <= u <= u1 * view.width
                and v0 * view.height <= v <= v1 * view.height
                and _zone_height_px(view, ax, ay, float(lane.heading_at(0.0))) >= min_h
            ):
                break
        # clear the accident spot of other traffic
        keep = [
            i
            for i in range(len(cols["x"]))
            if math.hypot(cols["x"][i] - ax, cols["y"][i] - ay) > 11.0
        ]
        for key in cols:
            cols[key] = [cols[key][i] for i in keep]
        heading = float(lane.heading_at(0.0))
        n_wrecks = int(rng.choice([1, 2, 2, 2, 3]))
        for k in range(n_wrecks):
            sign = 1.0 if rng.random() < 0.5 else -1.0
            yaw = heading + sign * rng.uniform(*WRECK_YAW_RAD)
            along = (k - (n_wrecks - 1) / 2) * rng.uniform(2.5, 4.0)
            side = rng.uniform(-1.8, 1.8)
            x = ax + along * math.cos(heading) - side * math.sin(heading)
            y = ay + along * math.sin(heading) + side * math.cos(heading)
            tilt = math.pi / 2 if rng.random() < ROLLOVER_SHARE else 0.0
            add(x, y, yaw, "car" if rng.random() < 0.8 else "van", wreck=0, tilt=tilt)
        m = int(rng.integers(*DEBRIS_COUNT))
        r = DEBRIS_RADIUS_M * np.sqrt(rng.random(m))
        a = rng.uniform(0, 2 * math.pi, m)
        debris = np.column_stack([ax + r * np.cos(a), ay + r * np.sin(a), np.zeros(m)])
    n = len(cols["x"])
    spot = (ax, ay) if accident else (math.nan, math.nan)
    scene = Scene(
        x=np.asarray(cols["x"], dtype=np.float64),
        y=np.asarray(cols["y"], dtype=np.float64),
        z=np.zeros(n),
        yaw=np.asarray(cols["yaw"], dtype=np.float64),
        length=np.asarray(cols["l"], dtype=np.float64),
        width=np.asarray(cols["w"], dtype=np.float64),
        height=np.asarray(cols["h"], dtype=np.float64),
        colour=np.asarray(cols["col"], dtype=np.int64),
        truck=np.asarray(cols["truck"], dtype=bool),
        wreck=np.asarray(cols["wreck"], dtype=np.int64),
        tilt=np.asarray(cols["tilt"], dtype=np.float64),
        debris=debris,
    )
    return scene, spot


def _y_at(lane, x: float) -> float:
    xy = lane.xy
    order = np.argsort(xy[:, 0])
    return float(np.interp(x, xy[order, 0], xy[order, 1]))


#: Classes drawn as a cab plus a long box.
_LONG_CLASSES = np.array([CLASS_CODE[c] for c in ("TRUCK", "TRAILER", "BUS")], dtype=np.int8)


def _stable_unit(text: str, salt: int) -> float:
    """A number in [0, 1) fixed by ``text`` (so a wreck keeps its pose from frame to frame)."""
    return (zlib.crc32(f"{salt}:{text}".encode()) & 0xFFFFFFFF) / 2**32


def scene_from_rows(
    recording: Recording,
    rows: np.ndarray,
    *,
    time_s: float,
    wrecks: Mapping[str, tuple[int, float]] | None = None,
) -> Scene:
    """The scene of one frame: ``rows`` of ``recording``; ``wrecks`` maps a track id to
    (accident group, impact time s): from that time on the track is drawn as a wreck."""
    rows = np.asarray(rows, dtype=np.int64)
    names = recording.track_names[recording.track[rows]].astype(str)
    yaw = recording.yaw[rows].copy()
    no_yaw = ~np.isfinite(yaw)
    if no_yaw.any():
        yaw[no_yaw] = np.arctan2(recording.vy[rows], recording.vx[rows])[no_yaw]
    yaw = np.nan_to_num(yaw)
    wreck = np.full(rows.shape, -1, dtype=np.int64)
    tilt = np.zeros(rows.shape)
    debris = []
    for j, name in enumerate(names):
        if wrecks and name in wrecks and time_s >= wrecks[name][1]:
            group = wrecks[name][0]
            wreck[j] = group
            u = _stable_unit(name, 1)
            sign = 1.0 if u < 0.5 else -1.0
            yaw[j] += sign * (
                WRECK_YAW_RAD[0] + (WRECK_YAW_RAD[1] - WRECK_YAW_RAD[0]) * (2 * u % 1.0)
            )
            if _stable_unit(name, 2) < ROLLOVER_SHARE:
                tilt[j] = math.pi / 2
    for group in np.unique(wreck[wreck >= 0]):
        members = wreck == group
        cx = float(recording.x[rows][members].mean())
        cy = float(recording.y[rows][members].mean())
        g_rng = np.random.default_rng(int(group) + 7919)
        m = int(g_rng.integers(*DEBRIS_COUNT))
        r = DEBRIS_RADIUS_M * np.sqrt(g_rng.random(m))
        a = g_rng.uniform(0, 2 * math.pi, m)
        debris.append(np.column_stack([cx + r * np.cos(a), cy + r * np.sin(a), np.full(m, group)]))
    colour = np.array([int(_stable_unit(n, 3) * 10) for n in names], dtype=np.int64)
    return Scene(
        x=recording.x[rows].astype(np.float64),
        y=recording.y[rows].astype(np.float64),
        z=np.zeros(rows.shape[0]),  # boxes stand on the road plane
        yaw=yaw,
        length=recording.length[rows].astype(np.float64),
        width=recording.width[rows].astype(np.float64),
        height=recording.height[rows].astype(np.float64),
        colour=colour,
        truck=np.isin(recording.cls[rows], _LONG_CLASSES),
        wreck=wreck,
        tilt=tilt,
        debris=np.concatenate(debris) if debris else np.zeros((0, 3)),
    )


# ------------------------------------------------------------------ images of a simulated recording

#: Gantry cameras of the simulation benchmark: height m, downward pitch rad.
GANTRY_HEIGHT_M = 8.0
GANTRY_PITCH_RAD = math.radians(9.0)


def gantry_cameras(
    x_positions: Sequence[float],
    y: float,
    *,
    heading: float = 0.0,
    height_m: float = GANTRY_HEIGHT_M,
    pitch_rad: float = GANTRY_PITCH_RAD,
    focal_px: float = FOCAL_8MM_PX,
    scale: float = 0.5,
    prefix: str = "gantry",
) -> dict[str, Camera]:
    """TUMTraf-like cameras (1920 x 1200 at ``scale``, 8 mm lens by default) on gantries at
    ``x_positions`` (m) over ``y`` (m), looking along ``heading`` (rad) and down by ``pitch_rad``."""
    out = {}
    for k, x in enumerate(x_positions):
        view = look_at_view(
            (float(x), float(y), height_m),
            heading,
            pitch_rad,
            focal_px=focal_px,
            width=TUMTRAF_WIDTH_PX,
            height=TUMTRAF_HEIGHT_PX,
        ).scaled(scale)
        name = f"{prefix}{k}"
        out[name] = to_camera(view, name)
    return out


def wrecks_from_events(events: Sequence[Event]) -> dict[str, tuple[int, float]]:
    """Track id -> (accident group, impact time s) for the accident events (e.g. the truth)."""
    out: dict[str, tuple[int, float]] = {}
    for g, ev in enumerate(e for e in events if e.type == "accident" and e.counts):
        for tid in ev.track_ids:
            out.setdefault(str(tid), (g, float(ev.start_time)))
    return out


class SimulatedImages:
    """An :class:`~roadwatch.vision.verify.ImageSource` that renders each requested frame of a
    recording through ``cameras`` (synthetic images, see :mod:`roadwatch.vision.render`); the
    tracks in ``wrecks`` (:func:`wrecks_from_events`) are drawn as wrecks from their impact on.
    ``renders`` counts the images drawn."""

    def __init__(
        self,
        recording: Recording,
        lanes: LaneMap,
        cameras: Mapping[str, Camera],
        wrecks: Mapping[str, tuple[int, float]],
        *,
        style: Style = Style(),
    ) -> None:
        self.recording = recording
        self.lanes = list(lanes)
        self._cameras = dict(cameras)
        self.wrecks = dict(wrecks)
        self.style = style
        self.renders = 0
        self._backgrounds: dict[str, Image.Image] = {}

    @property
    def cameras(self) -> Mapping[str, Camera]:
        return self._cameras

    def frames(self, camera: str) -> np.ndarray:
        return np.arange(self.recording.n_frames, dtype=np.int64)

    def render(self, camera: str, frame: int) -> Rendered:
        rows = self.recording.frame_rows(int(frame))
        t = float(self.recording.frame_times[int(frame)])
        scene = scene_from_rows(self.recording, rows, time_s=t, wrecks=self.wrecks)
        style = Style(
            lighting=self.style.lighting,
            weather=self.style.weather,
            noise=self.style.noise,
            blur=self.style.blur,
            seed=self.style.seed * 100003 + int(frame),
        )
        self.renders += 1
        bg = self._backgrounds.get(camera)
        if bg is None:
            bg = self._backgrounds[camera] = render_road(self.lanes, self._cameras[camera], style)
        return render(scene, self.lanes, self._cameras[camera], style, background=bg)

    def load(self, camera: str, frame: int) -> np.ndarray:
        return np.asarray(self.render(camera, frame).image)
