"""Reading one JSON document from a file, with bad input reported as :class:`InputError`."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import orjson

from roadwatch.errors import InputError


def load_json(path: str | Path, what: str = "file") -> Any:
    """The parsed document at ``path``; ``what`` names it in the errors (e.g. ``lane map``).

    Unreadable, empty or invalid files raise a one-line :class:`InputError` naming the file.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as err:
        raise InputError(f"cannot read {what} ({err.strerror})", source=path) from None
    if not raw.strip():
        raise InputError(f"empty {what} (not valid JSON)", source=path)
    try:
        return orjson.loads(raw)
    except orjson.JSONDecodeError as err:
        raise InputError(f"{what} is not valid JSON ({err})", source=path) from None
