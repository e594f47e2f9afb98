"""Events as JSON Lines (contract section 3)."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import orjson

from roadwatch.errors import InputError
from roadwatch.events import Event
from roadwatch.io.atomic import atomic_path
from roadwatch.road.georef import Georeference

#: Decimals of the ``lat`` / ``lon`` written with events (1e-7 degrees, about 1 cm).
LATLON_DECIMALS = 7


def read_events(path: str | Path) -> list[Event]:
    """Read an events file. Blank lines are skipped; an empty file is zero events."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as err:
        raise InputError(f"cannot read events file ({err.strerror})", source=path) from None
    events = []
    for i, line in enumerate(data.splitlines(), start=1):
        if not line.strip():
            continue
        try:
            obj = orjson.loads(line)
        except orjson.JSONDecodeError as err:
            raise InputError(f"not valid JSON ({err})", source=path, row=i) from None
        events.append(Event.from_dict(obj, source=str(path), row=i))
    return events


def events_to_jsonl(events: Iterable[Event], georef: Georeference | None = None) -> bytes:
    """Serialise events, one compact JSON object per line.

    With a ``georef`` (the lane map's) each object also gets ``lat`` / ``lon`` (WGS84 degrees,
    :data:`LATLON_DECIMALS` decimals) of its ``x``, ``y``; reading ignores them.
    """
    opts = orjson.OPT_SERIALIZE_NUMPY | orjson.OPT_APPEND_NEWLINE
    dicts = [e.to_dict() for e in events]
    if georef is not None and dicts:
        lat, lon = georef.to_wgs84([d["x"] for d in dicts], [d["y"] for d in dicts])
        for d, la, lo in zip(dicts, lat.tolist(), lon.tolist(), strict=True):
            d["lat"], d["lon"] = round(la, LATLON_DECIMALS), round(lo, LATLON_DECIMALS)
    return b"".join(orjson.dumps(d, option=opts) for d in dicts)


def write_events(
    path: str | Path, events: Iterable[Event], georef: Georeference | None = None
) -> Path:
    """Write events atomically (a crash leaves the previous file, never half a file); with a
    ``georef`` they carry ``lat`` / ``lon`` (:func:`events_to_jsonl`)."""
    path = Path(path)
    payload = events_to_jsonl(events, georef)
    with atomic_path(path) as tmp:
        tmp.write_bytes(payload)
    return path
