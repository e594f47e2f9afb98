"""Synthetic camera images of highway scenes, with accident boxes as labels.

SYNTHETIC DATA, said plainly: these are flat-shaded renderings, not photographs. They exist so the
image stage can be trained, tested and demonstrated without the (non-redistributable) TUMTraf-A
images. What is real is the geometry: every image is drawn through a pinhole camera with
intrinsics and a pose like a TUMTraf gantry camera (1920 x 1200 Basler, 8 or 16 mm lens, mounted
several metres above the road, pitched down), so a 3D box lands on the same pixels the verifier's
projection predicts.

A scene is the road (lane polygons, shoulder, dashed and solid markings) plus vehicles as shaded
3D boxes (body and cabin), drawn far to near (painter's algorithm) with back faces culled and
polygons clipped at the camera's near plane. Wrecks are vehicles turned across the lane, pushed
into each other, some dark and scorched, with debris on the road; the label of an accident is the
image box around the visible pixels of its wrecks and debris (occluders and the image border
taken into account; YOLO: class 0 ``accident``). Day, dusk and night lighting
(head and tail lights at night), rain and fog vary the look.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from PIL import Image, ImageDraw, ImageFilter

from roadwatch.errors import InputError
from roadwatch.vision.camera import Camera

#: Near clipping plane of the renderer, m in front of the camera.
NEAR_PLANE_M = 0.5
#: Polygons farther than this are not drawn, m.
FAR_PLANE_M = 600.0
#: Smallest label box kept, pixels (either side); smaller accidents are too far to see.
MIN_LABEL_PX = 12.0
#: Depth scale of the haze, m (a colour keeps ``exp(-depth / scale)`` of its contrast): the
#: default of fog (meteorological visibility about 3 x 90 = 270 m) and of rain.
FOG_HAZE_M, RAIN_HAZE_M = 90.0, 400.0
#: Share of an accident's pixels (as if nothing hid it) that must stay visible for a label.
MIN_VISIBLE_SHARE = 0.3
#: Class names of the rendered labels (YOLO class index = position).
LABEL_NAMES: tuple[str, ...] = ("accident",)
#: Body share of a car's height (the rest is the cabin).
CAR_BODY_SHARE = 0.55
#: Cabin length as share of a car's length.
CABIN_LENGTH_SHARE = 0.5
#: Dash and gap length of lane markings, m; marking width, m.
DASH_M, GAP_M, MARKING_WIDTH_M = 6.0, 12.0, 0.15

LIGHTINGS: tuple[str, ...] = ("day", "dusk", "night")
WEATHERS: tuple[str, ...] = ("clear", "rain", "fog")

_VEHICLE_COLOURS = np.array(
    [
        (200, 200, 205),
        (30, 30, 35),
        (150, 20, 25),
        (20, 50, 140),
        (235, 235, 230),
        (110, 115, 120),
        (40, 90, 50),
        (210, 170, 40),
        (90, 60, 40),
        (170, 175, 180),
    ],
    dtype=np.float64,
)


# --------------------------------------------------------------------------------------------
# camera geometry


@dataclass(frozen=True, eq=False)
class PinholeView:
    """What the renderer needs of a camera: ``K`` (3x3, pixels), ``world_to_camera`` (4x4, m;
    camera frame x right, y down, z forward), image ``width`` x ``height`` in pixels."""

    K: np.ndarray
    world_to_camera: np.ndarray
    width: int
    height: int

    def to_camera(self, points: np.ndarray) -> np.ndarray:
        """World points ``(n, 3)`` m -> camera frame ``(n, 3)`` m."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        return p @ self.world_to_camera[:3, :3].T + self.world_to_camera[:3, 3]

    def pixels(self, cam_points: np.ndarray) -> np.ndarray:
        """Camera-frame points ``(n, 3)`` with z > 0 -> pixels ``(n, 2)``."""
        q = cam_points @ self.K.T
        return q[:, :2] / q[:, 2:3]

    @property
    def centre(self) -> np.ndarray:
        """Camera centre in world coordinates, m."""
        r = self.world_to_camera[:3, :3]
        return -r.T @ self.world_to_camera[:3, 3]

    def scaled(self, factor: float) -> PinholeView:
        """The same camera at ``factor`` times the resolution."""
        k = self.K.copy()
        k[:2] *= factor
        return PinholeView(
            k, self.world_to_camera, round(self.width * factor), round(self.height * factor)
        )


