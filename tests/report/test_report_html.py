from __future__ import annotations

import pytest

from roadwatch.errors import InputError
from roadwatch.report.html import Card, FigureItem, Section, Table, safe_name, write_report
from roadwatch.report.style import new_figure


def _fig():
    fig = new_figure(2.0, 3.0)
    fig.subplots().plot([0, 1], [0, 1])
    return fig


def test_text_is_escaped_and_figures_written_beside(tmp_path):
    out = tmp_path / "x.html"
    card = Card(
        "<script>alert(1)</script>",
        (("a&b", "<i>"),),
        (Table(("k", "v"), (("<b>", "1"),)),),
        (FigureItem("one fig", _fig(), "cap"),),
    )
    written = write_report(out, "t", [Section("s", (card,))])
    text = out.read_text()
    assert "<script>" not in text and "&lt;script&gt;" in text and "a&amp;b" in text
    assert [p.name for p in written] == ["x.html", "one-fig.png", "one-fig.svg"]
    assert (tmp_path / "x_files" / "one-fig.svg").read_text().lstrip().startswith("<?xml")


def test_duplicate_figure_names_and_folders_are_refused(tmp_path):
    card = Card("c", figures=(FigureItem("a", _fig()), FigureItem("a", _fig())))
    with pytest.raises(ValueError, match="used twice"):
        write_report(tmp_path / "x.html", "t", [Section("s", (card,))])
    with pytest.raises(InputError, match="is a folder"):
        write_report(tmp_path, "t", [])


@pytest.mark.parametrize(
    ("text", "stem"), [("a b/c", "a-b-c"), ("///", "figure"), ("ok_1", "ok_1")]
)
def test_safe_name(text, stem):
    assert safe_name(text) == stem
