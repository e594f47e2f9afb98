"""What every command shares: the consoles and the bad-input exit."""

from __future__ import annotations

from rich.console import Console

console = Console()
err_console = Console(stderr=True, highlight=False, soft_wrap=True)

#: Exit code for bad usage or bad input (contract section 4).
EXIT_BAD_INPUT = 2