def look_at_view(
    position: Sequence[float],
    heading: float,
    pitch: float,
    *,
    focal_px: float,
    width: int = 1920,
    height: int = 1200,
    roll: float = 0.0,
) -> PinholeView:
    """A camera at ``position`` (x, y, z in m, map frame) looking along ``heading`` (rad, CCW from
    +x), tilted down by ``pitch`` (rad), principal point at the image centre."""
    forward = np.array(
        [math.cos(heading) * math.cos(pitch), math.sin(heading) * math.cos(pitch), -math.sin(pitch)]
    )
    right = np.array([math.sin(heading), -math.cos(heading), 0.0])
    down = np.cross(forward, right)
    if roll:
        c, s = math.cos(roll), math.sin(roll)
        right, down = c * right + s * down, -s * right + c * down
    rot = np.stack([right, down, forward])  # rows: camera axes in world coordinates
    t = -rot @ np.asarray(position, dtype=np.float64)
    w2c = np.eye(4)
    w2c[:3, :3] = rot
    w2c[:3, 3] = t
    k = np.array([[focal_px, 0.0, width / 2.0], [0.0, focal_px, height / 2.0], [0.0, 0.0, 1.0]])
    return PinholeView(k, w2c, int(width), int(height))


def as_view(camera: object) -> PinholeView:
    """A :class:`PinholeView` from a view or from a :class:`roadwatch.vision.camera.Camera`
    (``P = K [I | offset]`` is split so the offset joins the pose)."""
    if isinstance(camera, PinholeView):
        return camera
    if not all(hasattr(camera, a) for a in ("P", "pose", "width_px", "height_px")):
        raise InputError(f"cannot use {type(camera).__name__} as a pinhole camera", field="camera")
    p = np.asarray(camera.P, dtype=np.float64)  # type: ignore[attr-defined]
    k = p[:, :3]
    offset = np.linalg.solve(k, p[:, 3])
    w2c = np.array(camera.pose, dtype=np.float64)  # type: ignore[attr-defined]
    w2c[:3, 3] += offset
    k = k / k[2, 2]
    return PinholeView(k, w2c, int(camera.width_px), int(camera.height_px))  # type: ignore[attr-defined]


def to_camera(view: PinholeView, name: str = "synthetic_camera") -> Camera:
    """The :class:`~roadwatch.vision.camera.Camera` of a view (``P = K [I | 0]``, ``pose`` = world
    to camera), so the verifier projects through exactly the camera the image was drawn with."""
    p = np.hstack([view.K, np.zeros((3, 1))])
    return Camera(name, view.width, view.height, p, view.world_to_camera)


def clip_near(poly: np.ndarray, near: float = NEAR_PLANE_M) -> np.ndarray:
    """Clip a convex polygon ``(n, 3)`` in camera coordinates to ``z >= near`` (Sutherland-Hodgman)."""
    inside = poly[:, 2] >= near
    if inside.all():
        return poly
    if not inside.any():
        return poly[:0]
    out: list[np.ndarray] = []
    n = poly.shape[0]
    for i in range(n):
        a, b = poly[i], poly[(i + 1) % n]
        ia, ib = a[2] >= near, b[2] >= near
        if ia:
            out.append(a)
        if ia != ib:
            t = (near - a[2]) / (b[2] - a[2])
            out.append(a + t * (b - a))
    return np.asarray(out)


# --------------------------------------------------------------------------------------------
# scene description


@dataclass(frozen=True, eq=False)
class RoadStrip:
    """One lane or shoulder: centreline ``xy`` ``(n, 2)`` m in travel direction, ``width`` m."""

    xy: np.ndarray
    width: float
    kind: str = "driving"


