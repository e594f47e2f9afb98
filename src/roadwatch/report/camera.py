"""The camera view of an event: the camera's image of the event's frame with the verifier's
detections in one colour (:data:`DETECTION_COLOUR`, with their scores), labelled accidents in
another (:data:`LABEL_COLOUR`, when labels are given) and the participants' 3D boxes projected
through the calibration (:data:`PARTICIPANT_COLOUR`, the 12 edges of each box), as in the
paper's qualitative figure.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from roadwatch.events import Event
from roadwatch.recording import Recording
from roadwatch.report.style import FIGURE_WIDTH_IN, PARTICIPANT_COLOUR, new_figure
from roadwatch.vision.camera import Camera
from roadwatch.vision.decode import Detections

DETECTION_COLOUR = "#00e5ff"
LABEL_COLOUR = "#ffd600"
#: Corner pairs of a box's 12 edges (corner order of ``Camera.box_corners``: x, y, z signs).
BOX_EDGES: tuple[tuple[int, int], ...] = (
    (0, 1),
    (2, 3),
    (4, 5),
    (6, 7),  # along z
    (0, 2),
    (1, 3),
    (4, 6),
    (5, 7),  # along y
    (0, 4),
    (1, 5),
    (2, 6),
    (3, 7),  # along x
)


def participant_boxes(rec: Recording, event: Event, frame_pos: int) -> np.ndarray:
    """Rows of the event's participants in one frame (position in ``rec.frame_ids``)."""
    rows = rec.frame_rows(frame_pos)
    return rows[np.isin(rec.track_id[rows], list(event.track_ids))]


def box_edges_px(camera: Camera, rec: Recording, rows: np.ndarray) -> list[np.ndarray]:
    """Per row: its box's edges in pixels, ``(k, 2, 2)`` for the k edges with both ends in front
    of the camera. ``z`` is the box centre (``height / 2`` where the recording gives none)."""
    z = np.where(np.isfinite(rec.z[rows]), rec.z[rows], rec.height[rows] / 2.0)
    yaw = np.where(np.isfinite(rec.yaw[rows]), rec.yaw[rows], 0.0)
    corners = camera.box_corners(
        rec.x[rows], rec.y[rows], z, yaw, rec.length[rows], rec.width[rows], rec.height[rows]
    )
    out = []
    for c in corners:
        uv, front, _ = camera.project(c)
        edges = [np.array([uv[a], uv[b]]) for a, b in BOX_EDGES if front[a] and front[b]]
        out.append(np.array(edges).reshape(-1, 2, 2))
    return out


def camera_view(
    image: np.ndarray,
    camera: Camera,
    rec: Recording,
    event: Event,
    frame_pos: int,
    *,
    detections: Detections | None = None,
    labels: Sequence[Sequence[float]] = (),
) -> Figure:
    """The camera view (see the module docstring) of frame ``frame_pos`` (position in
    ``rec.frame_ids``). ``image``: (h, w, 3) uint8; ``detections``: the verifier's boxes in
    pixels; ``labels``: labelled accident boxes ``[x1, y1, x2, y2]`` in pixels."""
    h, w = image.shape[:2]
    fig = new_figure(FIGURE_WIDTH_IN * h / w + 0.5, fixed=True)
    fig.subplots_adjust(left=0.01, right=0.99, bottom=0.01, top=0.93)
    ax = fig.subplots()
    ax.imshow(image, interpolation="nearest")
    for edges in box_edges_px(camera, rec, participant_boxes(rec, event, frame_pos)):
        for (u0, v0), (u1, v1) in edges:
            ax.plot([u0, u1], [v0, v1], color=PARTICIPANT_COLOUR, lw=1.2)
    if detections is not None:
        for (x1, y1, x2, y2), s in zip(detections.boxes, detections.scores, strict=True):
            ax.add_patch(
                Rectangle((x1, y1), x2 - x1, y2 - y1, fill=False, edgecolor=DETECTION_COLOUR, lw=2)
            )
            ax.annotate(
                f"{s:.2f}",
                (x1, y1),
                color=DETECTION_COLOUR,
                fontsize=7,
                xytext=(0, -2),
                textcoords="offset points",
                va="bottom",
            )
    for x1, y1, x2, y2 in labels:
        ax.add_patch(
            Rectangle((x1, y1), x2 - x1, y2 - y1, fill=False, edgecolor=LABEL_COLOUR, lw=2, ls="--")
        )
    ax.set_xlim(0, w)
    ax.set_ylim(h, 0)
    ax.set_axis_off()
    ax.set_title(
        f"{camera.name}, t = {rec.frame_times[frame_pos]:.2f} s: detections (cyan), labels "
        "(yellow), participants' 3D boxes (red)",
        fontsize=8,
    )
    return fig
