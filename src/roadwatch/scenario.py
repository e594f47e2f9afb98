"""Scenario metadata: what a recording with ground truth holds (the ``meta.json`` beside it).

The simulation writes one per scenario; the evaluation reads it for the recording's duration and
the event types known to be absent (every prediction of such a type is a false alarm).
Files are read and written by :mod:`roadwatch.io.meta`; this module only validates records.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from roadwatch.errors import InputError

#: The simulator's scenario kinds (``roadwatch simulate --kind``), road variants, noise levels
#: (mildest first), frame rates (Hz) and recording lengths (s): one definition for the simulator
#: (:mod:`roadwatch.sim`) and the accuracy suite (:mod:`roadwatch.evaluate.suite`).
KINDS: tuple[str, ...] = (
    "normal",
    "rear_end",
    "pileup",
    "side_swipe",
    "breakdown_shoulder",
    "breakdown_lane",
    "jam",
    "near_miss",
    "wrong_way",
    "lane_closure",
    "unmapped_beside",
    "on_ramp",
    "breakdown_ramp",
)
#: The kinds with an on-ramp (their own suite, ``merge``; the others make the standard grid).
RAMP_KINDS: tuple[str, ...] = ("on_ramp", "breakdown_ramp")
ROAD_VARIANTS: tuple[str, ...] = ("straight", "curved")
NOISE_LEVEL_NAMES: tuple[str, ...] = ("clean", "moderate", "heavy")
RATES_HZ: tuple[int, ...] = (10, 25)
MIN_DURATION_S = 30.0
MAX_DURATION_S = 3600.0

#: Keys a ``meta.json`` must have.
REQUIRED_KEYS: tuple[str, ...] = ("kind", "duration_s")
#: Keys it may have; other keys are kept in ``ScenarioMeta.extra`` and otherwise ignored.
KNOWN_KEYS: tuple[str, ...] = (
    "kind",
    "seed",
    "rate_hz",
    "noise",
    "duration_s",
    "absent_types",
    "counts",
)


@dataclass(frozen=True)
class ScenarioMeta:
    """One scenario's metadata.

    ``kind``: scenario family (e.g. ``"accident"``, ``"jam"``, ``"normal"``);
    ``seed``: random seed it was generated with (``None`` for recorded data);
    ``rate_hz``: sensor frame rate in Hz; ``noise``: name of the sensor-noise model;
    ``duration_s``: length of the recording in s (> 0; the false-alarm rate divides by it);
    ``absent_types``: event types known not to occur (the truth has none, so every prediction of
    them is a false alarm); ``counts``: free-form non-negative integer counts (events per type,
    vehicles, …); ``extra``: unknown keys of the file, kept as read.
    """

    kind: str
    duration_s: float
    seed: int | None = None
    rate_hz: float | None = None
    noise: str | None = None
    absent_types: tuple[str, ...] = ()
    counts: Mapping[str, int] = field(default_factory=dict, compare=False, hash=False)
    extra: Mapping[str, Any] = field(default_factory=dict, compare=False, hash=False)

    def __post_init__(self) -> None:
        _validate(self.to_dict(), source="<memory>")
        object.__setattr__(self, "absent_types", tuple(self.absent_types))
        object.__setattr__(self, "counts", dict(self.counts))
        object.__setattr__(self, "extra", dict(self.extra))

    def to_dict(self) -> dict[str, Any]:
        """The ``meta.json`` object; optional keys that are ``None`` are left out."""
        out: dict[str, Any] = dict(self.extra)
        out["kind"] = self.kind
        if self.seed is not None:
            out["seed"] = self.seed
        if self.rate_hz is not None:
            out["rate_hz"] = self.rate_hz
        if self.noise is not None:
            out["noise"] = self.noise
        out["duration_s"] = self.duration_s
        out["absent_types"] = list(self.absent_types)
        out["counts"] = dict(self.counts)
        return out

    @classmethod
    def from_dict(cls, obj: Any, *, source: str = "<memory>") -> ScenarioMeta:
        """Validate a parsed ``meta.json`` object; errors name ``source`` and the key."""
        _validate(obj, source=source)
        rate = obj.get("rate_hz")
        return cls(
            kind=obj["kind"],
            duration_s=float(obj["duration_s"]),
            seed=obj.get("seed"),
            rate_hz=None if rate is None else float(rate),
            noise=obj.get("noise"),
            absent_types=tuple(obj.get("absent_types") or ()),
            counts=dict(obj.get("counts") or {}),
            extra={k: v for k, v in obj.items() if k not in KNOWN_KEYS},
        )


def _validate(obj: Any, *, source: str) -> None:
    def fail(key: str | None, msg: str) -> InputError:
        return InputError(msg, source=source, field=key)

    if not isinstance(obj, dict):
        raise fail(None, f"expected a JSON object, got {type(obj).__name__}")
    for key in REQUIRED_KEYS:
        if key not in obj:
            raise fail(key, "missing required key")
    if not isinstance(obj["kind"], str) or not obj["kind"]:
        raise fail("kind", f"expected a non-empty string, got {obj['kind']!r}")
    if not _positive(obj["duration_s"]):
        raise fail("duration_s", f"expected a finite number > 0, got {obj['duration_s']!r}")
    seed = obj.get("seed")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int)):
        raise fail("seed", f"expected an integer, got {seed!r}")
    rate = obj.get("rate_hz")
    if rate is not None and not _positive(rate):
        raise fail("rate_hz", f"expected a finite number > 0, got {rate!r}")
    noise = obj.get("noise")
    if noise is not None and not isinstance(noise, str):
        raise fail("noise", f"expected a string, got {noise!r}")
    absent = obj.get("absent_types", [])
    if absent is None:
        absent = []
    if not isinstance(absent, list | tuple) or not all(isinstance(t, str) and t for t in absent):
        raise fail("absent_types", f"expected a list of non-empty strings, got {absent!r}")
    if len(set(absent)) != len(absent):
        raise fail("absent_types", f"duplicate type in {list(absent)!r}")
    counts = obj.get("counts", {})
    if counts is None:
        counts = {}
    if not isinstance(counts, Mapping):
        raise fail("counts", f"expected a JSON object, got {counts!r}")
    for key, value in counts.items():
        if (
            not isinstance(key, str)
            or isinstance(value, bool)
            or not isinstance(value, int)
            or value < 0
        ):
            raise fail("counts", f"expected non-negative integer counts, got {key!r}: {value!r}")


def _positive(value: Any) -> bool:
    return (
        not isinstance(value, bool)
        and isinstance(value, int | float)
        and math.isfinite(value)
        and value > 0
    )
