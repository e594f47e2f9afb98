"""Look of every report figure: the speed colour scale, event colours and figure sizes.

Speeds are shown in km/h on one fixed scale (:data:`SPEED_CMAP` from 0 to the site's highest
speed limit, or :data:`DEFAULT_SPEED_MAX_KMH`), so the same colour means the same speed in every
figure of a report: dark red is standing, green is free flow.
"""

from __future__ import annotations

import matplotlib
from matplotlib.colors import Colormap, Normalize
from matplotlib.figure import Figure

#: Colour map of speed (slow = red, fast = green).
SPEED_CMAP_NAME = "RdYlGn"
#: km/h: top of the speed scale when no lane gives a speed limit.
DEFAULT_SPEED_MAX_KMH = 130.0
#: Background of cells / places without data.
NO_DATA_COLOUR = "#f2f2f2"
#: Marker colour per event type (others: :data:`OTHER_EVENT_COLOUR`).
EVENT_COLOURS: dict[str, str] = {
    "accident": "#d62728",
    "near_miss": "#ff7f0e",
    "breakdown": "#9467bd",
    "standing_vehicle": "#1f77b4",
    "standing_shoulder": "#17becf",
    "traffic_jam": "#8c564b",
    "speeding": "#e377c2",
    "wrong_way": "#000000",
    "pedestrian_on_road": "#bcbd22",
}
OTHER_EVENT_COLOUR = "#7f7f7f"
#: Colours of participants and of the queue behind an event in the bird's-eye snapshot.
PARTICIPANT_COLOUR = "#d62728"
QUEUE_COLOUR = "#ff7f0e"
#: Lane fill colours by lane kind.
LANE_COLOURS: dict[str, str] = {"driving": "#d9d9d9", "shoulder": "#bfbfbf", "ramp": "#e0e0e0"}
#: Inches: figure width of every report figure; height per lane row of the time-space diagram.
FIGURE_WIDTH_IN = 10.0
TIMESPACE_ROW_IN = 1.9
#: Figure fractions of the fixed layout.
FIXED_MARGINS: dict[str, float] = {"left": 0.08, "right": 0.98, "bottom": 0.08, "top": 0.95}
#: Dots per inch of the PNG files (and of the images embedded in the HTML).
PNG_DPI = 100


def speed_cmap() -> Colormap:
    """The speed colour map (one shared instance from matplotlib's registry)."""
    return matplotlib.colormaps[SPEED_CMAP_NAME]


def speed_norm(vmax_kmh: float) -> Normalize:
    """Speed scale 0..``vmax_kmh`` km/h (values above are shown as ``vmax_kmh``)."""
    return Normalize(vmin=0.0, vmax=float(vmax_kmh), clip=True)


def event_colour(event_type: str) -> str:
    return EVENT_COLOURS.get(event_type, OTHER_EVENT_COLOUR)


def new_figure(
    height_in: float, width_in: float = FIGURE_WIDTH_IN, *, fixed: bool = False
) -> Figure:
    """A figure (no pyplot, no global state) with constrained layout, or with ``fixed``
    margins (:data:`FIXED_MARGINS`: no layout pass per rendering, for the per-event figures)."""
    if fixed:
        fig = Figure(figsize=(width_in, height_in))
        fig.subplots_adjust(**FIXED_MARGINS)
        return fig
    return Figure(figsize=(width_in, height_in), layout="constrained")