@dataclass(frozen=True, eq=False)
class Scene:
    """Vehicles as columns: bottom-centre ``x, y, z`` m, ``yaw`` rad, ``length, width, height`` m,
    ``colour`` index, ``truck`` bool (cab + box instead of body + cabin), ``wreck`` int
    (accident group, -1 = intact), ``tilt`` rad (roll of a wreck). ``debris`` ``(m, 3)``: x, y m
    and group of small pieces on the road."""

    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    yaw: np.ndarray
    length: np.ndarray
    width: np.ndarray
    height: np.ndarray
    colour: np.ndarray
    truck: np.ndarray
    wreck: np.ndarray
    tilt: np.ndarray
    debris: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    @property
    def n(self) -> int:
        return int(self.x.shape[0])


@dataclass(frozen=True)
class Style:
    """Look of one image: ``lighting`` day/dusk/night, ``weather`` clear/rain/fog, sensor
    ``noise`` (std of 0..255 values), ``blur`` radius px, ``seed`` for rain streaks and noise,
    ``haze_m`` depth scale of the fog or rain haze, m (None: :data:`FOG_HAZE_M` /
    :data:`RAIN_HAZE_M`)."""

    lighting: str = "day"
    weather: str = "clear"
    noise: float = 3.0
    blur: float = 0.0
    seed: int = 0
    haze_m: float | None = None

    def __post_init__(self) -> None:
        if self.lighting not in LIGHTINGS:
            raise InputError(f"unknown lighting {self.lighting!r}", field="lighting")
        if self.weather not in WEATHERS:
            raise InputError(f"unknown weather {self.weather!r}", field="weather")
        if self.haze_m is not None and not (math.isfinite(self.haze_m) and self.haze_m > 0):
            raise InputError(f"haze depth must be > 0 m, got {self.haze_m!r}", field="haze_m")


@dataclass(frozen=True, eq=False)
class Rendered:
    """An image and its labels: ``boxes`` ``(k, 4)`` x1, y1, x2, y2 pixels of accidents,
    ``groups`` the accident group of each box."""

    image: Image.Image
    boxes: np.ndarray
    groups: np.ndarray

    def yolo_lines(self) -> list[str]:
        """YOLO txt lines: ``class cx cy w h`` normalised to 0..1."""
        w, h = self.image.size
        lines = []
        for x1, y1, x2, y2 in self.boxes:
            cx, cy = (x1 + x2) / 2 / w, (y1 + y2) / 2 / h
            lines.append(f"0 {cx:.6f} {cy:.6f} {(x2 - x1) / w:.6f} {(y2 - y1) / h:.6f}")
        return lines


# --------------------------------------------------------------------------------------------
# drawing


def _palette(style: Style) -> dict[str, np.ndarray]:
    base = {
        "day": {
            "sky": (150, 185, 225),
            "grass": (85, 120, 60),
            "road": (95, 95, 98),
            "shoulder": (120, 118, 112),
            "mark": (235, 235, 235),
            "light": 1.0,
        },
        "dusk": {
            "sky": (215, 150, 110),
            "grass": (60, 75, 45),
            "road": (70, 68, 70),
            "shoulder": (88, 84, 80),
            "mark": (200, 195, 185),
            "light": 0.65,
        },
        "night": {
            "sky": (12, 14, 25),
            "grass": (14, 18, 14),
            "road": (28, 28, 30),
            "shoulder": (34, 33, 32),
            "mark": (120, 120, 115),
            "light": 0.22,
        },
    }[style.lighting]
    return {k: np.asarray(v, dtype=np.float64) for k, v in base.items()}


def _fog_mix(colour: np.ndarray, depth: float, style: Style, fog_colour: np.ndarray) -> tuple:
    if style.weather in ("fog", "rain"):
        default = FOG_HAZE_M if style.weather == "fog" else RAIN_HAZE_M
        share = 1.0 - math.exp(-depth / (style.haze_m or default))
    else:
        share = 0.0
    c = colour * (1 - share) + fog_colour * share
    return tuple(int(v) for v in np.clip(c, 0, 255))


