"""A calibrated pinhole camera: project 3D points and 3D boxes of the label frame into pixels.

Conventions (the TUMTraf OpenLABEL ones, see ``docs/openlabel.md``):

- ``pose`` is a 4x4 rigid transform that maps a point of the *label frame* (the coordinate
  system the 3D boxes are given in, e.g. the LiDAR ``s110_lidar_ouster_south``) into the camera
  frame: ``X_cam = pose @ [x, y, z, 1]``.
- ``P`` is the 3x4 projection (``camera_matrix_3x4``): ``[u w, v w, w] = P @ X_cam``; pixel
  ``(u, v)`` with ``u`` to the right, ``v`` down, origin at the top-left corner of the image.
- A point is *in front* when its depth ``w`` exceeds :data:`MIN_DEPTH_M`; it is *in the image*
  when also ``0 <= u < width_px`` and ``0 <= v < height_px``.

Units: metres for 3D points and box sizes, radians for yaw (counter-clockwise about +z of the
label frame), pixels for image coordinates. numpy only; everything is vectorised over points or
boxes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

#: Smallest depth in front of the camera, m, for a point to count as visible (avoids w ~ 0).
MIN_DEPTH_M = 1e-6

#: Corner signs of a box in its own frame, (8, 3): +-length/2, +-width/2, +-height/2.
_CORNER_SIGNS = np.array(
    [[sx, sy, sz] for sx in (-0.5, 0.5) for sy in (-0.5, 0.5) for sz in (-0.5, 0.5)],
    dtype=np.float64,
)


def _frozen(a: np.ndarray, shape: tuple[int, ...], what: str) -> np.ndarray:
    arr = np.array(a, dtype=np.float64)
    if arr.shape != shape:
        arr = arr.reshape(-1)
        if arr.size != int(np.prod(shape)):
            raise ValueError(f"{what}: expected {shape} numbers, got {arr.size}")
        arr = arr.reshape(shape)
    if not np.isfinite(arr).all():
        raise ValueError(f"{what}: values must be finite")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Camera:
    """One calibrated camera (pinhole, optional OpenCV-style distortion).

    ``name``: stream / coordinate-system name; ``width_px``, ``height_px``: image size;
    ``P``: 3x4 projection matrix; ``pose``: 4x4 transform label frame -> camera frame;
    ``distortion``: OpenCV coefficients ``k1, k2, p1, p2[, k3[, k4, k5, k6]]`` (may be empty; only
    applied with ``distort=True``); ``frame``: name of the coordinate system the input points must
    be given in (the label frame), ``None`` where unknown.
    """

    name: str
    width_px: int
    height_px: int
    P: np.ndarray
    pose: np.ndarray = field(default_factory=lambda: np.eye(4))
    distortion: np.ndarray = field(default_factory=lambda: np.zeros(0))
    frame: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "P", _frozen(self.P, (3, 4), f"camera {self.name}: P"))
        object.__setattr__(self, "pose", _frozen(self.pose, (4, 4), f"camera {self.name}: pose"))
        dist = np.array(self.distortion, dtype=np.float64).reshape(-1)
        if not np.isfinite(dist).all():
            raise ValueError(f"camera {self.name}: distortion must be finite")
        dist.setflags(write=False)
        object.__setattr__(self, "distortion", dist)
        if int(self.width_px) <= 0 or int(self.height_px) <= 0:
            raise ValueError(f"camera {self.name}: image size must be positive")
        object.__setattr__(self, "width_px", int(self.width_px))
        object.__setattr__(self, "height_px", int(self.height_px))

    @cached_property
    def matrix(self) -> np.ndarray:
        """The 3x4 matrix ``P @ pose`` taking homogeneous label-frame points to image space."""
        m = self.P @ self.pose
        m.setflags(write=False)
        return m

    def to_camera(self, points_xyz: np.ndarray) -> np.ndarray:
        """Points (n, 3) of the label frame in the camera frame, m."""
        pts = np.asarray(points_xyz, dtype=np.float64).reshape(-1, 3)
        return pts @ self.pose[:3, :3].T + self.pose[:3, 3]

    def project(
        self, points_xyz: np.ndarray, *, distort: bool = False
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Project points (n, 3) of the label frame, m.

        Returns ``uv`` (n, 2) pixels (NaN where the point is not in front), ``in_front`` (n,)
        and ``in_image`` (n,) booleans. With ``distort=True`` and non-zero coefficients the OpenCV
        radial/tangential model is applied to the normalised coordinates (``P[:, :3]`` taken as
        the intrinsic matrix).
        """
        pts = np.asarray(points_xyz, dtype=np.float64).reshape(-1, 3)
        if distort and self.distortion.size and np.any(self.distortion != 0):
            uvw = self._project_distorted(pts)
        else:
            uvw = pts @ self.matrix[:, :3].T + self.matrix[:, 3]
        w = uvw[:, 2]
        in_front = w > MIN_DEPTH_M
        uv = np.full((len(pts), 2), np.nan)
        uv[in_front] = uvw[in_front, :2] / w[in_front, None]
        in_image = (
            in_front
            & (uv[:, 0] >= 0)
            & (uv[:, 0] < self.width_px)
            & (uv[:, 1] >= 0)
            & (uv[:, 1] < self.height_px)
        )
        return uv, in_front, in_image

    def _project_distorted(self, pts: np.ndarray) -> np.ndarray:
        """Homogeneous image points with lens distortion applied (depth kept as the third column)."""
        k_mat = self.P[:, :3]
        offset = np.linalg.solve(k_mat, self.P[:, 3])  # P = K [I | offset]
        cam = self.to_camera(pts) + offset
        z = cam[:, 2]
        safe = np.where(np.abs(z) > MIN_DEPTH_M, z, 1.0)
        x, y = cam[:, 0] / safe, cam[:, 1] / safe
        d = np.zeros(8)
        d[: min(8, self.distortion.size)] = self.distortion[:8]
        k1, k2, p1, p2, k3, k4, k5, k6 = d
        r2 = x * x + y * y
        radial = (1 + r2 * (k1 + r2 * (k2 + r2 * k3))) / (1 + r2 * (k4 + r2 * (k5 + r2 * k6)))
        xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        img = np.stack([xd, yd, np.ones_like(xd)], axis=1) @ k_mat.T
        # Scale back to homogeneous form so that uv = img[:, :2] / w as in the plain path.
        return img * z[:, None] / img[:, 2:3]

    @staticmethod
    def box_corners(
        x: np.ndarray,
        y: np.ndarray,
        z: np.ndarray,
        yaw: np.ndarray,
        length: np.ndarray,
        width: np.ndarray,
        height: np.ndarray,
    ) -> np.ndarray:
        """The 8 corners (n, 8, 3) of boxes centred at ``(x, y, z)``, m, rotated by ``yaw`` about z.

        ``length`` runs along the box's own x axis, ``width`` along its y axis.
        """
        arrs = np.broadcast_arrays(
            *(
                np.atleast_1d(np.asarray(a, np.float64))
                for a in (x, y, z, yaw, length, width, height)
            )
        )
        cx, cy, cz, yw, ln, wd, ht = arrs
        local = _CORNER_SIGNS[None, :, :] * np.stack([ln, wd, ht], axis=1)[:, None, :]
        c, s = np.cos(yw)[:, None], np.sin(yw)[:, None]
        gx = cx[:, None] + c * local[:, :, 0] - s * local[:, :, 1]
        gy = cy[:, None] + s * local[:, :, 0] + c * local[:, :, 1]
        gz = cz[:, None] + local[:, :, 2]
        return np.stack([gx, gy, gz], axis=2)

    def project_box(
        self,
        x: np.ndarray,
        y: np.ndarray,
        z: np.ndarray,
        yaw: np.ndarray,
        length: np.ndarray,
        width: np.ndarray,
        height: np.ndarray,
        *,
        clip: bool = False,
        distort: bool = False,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Bounding rectangles in pixels of the 8 projected corners of each box (vectorised).

        Box centres ``(x, y, z)`` and sizes in m, ``yaw`` in rad, all in the label frame.
        Returns ``rect`` (n, 4) as ``[u_min, v_min, u_max, v_max]``, ``in_front`` (n,): all 8
        corners in front of the camera, ``in_image`` (n,): in front and the rectangle overlaps the
        image. Where only some corners are in front the rectangle covers those corners only (an
        underestimate); where none is, it is NaN. ``clip=True`` clips rectangles to the image.
        """
        corners = self.box_corners(x, y, z, yaw, length, width, height)
        n = corners.shape[0]
        uv, front, _ = self.project(corners.reshape(-1, 3), distort=distort)
        uv = uv.reshape(n, 8, 2)
        front = front.reshape(n, 8)
        any_front = front.any(axis=1)
        rect = np.full((n, 4), np.nan)
        if any_front.any():
            u = np.where(front, uv[:, :, 0], np.nan)[any_front]
            v = np.where(front, uv[:, :, 1], np.nan)[any_front]
            rect[any_front] = np.stack(
                [np.nanmin(u, 1), np.nanmin(v, 1), np.nanmax(u, 1), np.nanmax(v, 1)], axis=1
            )
        in_front = front.all(axis=1)
        with np.errstate(invalid="ignore"):
            overlaps = (
                (rect[:, 2] >= 0)
                & (rect[:, 0] < self.width_px)
                & (rect[:, 3] >= 0)
                & (rect[:, 1] < self.height_px)
            )
        in_image = in_front & overlaps
        if clip:
            rect = rect.copy()
            rect[:, [0, 2]] = np.clip(rect[:, [0, 2]], 0, self.width_px)
            rect[:, [1, 3]] = np.clip(rect[:, [1, 3]], 0, self.height_px)
        return rect, in_front, in_image


def rect_to_center(rect: np.ndarray) -> np.ndarray:
    """``[u_min, v_min, u_max, v_max]`` (n, 4) -> ``[x_center, y_center, width, height]`` (n, 4), px."""
    r = np.asarray(rect, dtype=np.float64).reshape(-1, 4)
    return np.stack(
        [(r[:, 0] + r[:, 2]) / 2, (r[:, 1] + r[:, 3]) / 2, r[:, 2] - r[:, 0], r[:, 3] - r[:, 1]],
        axis=1,
    )


def center_to_rect(boxes: np.ndarray) -> np.ndarray:
    """``[x_center, y_center, width, height]`` (n, 4) -> ``[u_min, v_min, u_max, v_max]`` (n, 4), px."""
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    half_w, half_h = b[:, 2] / 2, b[:, 3] / 2
    return np.stack(
        [b[:, 0] - half_w, b[:, 1] - half_h, b[:, 0] + half_w, b[:, 1] + half_h], axis=1
    )
