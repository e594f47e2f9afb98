"""Scenario ``meta.json`` files (see :class:`roadwatch.scenario.ScenarioMeta` for the fields)."""

from __future__ import annotations

from pathlib import Path

import orjson

from roadwatch.errors import InputError
from roadwatch.io.atomic import atomic_path
from roadwatch.scenario import ScenarioMeta


def read_meta(path: str | Path) -> ScenarioMeta:
    """Read and validate a ``meta.json``; any problem is an ``InputError`` naming file and key."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as err:
        raise InputError(f"cannot read meta file ({err.strerror})", source=path) from None
    try:
        obj = orjson.loads(data)
    except orjson.JSONDecodeError as err:
        raise InputError(f"not valid JSON ({err})", source=path) from None
    return ScenarioMeta.from_dict(obj, source=str(path))


def write_meta(path: str | Path, meta: ScenarioMeta) -> Path:
    """Write ``meta`` as indented JSON, atomically (never half a file)."""
    path = Path(path)
    payload = orjson.dumps(meta.to_dict(), option=orjson.OPT_INDENT_2 | orjson.OPT_APPEND_NEWLINE)
    with atomic_path(path) as tmp:
        tmp.write_bytes(payload)
    return path
