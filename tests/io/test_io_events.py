from __future__ import annotations

import pytest

from roadwatch.errors import InputError
from roadwatch.events import Event
from roadwatch.io.events import read_events, write_events


def test_round_trip(tmp_path):
    events = [
        Event("accident", ("1", "2"), 10.0, 30.0, 5.0, -1.5, detected_time=10.4, confidence=0.9),
        Event("breakdown", ("3",), 1.0, 2.0, 0.0, 0.0, status="withdrawn"),
    ]
    path = write_events(tmp_path / "e.jsonl", events)
    assert read_events(path) == events
    assert len(path.read_text().splitlines()) == 2


def test_empty_and_blank_lines(tmp_path):
    path = tmp_path / "e.jsonl"
    path.write_text("\n\n")
    assert read_events(path) == []


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ('{"type": "accident"\n', "row 1: not valid JSON"),
        ("\n[1, 2]\n", "row 2: expected a JSON object"),
    ],
)
def test_bad_lines_are_named(tmp_path, text, fragment):
    path = tmp_path / "e.jsonl"
    path.write_text(text)
    with pytest.raises(InputError, match=fragment):
        read_events(path)


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="cannot read events file"):
        read_events(tmp_path / "nope.jsonl")
