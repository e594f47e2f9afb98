"""OpenLABEL format constants and value conversions: times in ns, quaternions, labels."""

from __future__ import annotations

import math
import re
import uuid as uuidlib
from decimal import ROUND_HALF_EVEN, Decimal, InvalidOperation
from typing import Any

import numpy as np

SCHEMA_VERSION = "1.0.0"
#: ``<sec>_<nsec>`` at the start of a TUMTraf file name, then ``_<sensor>`` (``.json`` removed).
FILE_TIME_RE = re.compile(r"^(\d+)_(\d{9})(?:_(.+))?$")
#: Length of a cuboid ``val``: x, y, z, qx, qy, qz, qw, length, width, height.
CUBOID_LEN = 10
#: The camera-only placeholder cuboid: no 3D pose.
PLACEHOLDER_CUBOID = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
#: Length of a 2D ``bbox`` ``val``: x_center, y_center, width, height (px).
BBOX_LEN = 4
NS_PER_S = 10**9
#: Tolerance when placing event times on frame times, s.
FRAME_TIME_TOL_S = 1e-6
#: Extras with a fixed meaning (not attributes): exact frame time, object name, original track id.
TIMESTAMP_NS = "timestamp_ns"
NAME_EXTRA = "name"
TRACK_ID_ATTR = "track_id"
#: Attribute names that would collide with contract columns get this prefix as extras.
ATTR_PREFIX = "attr_"
#: ``vec`` attribute read into ``vx, vy`` (and the extra ``vz``), m/s in the label frame.
VELOCITY_ATTR = "velocity"
#: Sensor name used in written file names when none is given or found.
DEFAULT_SENSOR = "roadwatch"
UUID_RE = re.compile(
    r"^[0-9a-fA-F]{8}-[0-9a-fA-F]{4}-[0-9a-fA-F]{4}-[0-9a-fA-F]{4}-[0-9a-fA-F]{12}$"
)
UID_RE = re.compile(r"^(-?[0-9]+)$")
#: Namespace of the deterministic UUIDs the writer gives track ids that are no valid OpenLABEL uid.
TRACK_NAMESPACE = uuidlib.UUID("6f1d3a52-1c1e-4d0b-9a55-6b1e4e0c7a11")


def quaternion_to_yaw(qx: np.ndarray, qy: np.ndarray, qz: np.ndarray, qw: np.ndarray) -> np.ndarray:
    """Yaw (rad, about z, in (-pi, pi]) of scalar-last quaternions (normalised first)."""
    q = np.stack(np.broadcast_arrays(*(np.asarray(v, np.float64) for v in (qx, qy, qz, qw))))
    norm = np.sqrt((q * q).sum(axis=0))
    x, y, z, w = q / norm
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def yaw_to_quaternion(yaw: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Scalar-last quaternion ``(0, 0, sin(yaw/2), cos(yaw/2))`` of a rotation about z by ``yaw`` rad."""
    half = np.asarray(yaw, np.float64) / 2.0
    zero = np.zeros_like(half)
    return zero, zero, np.sin(half), np.cos(half)


def ns_from_decimal_text(text: str) -> int | None:
    try:
        d = Decimal(text.strip())
    except InvalidOperation:
        return None
    if not d.is_finite():
        return None
    return int((d * NS_PER_S).to_integral_value(rounding=ROUND_HALF_EVEN))


def ns_from_float(t: float) -> int:
    """The float ``t`` s (exactly as stored) in ns, rounded half-even."""
    return int((Decimal(t) * NS_PER_S).to_integral_value(rounding=ROUND_HALF_EVEN))


def seconds_from_ns(ns: int) -> float:
    """Correctly rounded float seconds of an integer ns time."""
    sign = "-" if ns < 0 else ""
    sec, nsec = divmod(abs(ns), NS_PER_S)
    return float(f"{sign}{sec}.{nsec:09d}")


def is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def frame_label(key: str) -> str:
    return f"frame '{key}'"


def key_order(key: str) -> tuple[int, int | str]:
    """Sort key of a frame or element key: numeric uids in numeric order first, then names."""
    return (0, int(key)) if UID_RE.match(key) else (1, key)
