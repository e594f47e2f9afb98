"""What every command shares: the consoles, the bad-input exit, and SIGTERM taken as Ctrl-C by
the commands that run worker pools.

On a terminal the consoles are as wide as the terminal. When the output is not a terminal (a
pipe, a file, CI) they are :data:`PIPE_WIDTH` columns wide, so tables take the width of their
content instead of being cut to 80 columns; ``COLUMNS`` still sets the width where it is given.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from rich.console import Console, ConsoleDimensions

#: Console width, characters, when the output is not a terminal and ``COLUMNS`` is not set.
PIPE_WIDTH = 1000


class _Console(Console):
    """A rich console that is as wide as its content when it does not write to a terminal."""

    @property
    def size(self) -> ConsoleDimensions:
        size = super().size
        if self.is_terminal or "COLUMNS" in self._environ:
            return size
        return ConsoleDimensions(PIPE_WIDTH, size.height)


console = _Console()
err_console = _Console(stderr=True, highlight=False, soft_wrap=True)


def _interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


@contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Within: SIGTERM raises KeyboardInterrupt, so that a command stopped by a service manager
    (or ``kill``) takes its Ctrl-C path: its worker processes stopped, what is done kept, exit
    130. Without it the default action ends the process at once and its pool's workers live on
    (in the main thread only; elsewhere nothing changes)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGTERM, _interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)
