"""The one error type for bad input: it names the file, the field and, where it applies, the row."""

from __future__ import annotations

from pathlib import Path


class InputError(ValueError):
    """Bad input. ``str(err)`` is a single line: ``FILE: field 'F', row R: what is wrong``.

    ``source`` is the file (or a description such as ``<memory>``), ``field`` the column, key or
    property, ``row`` the 1-based data row (CSV: not counting the header) or record index.
    """

    def __init__(
        self,
        message: str,
        *,
        source: str | Path | None = None,
        field: str | None = None,
        row: int | None = None,
    ) -> None:
        self.source = str(source) if source is not None else None
        self.field = field
        self.row = row
        self.reason = message
        parts = []
        if self.source:
            parts.append(self.source)
        where = []
        if field is not None:
            where.append(f"field '{field}'")
        if row is not None:
            where.append(f"row {row}")
        head = ": ".join(parts)
        loc = ", ".join(where)
        text = " ".join(
            s for s in (head + (":" if head else ""), loc + (":" if loc else ""), message) if s
        )
        super().__init__(" ".join(text.split("\n")))

    def with_source(self, source: str | Path) -> InputError:
        """The same error, attributed to ``source`` (readers call this when the core raised it)."""
        return InputError(self.reason, source=source, field=self.field, row=self.row)
