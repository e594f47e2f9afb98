"""The bend transform: SUMO's straight road (along +x) laid onto a curved, rotated carriageway.

SUMO always simulates the straight carriageway of :mod:`roadwatch.sim.network`. A
:class:`RoadSpec` with a ``radius_m`` or a ``heading_deg`` maps that frame onto a
straight-arc-straight carriageway by an exact transform of the plane:

* the **reference line** is the straight road's line ``y = ref_y`` (the middle of the
  carriageway, shoulder included); a point ``(x, y)`` of the straight frame has arc length
  ``s = x`` along it and lateral offset ``d = y - ref_y`` (+ left of the direction of travel);
* the reference line becomes a curve through the **pivot** ``(s_c, ref_y)`` (``s_c`` the middle
  of the field of view, which stays where it is) with heading ``theta_c`` there
  (``heading_deg``): a circular arc of signed curvature ``kappa = 1 / radius_m`` (> 0 bends left)
  over ``[s_a, s_b]`` (the field of view plus :data:`ARC_MARGIN_M` on each side, less where the
  arc would turn through more than half a circle), straight beyond, tangent at the joins;
* a point goes to ``p(s) + d * n(s)`` (``n`` the left normal), its heading turns by the tangent's
  heading ``theta(s)``, its velocity ``(v_s, v_d)`` (along, across the road) becomes
  ``R(theta(s)) @ ((1 - kappa d) v_s, v_d)`` (the Jacobian: a lane at offset ``d`` is
  ``1 - kappa d`` times as long as the reference line on the arc), box sizes stay.

On the arc, with ``phi = theta_c + kappa (s - s_c)``, the centre of the circle is
``C = P + n(theta_c) / kappa`` and ``p(s) + d n = C + (1/kappa - d) (sin phi, -cos phi)``.

The field of view lies wholly on the arc (where the transform is smooth); the kinks of the
speed scale at the joins are out of the sensors' sight. Units: m, rad, m/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from itertools import pairwise

import numpy as np

from roadwatch.road.lanes import LaneMap

#: m: the arc extends this far beyond each end of the field of view (less for tight bends, see
#: :func:`bend_of`), so that the recorded vehicles are all on the arc.
ARC_MARGIN_M = 200.0
#: m: vertex spacing of the lane map's polylines on the arc (chord error ``step^2 / (8 R)``:
#: 8 mm at R = 400 m).
LANE_STEP_M = 5.0
#: The arc turns through at most this angle, rad (half a circle: the road never meets itself).
MAX_TURN_RAD = math.pi


@dataclass(frozen=True)
class Bend:
    """A bend transform (see the module docstring): pivot arc length ``s_c`` and lateral
    position ``ref_y`` (m), heading ``theta_c`` there (rad, counter-clockwise from +x), signed
    curvature ``kappa`` (1/m, 0: a straight, rotated road), arc over ``s_a..s_b`` (m)."""

    s_c: float
    ref_y: float
    theta_c: float
    kappa: float
    s_a: float
    s_b: float

    def heading(self, s: np.ndarray) -> np.ndarray:
        """Heading of the reference line at arc length ``s`` (rad)."""
        s = np.asarray(s, dtype=np.float64)
        return self.theta_c + self.kappa * (np.clip(s, self.s_a, self.s_b) - self.s_c)

    def on_arc_scale(self, s: np.ndarray, d: np.ndarray) -> np.ndarray:
        """Length factor of the line at offset ``d`` relative to the reference line:
        ``1 - kappa d`` on the arc, 1 on the straights."""
        s = np.asarray(s, dtype=np.float64)
        arc = (s >= self.s_a) & (s <= self.s_b)
        return np.where(arc, 1.0 - self.kappa * np.asarray(d, dtype=np.float64), 1.0)

    def reference_point(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Point ``p(s)`` of the bent reference line (m), vectorised."""
        s = np.asarray(s, dtype=np.float64)
        sc = np.clip(s, self.s_a, self.s_b)
        phi = self.heading(sc)
        if self.kappa == 0.0:
            px = self.s_c + (sc - self.s_c) * math.cos(self.theta_c)
            py = self.ref_y + (sc - self.s_c) * math.sin(self.theta_c)
        else:
            r = 1.0 / self.kappa
            cx = self.s_c - r * math.sin(self.theta_c)
            cy = self.ref_y + r * math.cos(self.theta_c)
            px = cx + r * np.sin(phi)
            py = cy - r * np.cos(phi)
        beyond = s - sc  # < 0 before the arc, > 0 after it: straight along the end tangent
        return px + beyond * np.cos(phi), py + beyond * np.sin(phi)

    def points(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Straight-frame points ``(x, y)`` -> bent map frame (m)."""
        s = np.asarray(x, dtype=np.float64)
        d = np.asarray(y, dtype=np.float64) - self.ref_y
        px, py = self.reference_point(s)
        phi = self.heading(s)
        return px - d * np.sin(phi), py + d * np.cos(phi)

    def velocities(
        self, x: np.ndarray, y: np.ndarray, vx: np.ndarray, vy: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Straight-frame velocities at ``(x, y)`` -> bent map frame (the Jacobian), m/s."""
        s = np.asarray(x, dtype=np.float64)
        along = self.on_arc_scale(s, np.asarray(y, dtype=np.float64) - self.ref_y) * vx
        phi = self.heading(s)
        c, sn = np.cos(phi), np.sin(phi)
        return c * along - sn * vy, sn * along + c * vy

    def lane_map(self, lanes: LaneMap, step_m: float = LANE_STEP_M) -> LaneMap:
        """The straight lane map bent: each centreline resampled every ``step_m`` on the arc
        (and at the arc's ends) and mapped; ids, widths, kinds and topology stay."""
        out = []
        for lane in lanes:
            xy = lane.xy
            pts = []
            for (x0, y0), (x1, y1) in pairwise(xy):
                lo, hi = sorted((x0, x1))
                top = min(hi, self.s_b) if self.kappa != 0.0 else lo  # straights: no vertices
                inner = np.arange(math.ceil(max(lo, self.s_a) / step_m) * step_m, top, step_m)
                cuts = np.concatenate([[lo], inner[(inner > lo) & (inner < hi)], [hi]])
                cuts = np.union1d(cuts, [v for v in (self.s_a, self.s_b) if lo < v < hi])
                if x1 < x0:
                    cuts = cuts[::-1]
                frac = (cuts - x0) / (x1 - x0) if x1 != x0 else np.zeros_like(cuts)
                seg = np.column_stack([cuts, y0 + frac * (y1 - y0)])
                pts.append(seg if not pts else seg[1:])
            sx, sy = np.concatenate(pts).T
            bx, by = self.points(sx, sy)
            out.append(lane.with_changes(xy=np.column_stack([bx, by])))
        return LaneMap(out, georef=lanes.georef)


def bend_of(
    *,
    radius_m: float,
    heading_deg: float,
    fov: tuple[float, float],
    ref_y: float,
    length_m: float,
) -> Bend | None:
    """The road's bend (``None``: straight along +x, no transform at all).

    ``radius_m`` > 0 bends left, < 0 right, 0 keeps the road straight (rotated by
    ``heading_deg``, the direction of travel at the middle of the field of view ``fov``, m)."""
    if radius_m == 0.0 and heading_deg == 0.0:
        return None
    lo, hi = fov
    kappa = 0.0 if radius_m == 0.0 else 1.0 / radius_m
    margin = ARC_MARGIN_M
    if kappa != 0.0:
        margin = min(margin, 0.5 * (MAX_TURN_RAD * abs(radius_m) - (hi - lo)))
    return Bend(
        s_c=0.5 * (lo + hi),
        ref_y=ref_y,
        theta_c=math.radians(heading_deg),
        kappa=kappa,
        s_a=max(0.0, lo - margin),
        s_b=min(length_m, hi + margin),
    )
