"""A short way to write contract events in the evaluation tests."""

from __future__ import annotations

from roadwatch.events import Event


def ev(
    start: float,
    end: float,
    x: float = 0.0,
    y: float = 0.0,
    *,
    type: str = "accident",
    tracks: tuple[str, ...] = ("t1",),
    **kw,
) -> Event:
    """An event of ``type`` from ``start`` to ``end`` s at (``x``, ``y``) m on ``tracks``."""
    return Event(type=type, track_ids=tracks, start_time=start, end_time=end, x=x, y=y, **kw)
