"""The HTML writer: one self-contained file (styles inline, figures embedded as base64 PNG,
nothing loaded from the network) and every figure also written beside it as PNG and SVG, in
``REPORT_files/`` next to ``REPORT.html``.

A report is built from :class:`Section` records holding cards; a :class:`Card` holds a title,
key-value facts, tables and figures. Text is escaped; nothing from an input is put into the
page unescaped.
"""

from __future__ import annotations

import base64
import html
import io
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from roadwatch.errors import InputError
from roadwatch.io.atomic import atomic_path
from roadwatch.report.style import PNG_DPI

#: Figure file formats written beside the HTML.
FIGURE_FORMATS: tuple[str, ...] = ("png", "svg")
STYLE = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:2em auto;
max-width:1100px;color:#222;padding:0 1em}
h1{font-size:1.6em}h2{font-size:1.25em;border-bottom:1px solid #ccc;padding-bottom:.2em}
.card{border:1px solid #ddd;border-radius:6px;padding:1em;margin:1em 0;background:#fafafa}
.card h3{margin-top:0}table{border-collapse:collapse;margin:.5em 0;font-size:.9em}
th,td{border:1px solid #ccc;padding:.25em .6em;text-align:right}
th:first-child,td:first-child{text-align:left}th{background:#eee}
dl{display:grid;grid-template-columns:max-content auto;gap:.1em 1em;font-size:.9em}
dt{font-weight:600}dd{margin:0}figure{margin:.8em 0}img{max-width:100%;height:auto}
figcaption{font-size:.85em;color:#555}.meta{color:#666;font-size:.85em}
"""


@dataclass(frozen=True)
class Table:
    """A table: header cells and rows of cells (text)."""

    header: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    caption: str = ""


@dataclass(frozen=True, eq=False)
class FigureItem:
    """A figure with the file stem it is written under (letters, digits, ``-``, ``_``)."""

    name: str
    figure: Figure
    caption: str = ""


@dataclass(frozen=True, eq=False)
class Card:
    """One card: a title, facts (key, value), tables and figures, in that order."""

    title: str
    facts: tuple[tuple[str, str], ...] = ()
    tables: tuple[Table, ...] = ()
    figures: tuple[FigureItem, ...] = ()


@dataclass(frozen=True, eq=False)
class Section:
    title: str
    cards: tuple[Card, ...] = field(default_factory=tuple)
    intro: str = ""


def safe_name(text: str) -> str:
    """A file stem from any text: runs of other characters become ``-``."""
    return re.sub(r"[^A-Za-z0-9_-]+", "-", text).strip("-") or "figure"


def render_figure(fig: Figure, fmt: str) -> bytes:
    """The figure as PNG (at :data:`PNG_DPI`) or SVG bytes."""
    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=PNG_DPI)
    return buf.getvalue()


def _esc(text: object) -> str:
    return html.escape(str(text), quote=True)


def _table_html(t: Table) -> str:
    head = "".join(f"<th>{_esc(h)}</th>" for h in t.header)
    body = "".join("<tr>" + "".join(f"<td>{_esc(c)}</td>" for c in r) + "</tr>" for r in t.rows)
    cap = f"<caption>{_esc(t.caption)}</caption>" if t.caption else ""
    return f"<table>{cap}<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def write_report(
    path: str | Path, title: str, sections: Sequence[Section], *, subtitle: str = ""
) -> list[Path]:
    """Write the HTML file (atomically) and its figures beside it; returns every path written
    (the HTML first). Figure names must be unique within the report."""
    path = Path(path)
    if path.is_dir():
        raise InputError("is a folder, expected an .html file to write", source=path)
    files_dir = path.with_name(path.stem + "_files")
    try:
        files_dir.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise InputError(
            f"cannot create the figures folder ({err.strerror})", source=files_dir
        ) from None
    written: list[Path] = []
    seen: set[str] = set()
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>{_esc(title)}</title><style>{STYLE}</style></head><body>",
        f"<h1>{_esc(title)}</h1>",
    ]
    if subtitle:
        parts.append(f"<p class='meta'>{_esc(subtitle)}</p>")
    for sec in sections:
        parts.append(f"<section><h2>{_esc(sec.title)}</h2>")
        if sec.intro:
            parts.append(f"<p>{_esc(sec.intro)}</p>")
        for card in sec.cards:
            parts.append(f"<div class='card'><h3>{_esc(card.title)}</h3>")
            if card.facts:
                parts.append(
                    "<dl>"
                    + "".join(f"<dt>{_esc(k)}</dt><dd>{_esc(v)}</dd>" for k, v in card.facts)
                    + "</dl>"
                )
            parts.extend(_table_html(t) for t in card.tables)
            for item in card.figures:
                name = safe_name(item.name)
                if name in seen:
                    raise ValueError(f"figure name {name!r} used twice in one report")
                seen.add(name)
                png = b""
                for k, fmt in enumerate(FIGURE_FORMATS):
                    if k == 1:  # the layout of the first rendering holds: keep it, don't redo it
                        item.figure.set_layout_engine("none")
                    data = render_figure(item.figure, fmt)
                    target = files_dir / f"{name}.{fmt}"
                    with atomic_path(target) as tmp:
                        tmp.write_bytes(data)
                    written.append(target)
                    if fmt == "png":
                        png = data
                b64 = base64.b64encode(png).decode("ascii")
                cap = f"<figcaption>{_esc(item.caption)}</figcaption>" if item.caption else ""
                parts.append(
                    f"<figure id='{name}'><img alt='{_esc(item.caption or name)}' "
                    f"src='data:image/png;base64,{b64}'>{cap}</figure>"
                )
            parts.append("</div>")
        parts.append("</section>")
    parts.append("</body></html>")
    with atomic_path(path) as tmp:
        tmp.write_text("".join(parts), encoding="utf-8")
    return [path, *written]