def _box_corners(cx, cy, cz, yaw, length, width, height, tilt=0.0) -> np.ndarray:
    """8 corners ``(8, 3)`` of a box standing at bottom centre ``(cx, cy, cz)``: bottom 0-3, top 4-7."""
    lx, wy = length / 2, width / 2
    local = np.array(
        [
            [lx, wy, 0],
            [-lx, wy, 0],
            [-lx, -wy, 0],
            [lx, -wy, 0],
            [lx, wy, height],
            [-lx, wy, height],
            [-lx, -wy, height],
            [lx, -wy, height],
        ],
        dtype=np.float64,
    )
    if tilt:
        c, s = math.cos(tilt), math.sin(tilt)  # roll about the box's own x axis
        local = local @ np.array([[1, 0, 0], [0, c, -s], [0, s, c]]).T
        local[:, 2] -= local[:, 2].min()
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    return local @ rot.T + np.array([cx, cy, cz])


#: Faces of a box by corner index, and their outward normal in box coordinates.
_FACES = (
    ((4, 5, 6, 7), (0, 0, 1)),  # top
    ((0, 3, 7, 4), (1, 0, 0)),  # front
    ((1, 5, 6, 2), (-1, 0, 0)),  # back
    ((0, 4, 5, 1), (0, 1, 0)),  # left
    ((3, 2, 6, 7), (0, -1, 0)),  # right
)
_LIGHT_DIR = np.array([0.35, 0.25, 0.9]) / np.linalg.norm([0.35, 0.25, 0.9])


def _vehicle_parts(scene: Scene, i: int) -> list[tuple[np.ndarray, float]]:
    """Boxes of vehicle ``i`` as (corners, colour factor)."""
    x, y, z, yaw = scene.x[i], scene.y[i], scene.z[i], scene.yaw[i]
    ln, wd, ht, tilt = scene.length[i], scene.width[i], scene.height[i], scene.tilt[i]
    c, s = math.cos(yaw), math.sin(yaw)
    parts = []
    if scene.truck[i]:
        cab = min(2.3, ln * 0.2)
        fx, fy = x + c * (ln / 2 - cab / 2), y + s * (ln / 2 - cab / 2)
        bx, by = x - c * cab / 2, y - s * cab / 2
        parts.append((_box_corners(fx, fy, z, yaw, cab, wd, ht * 0.85, tilt), 1.15))
        parts.append((_box_corners(bx, by, z, yaw, ln - cab - 0.3, wd, ht, tilt), 0.9))
    else:
        body = ht * CAR_BODY_SHARE
        parts.append((_box_corners(x, y, z, yaw, ln, wd, body, tilt), 1.0))
        off = -ln * 0.08
        cx, cy = x + c * off, y + s * off
        corners = _box_corners(cx, cy, z, yaw, ln * CABIN_LENGTH_SHARE, wd * 0.9, ht, tilt)
        corners[:4] = corners[:4] + (corners[4:] - corners[:4]) * (body / max(ht, 1e-6))
        parts.append((corners, 0.55))  # glass: darker
    return parts


@dataclass
class _Poly:
    depth: float
    pixels: list[tuple[float, float]]
    fill: tuple[int, int, int]


def render_road(road: Sequence[RoadStrip], camera: object, style: Style = Style()) -> Image.Image:
    """The static layer of an image: sky, grass, road surface and markings (no noise yet).
    A fixed camera can draw it once and pass it to :func:`render` as ``background``."""
    view = as_view(camera)
    pal = _palette(style)
    fog_colour = _fog_colour(pal)
    img = Image.new("RGB", (view.width, view.height), tuple(int(v) for v in pal["grass"]))
    draw = ImageDraw.Draw(img)
    _draw_sky(draw, view, pal, style, fog_colour)
    road_polys: list[_Poly] = []
    for strip in road:
        colour = pal["shoulder"] if strip.kind == "shoulder" else pal["road"]
        for quad in _strip_quads(strip.xy, strip.width, step=8.0):
            road_polys.extend(_project_poly(view, quad, colour, style, fog_colour))
        for quad in _markings(strip):
            road_polys.extend(_project_poly(view, quad, pal["mark"], style, fog_colour))
    for p in sorted(road_polys, key=lambda q: -q.depth):
        draw.polygon(p.pixels, fill=p.fill)
    return img


