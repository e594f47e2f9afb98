"""What every command shares: the consoles and the bad-input exit.

On a terminal the consoles are as wide as the terminal. When the output is not a terminal (a
pipe, a file, CI) they are :data:`PIPE_WIDTH` columns wide, so tables take the width of their
content instead of being cut to 80 columns; ``COLUMNS`` still sets the width where it is given.
"""

from __future__ import annotations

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
