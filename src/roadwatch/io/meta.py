"""Scenario ``meta.json`` files (see :class:`roadwatch.scenario.ScenarioMeta` for the fields)."""

from __future__ import annotations

from pathlib import Path

import orjson

from roadwatch.io.atomic import atomic_path
from roadwatch.io.jsonfile import load_json
from roadwatch.scenario import ScenarioMeta


def read_meta(path: str | Path) -> ScenarioMeta:
    """Read and validate a ``meta.json``; any problem is an ``InputError`` naming file and key."""
    return ScenarioMeta.from_dict(load_json(path, "meta file"), source=str(path))


def write_meta(path: str | Path, meta: ScenarioMeta) -> Path:
    """Write ``meta`` as indented JSON, atomically (never half a file)."""
    path = Path(path)
    payload = orjson.dumps(meta.to_dict(), option=orjson.OPT_INDENT_2 | orjson.OPT_APPEND_NEWLINE)
    with atomic_path(path) as tmp:
        tmp.write_bytes(payload)
    return path
