"""Events as JSON Lines (contract section 3)."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import orjson

from roadwatch.errors import InputError
from roadwatch.events import Event
from roadwatch.io.atomic import atomic_path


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


def events_to_jsonl(events: Iterable[Event]) -> bytes:
    """Serialise events, one compact JSON object per line."""
    opts = orjson.OPT_SERIALIZE_NUMPY | orjson.OPT_APPEND_NEWLINE
    return b"".join(orjson.dumps(e.to_dict(), option=opts) for e in events)


def write_events(path: str | Path, events: Iterable[Event]) -> Path:
    """Write events atomically (a crash leaves the previous file, never half a file)."""
    path = Path(path)
    payload = events_to_jsonl(events)
    with atomic_path(path) as tmp:
        tmp.write_bytes(payload)
    return path