def _fog_colour(pal: dict[str, np.ndarray]) -> np.ndarray:
    return pal["sky"] * 0.5 + np.array([170.0, 170.0, 175.0]) * pal["light"] * 0.5


def render(
    scene: Scene,
    road: Sequence[RoadStrip],
    camera: object,
    style: Style = Style(),
    *,
    background: Image.Image | None = None,
    min_label_height_px: float = MIN_LABEL_PX,
) -> Rendered:
    """Draw ``scene`` on ``road`` through ``camera`` (a :class:`PinholeView` or a ``Camera``);
    ``background``: the :func:`render_road` layer of the same road, camera and style, if drawn;
    ``min_label_height_px``: an accident whose visible box is less tall than this (px of this
    image) gets no label (at least :data:`MIN_LABEL_PX` either way)."""
    view = as_view(camera)
    pal = _palette(style)
    fog_colour = _fog_colour(pal)
    if background is None:
        background = render_road(road, view, style)
    img = background.copy()
    draw = ImageDraw.Draw(img)
    eye = view.centre

    # debris and vehicles, far to near; each vehicle's own faces back to front
    light = pal["light"]
    groups: list[tuple[float, list[_Poly], int]] = []
    debris_colour = np.array([25.0, 25.0, 25.0]) + 40 * light
    for dx, dy, dg in scene.debris:
        quad = np.array(
            [
                [dx - 0.25, dy - 0.2, 0.02],
                [dx + 0.3, dy - 0.15, 0.02],
                [dx + 0.2, dy + 0.25, 0.02],
                [dx - 0.3, dy + 0.1, 0.02],
            ]
        )
        groups.extend(
            (p.depth, [p], int(dg))
            for p in _project_poly(view, quad, debris_colour, style, fog_colour)
        )
    lamps: list[tuple[float, float, float, tuple[int, int, int]]] = []
    for i in range(scene.n):
        base = _VEHICLE_COLOURS[int(scene.colour[i]) % len(_VEHICLE_COLOURS)]
        if scene.wreck[i] >= 0 and scene.colour[i] % 3 == 0:
            base = base * 0.35 + np.array([20.0, 18.0, 15.0])  # scorched
        polys: list[_Poly] = []
        for corners, factor in _vehicle_parts(scene, i):
            polys.extend(_box_faces(view, corners, base * factor, light, eye, style, fog_colour))
        if polys:
            polys.sort(key=lambda q: -q.depth)
            depth = float(view.to_camera(np.array([[scene.x[i], scene.y[i], scene.z[i]]]))[0, 2])
            groups.append((depth, polys, int(scene.wreck[i])))
        if style.lighting != "day":
            lamps.extend(_lamps(view, scene, i, eye))
    groups.sort(key=lambda g: -g[0])
    for _depth, polys, _g in groups:
        for p in polys:
            draw.polygon(p.pixels, fill=p.fill)
    for u, v, r, colour in lamps:
        draw.ellipse([u - r, v - r, u + r, v + r], fill=colour)

    img = _finish(img, style)
    boxes, kept = _visible_labels(
        view, groups, np.unique(scene.wreck[scene.wreck >= 0]), min_label_height_px
    )
    return Rendered(img, boxes, kept)


