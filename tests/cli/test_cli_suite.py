"""``roadwatch suite``: bad options exit with code 2; a one-scenario suite prints its tables and
writes the JSON report (the run needs SUMO)."""

from __future__ import annotations

import orjson
import pytest

from roadwatch.evaluate import suite as suite_mod
from roadwatch.evaluate.suite import SuiteSpec
from roadwatch.sim.run import sumo_available


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--spec", "huge"], "unknown suite"),
        (["--workers", "0"], "at least 1 worker"),
        (["--preset", "no-such-preset", "--no-cache"], "no-such-preset"),
    ],
)
def test_bad_options_exit_2(cli, args, message) -> None:
    res = cli("suite", *args)
    assert res.exit_code == 2
    assert message in res.stderr
    assert "Traceback" not in res.stderr


def test_json_to_a_folder_is_bad_input(cli, tmp_path) -> None:
    res = cli("suite", "--json", tmp_path, "--no-cache")
    assert res.exit_code == 2
    assert "is a folder" in res.stderr


@pytest.mark.sim
@pytest.mark.skipif(not sumo_available(), reason="SUMO (roadwatch[sim]) is not installed")
def test_one_scenario_suite(cli, tmp_path, monkeypatch) -> None:
    tiny = SuiteSpec("tiny", ("normal",), (1,), ("clean",), (10,), 30.0)
    monkeypatch.setitem(suite_mod.SPECS, "tiny", tiny)
    out = tmp_path / "report.json"
    res = cli("suite", "--spec", "tiny", "--preset", "paper", "--cache", tmp_path / "c",
              "--workers", 1, "--json", out)  # fmt: skip
    assert res.exit_code == 0, res.stderr
    text = " ".join(res.stdout.split())  # the console wraps at the test terminal's width
    assert "Accident detection" in text and "1 simulated" in text
    doc = orjson.loads(out.read_bytes())
    assert doc["spec"]["n_scenarios"] == 1 and doc["n_generated"] == 1
    rep = doc["reports"]["paper"]
    assert rep["n_scenarios"] == 1 and rep["quiet_scenarios"] == 1
    assert rep["overall"]["duration_s"] == 30.0
    assert doc["targets"]["paper"][0]["name"] == "accident precision"
    # a normal scenario declares accidents absent: every accident claim is a quiet alarm
    acc = next(t for t in rep["overall"]["types"] if t["type"] == "accident")
    assert acc["absent"] and acc["fp"] == rep["quiet_alarm_counts"]["accident"]
    again = cli("suite", "--spec", "tiny", "--preset", "paper", "--cache", tmp_path / "c",
                "--workers", 1, "--quiet")  # fmt: skip
    assert again.exit_code == 0 and "1 from cache" in " ".join(again.stdout.split())
