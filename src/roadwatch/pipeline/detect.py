"""Public detection API: one engine, two drivers.

* :func:`detect` — batch: all events of a whole recording, vectorised across frames.
* :class:`StreamDetector` — live: :meth:`~StreamDetector.push` one frame at a time (bounded
  memory, bounded delay), :meth:`~StreamDetector.finish` at the end.
* :func:`run_stream` — feeds a recording frame by frame into a :class:`StreamDetector`.

Both drivers give identical events (same types, tracks, times, positions, ``detected_time``,
``status`` and details): ``detected_time`` is the data time of the frame at which the stream
first stands by an event, and the batch reproduces it exactly. Thresholds come from a
:class:`~roadwatch.config.Config` (``load_config("default")`` or ``load_config("paper")``).
"""

from __future__ import annotations

from collections.abc import Callable

from roadwatch.config import Config, load_config
from roadwatch.events import Event
from roadwatch.pipeline.batch import detect_batch
from roadwatch.pipeline.stream import StreamDetector, iter_frames, run_stream
from roadwatch.recording import Recording
from roadwatch.road.lanes import LaneMap


def detect(
    recording: Recording,
    lanes: LaneMap,
    config: Config | str | None = None,
    *,
    progress: Callable[[float], None] | None = None,
) -> list[Event]:
    """All events of ``recording`` on the lane map ``lanes`` (batch driver).

    ``config``: a :class:`Config`, a preset name or TOML path (default preset ``default``).
    ``progress(fraction)`` is called as stages finish. Returns events sorted by
    ``detected_time``; withdrawn candidates are included (``status="withdrawn"``, for audit).
    """
    cfg = config if isinstance(config, Config) else load_config(config or "default")
    return detect_batch(recording, lanes, cfg, progress)


__all__ = ["Config", "StreamDetector", "detect", "iter_frames", "load_config", "run_stream"]
