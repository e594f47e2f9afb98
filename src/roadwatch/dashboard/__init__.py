"""The operator's live dashboard: static files (HTML, JS, CSS, vendored libraries) that
``roadwatch serve`` serves at ``/``. The page talks only to the service's JSON API."""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path


def static_dir() -> Path:
    """The folder of the dashboard's files (``index.html`` and its assets)."""
    return Path(str(files("roadwatch.dashboard") / "static"))