def _visible_labels(
    view: PinholeView,
    groups: list[tuple[float, list[_Poly], int]],
    accidents: np.ndarray,
    min_height_px: float = MIN_LABEL_PX,
) -> tuple[np.ndarray, np.ndarray]:
    """One box per accident: the extent of its *visible* pixels (wrecks and debris after all
    occluders are drawn, by the same painter's order). An accident is labelled only where at
    least :data:`MIN_VISIBLE_SHARE` of the pixels it would cover alone stay visible and the box
    is at least :data:`MIN_LABEL_PX` on both sides and ``min_height_px`` tall."""
    boxes, kept = [], []
    if accidents.size == 0:
        return np.zeros((0, 4)), np.zeros(0, dtype=np.int64)
    size = (view.width, view.height)
    mask = Image.new("I", size, 0)
    draw = ImageDraw.Draw(mask)
    for _depth, polys, g in groups:
        for p in polys:
            draw.polygon(p.pixels, fill=g + 1)
    ids = np.asarray(mask)
    for g in accidents.tolist():
        alone = Image.new("L", size, 0)
        da = ImageDraw.Draw(alone)
        for _depth, polys, gg in groups:
            if gg == g:
                for p in polys:
                    da.polygon(p.pixels, fill=1)
        full = int(np.count_nonzero(np.asarray(alone)))
        rows, cols = np.nonzero(ids == g + 1)
        if full == 0 or rows.size < MIN_VISIBLE_SHARE * full:
            continue
        x1, x2 = float(cols.min()), float(cols.max() + 1)
        y1, y2 = float(rows.min()), float(rows.max() + 1)
        if x2 - x1 < MIN_LABEL_PX or y2 - y1 < max(MIN_LABEL_PX, min_height_px):
            continue
        boxes.append((x1, y1, x2, y2))
        kept.append(int(g))
    return np.asarray(boxes, dtype=np.float64).reshape(-1, 4), np.asarray(kept, dtype=np.int64)


def _draw_sky(draw: ImageDraw.ImageDraw, view: PinholeView, pal, style: Style, fog) -> None:
    # horizon: image row of a far point straight ahead on the ground plane
    r = view.world_to_camera[:3, :3]
    fwd = r[2].copy()
    fwd[2] = 0.0
    norm = np.linalg.norm(fwd)
    if norm < 1e-9:
        return
    far = view.centre + fwd / norm * 1e5
    cam = view.to_camera(far[None])
    if cam[0, 2] <= 0:
        return
    v = float(view.pixels(cam)[0, 1])
    sky = _fog_mix(pal["sky"], 1e4 if style.weather != "clear" else 0.0, style, fog)
    draw.rectangle([0, 0, view.width, max(0.0, v)], fill=sky)


def _strip_quads(xy: np.ndarray, width: float, step: float) -> list[np.ndarray]:
    xy = np.asarray(xy, dtype=np.float64)
    seg = np.diff(xy, axis=0)
    seglen = np.hypot(seg[:, 0], seg[:, 1])
    s = np.concatenate([[0.0], np.cumsum(seglen)])
    if s[-1] <= 0:
        return []
    ss = np.linspace(0.0, s[-1], max(2, math.ceil(s[-1] / step) + 1))
    px = np.interp(ss, s, xy[:, 0])
    py = np.interp(ss, s, xy[:, 1])
    hx, hy = np.gradient(px), np.gradient(py)
    hn = np.hypot(hx, hy) + 1e-12
    nx, ny = -hy / hn * width / 2, hx / hn * width / 2
    quads = []
    for k in range(len(ss) - 1):
        quads.append(
            np.array(
                [
                    [px[k] + nx[k], py[k] + ny[k], 0.0],
                    [px[k + 1] + nx[k + 1], py[k + 1] + ny[k + 1], 0.0],
                    [px[k + 1] - nx[k + 1], py[k + 1] - ny[k + 1], 0.0],
                    [px[k] - nx[k], py[k] - ny[k], 0.0],
                ]
            )
        )
    return quads


def _markings(strip: RoadStrip) -> list[np.ndarray]:
    """Left edge line of a lane: dashed for driving lanes, solid for the shoulder's left edge."""
    xy = np.asarray(strip.xy, dtype=np.float64)
    seg = np.diff(xy, axis=0)
    seglen = np.hypot(seg[:, 0], seg[:, 1])
    s = np.concatenate([[0.0], np.cumsum(seglen)])
    total = s[-1]
    if total <= 0:
        return []
    period = DASH_M if strip.kind == "shoulder" else DASH_M + GAP_M  # shoulder: a solid line
    starts = np.arange(0.0, total, period)
    lengths = np.full(starts.shape, DASH_M)
    out = []
    for s0, ln in zip(starts, lengths, strict=True):
        s1 = min(total, s0 + ln)
        a = np.array([np.interp(s0, s, xy[:, 0]), np.interp(s0, s, xy[:, 1])])
        b = np.array([np.interp(s1, s, xy[:, 0]), np.interp(s1, s, xy[:, 1])])
        d = b - a
        n = np.hypot(*d)
        if n <= 0:
            continue
        left = np.array([-d[1], d[0]]) / n
        off = left * strip.width / 2
        hw = left * MARKING_WIDTH_M / 2
        pts = [a + off - hw, b + off - hw, b + off + hw, a + off + hw]
        out.append(np.array([[p[0], p[1], 0.01] for p in pts]))
    return out


