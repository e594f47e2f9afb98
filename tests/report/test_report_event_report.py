from __future__ import annotations

from roadwatch.events import Event
from roadwatch.report.event_report import rules_fired, verifier_rows


def ev(**details):
    return Event(
        type="accident",
        track_ids=("1", "2"),
        start_time=10.0,
        end_time=20.0,
        x=0.0,
        y=0.0,
        details=details,
    )


def test_rules_fired_from_the_hit_kinds_else_the_type():
    assert rules_fired(ev(kinds=["lateral_contact", "rear_contact"])) == [
        "lateral_contact",
        "rear_contact",
    ]
    assert rules_fired(
        Event(type="breakdown", track_ids=("1",), start_time=0.0, end_time=1.0, x=0.0, y=0.0)
    ) == ["breakdown"]


def test_verifier_rows_as_the_verifier_writes_them():
    vision = {
        "confirmed": True,
        "seen": True,
        "confidence": 0.8712,
        "confirmed_frame": 57,
        "cameras": {
            "south1": {"frames": 12, "best_run": 4, "confirmed_frame": 57},
            "south2": {"frames": 12, "best_run": 1, "confirmed_frame": None},
        },
        "not_seeing": {"north": {"height_px": 3.1, "visible_share": 0.2}},
    }
    assert verifier_rows(ev(vision=vision)) == [
        ("south1", "confirmed", "12", "4", "57"),
        ("south2", "not confirmed", "12", "1", "-"),
        ("north", "cannot see the place", "-", "-", "-"),
        ("all cameras", "confirmed", "-", "-", "confidence 0.87"),
    ]
    assert verifier_rows(ev()) == []
