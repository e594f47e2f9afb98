"""roadwatch: accident and incident detection on highways from roadside sensor trajectories.

The package's top-level names (:class:`Event`, :class:`InputError`, :class:`Recording`) load on
first use (PEP 562), so ``import roadwatch.cli.main`` (``roadwatch --help``) loads neither numpy
nor pyarrow.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from roadwatch.errors import InputError
    from roadwatch.events import Event
    from roadwatch.recording import Recording

__all__ = ["Event", "InputError", "Recording"]
__version__ = "0.1.0"

#: Top-level name -> the module that defines it.
_EXPORTS = {
    "Event": "roadwatch.events",
    "InputError": "roadwatch.errors",
    "Recording": "roadwatch.recording",
}


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module 'roadwatch' has no attribute {name!r}")
    return getattr(importlib.import_module(_EXPORTS[name]), name)
