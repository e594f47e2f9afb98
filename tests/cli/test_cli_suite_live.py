"""``roadwatch suite --check-live``: the stream driver runs on every scenario too; identical
final events pass, a difference is listed and the run exits with code 1 (the run needs SUMO)."""

from __future__ import annotations

import orjson
import pytest

from roadwatch.evaluate import suite as suite_mod
from roadwatch.evaluate.suite import SuiteSpec, events_diff
from roadwatch.events import Event
from roadwatch.runners import suite as runner_mod
from roadwatch.sim.run import sumo_available

EV = Event(
    type="breakdown",
    track_ids=("7",),
    start_time=1.0,
    end_time=40.0,
    x=10.0,
    y=2.0,
    detected_time=31.0,
    details={"a": 1},
)


def test_events_diff_names_where_they_differ():
    assert events_diff([EV], [EV.with_(details={"a": 1})]) == ""
    assert events_diff([EV], [EV.with_(details={"a": 2})]) == (
        "1 events; event 0 (breakdown at 1.00 s) differs in ['details']"
    )
    assert events_diff([EV], [EV.with_(end_time=41.0, detected_time=30.0)]).endswith(
        "differs in ['detected_time', 'end_time']"
    )
    assert events_diff([EV], []) == "1 batch events, 0 live"


@pytest.mark.sim
@pytest.mark.skipif(not sumo_available(), reason="SUMO (roadwatch[sim]) is not installed")
def test_check_live(cli, tmp_path, monkeypatch) -> None:
    tiny = SuiteSpec("tiny", ("normal",), (1,), ("clean",), (10,), 30.0)
    monkeypatch.setitem(suite_mod.SPECS, "tiny", tiny)
    out = tmp_path / "report.json"
    args = ("suite", "--spec", "tiny", "--preset", "default", "--cache", tmp_path / "c",
            "--workers", 1, "--quiet", "--check-live")  # fmt: skip
    res = cli(*args, "--json", out)
    assert res.exit_code == 0, res.stderr
    assert "live = batch 'default': 1 of 1 scenarios identical" in " ".join(res.stdout.split())
    rep = orjson.loads(out.read_bytes())["reports"]["default"]
    assert (rep["live_checked"], rep["live_mismatches"]) == (1, {})
    # a stream driver that adds an event: listed, exit 1
    real = runner_mod.run_stream
    monkeypatch.setattr(runner_mod, "run_stream", lambda *a: [*real(*a), EV])
    res = cli(*args)
    assert res.exit_code == 1
    text = " ".join(res.stdout.split())
    assert "1 DIFFER" in text and "live != batch normal-s1-clean-10hz-30s" in text