def _project_poly(view: PinholeView, world: np.ndarray, colour, style: Style, fog) -> list[_Poly]:
    cam = clip_near(view.to_camera(world))
    if cam.shape[0] < 3:
        return []
    depth = float(cam[:, 2].mean())
    if depth > FAR_PLANE_M:
        return []
    px = view.pixels(cam)
    lim = 4.0 * max(view.width, view.height)
    if (px[:, 0] < -lim).all() or (px[:, 0] > view.width + lim).all():
        return []
    if (px[:, 1] > view.height + lim).all() or (px[:, 1] < -lim).all():
        return []
    px = np.clip(px, -lim, view.width + lim)
    return [
        _Poly(
            depth,
            [(float(u), float(v)) for u, v in px],
            _fog_mix(np.asarray(colour), depth, style, fog),
        )
    ]


def _box_faces(view, corners, base, light, eye, style, fog) -> list[_Poly]:
    out = []
    centre = corners.mean(axis=0)
    for idx, _normal in _FACES:
        face = corners[list(idx)]
        fc = face.mean(axis=0)
        n = np.cross(face[1] - face[0], face[2] - face[0])
        nn = np.linalg.norm(n)
        if nn < 1e-9:
            continue
        n = n / nn
        if np.dot(n, fc - centre) < 0:
            n = -n
        if np.dot(n, eye - fc) <= 0:  # back face
            continue
        shade = 0.45 + 0.55 * max(0.0, float(np.dot(n, _LIGHT_DIR)))
        colour = base * shade * (0.35 + 0.65 * light)
        out.extend(_project_poly(view, face, colour, style, fog))
    return out


def _lamps(view: PinholeView, scene: Scene, i: int, eye: np.ndarray) -> list:
    c, s = math.cos(scene.yaw[i]), math.sin(scene.yaw[i])
    ln, wd = scene.length[i], scene.width[i]
    out = []
    for side in (-0.35, 0.35):
        for sign, colour in ((1.0, (255, 250, 220)), (-1.0, (220, 30, 25))):
            px = scene.x[i] + sign * c * ln / 2 - s * side * wd
            py = scene.y[i] + sign * s * ln / 2 + c * side * wd
            facing = sign * (c * (eye[0] - scene.x[i]) + s * (eye[1] - scene.y[i]))
            if facing <= 0:
                continue
            cam = view.to_camera(np.array([[px, py, scene.z[i] + 0.7]]))
            if cam[0, 2] <= NEAR_PLANE_M:
                continue
            u, v = view.pixels(cam)[0]
            r = max(1.0, 0.25 * view.K[0, 0] / cam[0, 2])
            out.append((float(u), float(v), r, colour))
    return out


def _finish(img: Image.Image, style: Style) -> Image.Image:
    rng = np.random.default_rng(style.seed)
    arr = np.asarray(img).astype(np.float32)
    if style.weather == "rain":
        h, w = arr.shape[:2]
        n = int(w * h / 900)
        xs = rng.integers(0, w, n)
        ys = rng.integers(0, h, n)
        ln = rng.integers(6, 18, n)
        for x, y, length in zip(xs, ys, ln, strict=True):
            arr[y : y + length, x] = arr[y : y + length, x] * 0.6 + 200 * 0.4
        arr = arr * 0.85 + 20
    if style.noise > 0:
        arr = arr + rng.normal(0.0, style.noise, arr.shape).astype(np.float32)
    out = Image.fromarray(np.clip(arr, 0, 255).astype(np.uint8))
    if style.blur > 0:
        out = out.filter(ImageFilter.GaussianBlur(style.blur))
    return out
