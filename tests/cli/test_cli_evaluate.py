"""``roadwatch evaluate``: table and JSON output, duration sources, bad input -> exit 2."""

from __future__ import annotations

from pathlib import Path

import orjson
import pytest

from roadwatch.events import Event
from roadwatch.io.events import write_events
from roadwatch.io.meta import write_meta
from roadwatch.scenario import ScenarioMeta


def ev(start, end, x=0.0, y=0.0, *, type="accident", tracks=("t1",), **kw) -> Event:
    return Event(type=type, track_ids=tracks, start_time=start, end_time=end, x=x, y=y, **kw)


TRUTH = [ev(10, 20), ev(100, 110, 500, 0, tracks=("b",))]
PRED = [
    ev(11, 20, confidence=0.9, detected_time=12.0),  # TP, delay 2 s
    ev(11, 20, confidence=0.8, detected_time=13.0),  # duplicate -> FP
    ev(300, 310, type="breakdown", confidence=0.6, detected_time=301.0),  # FP
    ev(100, 110, 500, 0, status="withdrawn"),  # ignored
]


@pytest.fixture
def files(tmp_path: Path) -> tuple[Path, Path]:
    pred, truth = tmp_path / "pred.jsonl", tmp_path / "truth.jsonl"
    write_events(pred, PRED)
    write_events(truth, TRUTH)
    return pred, truth


def run_json(cli, *args) -> dict:
    res = cli("evaluate", *args, "--json")
    assert res.exit_code == 0, res.output
    return orjson.loads(res.stdout)


def test_json_report(cli, files):
    pred, truth = files
    d = run_json(cli, "--pred", pred, "--truth", truth, "--duration", 1800)
    acc, brk = d["types"]
    assert acc["type"] == "accident" and brk["type"] == "breakdown"
    # accident: ranked 0.9 T, 0.8 F; 2 truths -> P 1/2, R 1/2, F1 2/(2+1+1) = 1/2, AP 1/2
    assert (acc["tp"], acc["fp"], acc["fn"]) == (1, 1, 1)
    assert acc["precision"] == acc["recall"] == acc["f1"] == acc["ap"] == 0.5
    assert acc["mean_delay_s"] == acc["max_delay_s"] == 2.0
    assert acc["false_alarms_per_hour"] == 2.0  # 1 FP / 0.5 h
    assert (brk["fp"], brk["precision"], brk["recall"], brk["ap"]) == (1, 0.0, None, None)
    # all: 0.9 T, 0.8 F, 0.6 F; 2 truths -> AP 1/2; 2 FP / 0.5 h
    assert d["all"]["ap"] == 0.5 and d["all"]["false_alarms_per_hour"] == 4.0
    assert d["duration_s"] == 1800.0 and d["ignored"]["withdrawn_pred"] == 1


def test_table_output(cli, files):
    pred, truth = files
    res = cli("evaluate", "--pred", pred, "--truth", truth, "--duration", 3600)
    assert res.exit_code == 0, res.output
    out = res.stdout
    for text in ("accident", "breakdown", "all", "0.500", "2.00", "AP", "FA/h"):
        assert text in out
    assert not out.lstrip().startswith("{")


def test_duration_sources(cli, files, tmp_path):
    pred, truth = files
    # span of the events: earliest start 10 s, latest end/detected 310 s -> 300 s
    assert run_json(cli, "--pred", pred, "--truth", truth)["duration_s"] == 300.0
    meta = tmp_path / "meta.json"
    write_meta(meta, ScenarioMeta(kind="accident", duration_s=900.0, absent_types=("breakdown",)))
    d = run_json(cli, "--pred", pred, "--truth", truth, "--meta", meta)
    assert d["duration_s"] == 900.0
    brk = d["types"][1]
    assert brk["absent"] and brk["false_alarms_per_hour"] == 4.0  # 1 FP / 0.25 h
    assert d["absent_types"] == ["breakdown"]
    # --duration wins over meta.json
    d = run_json(cli, "--pred", pred, "--truth", truth, "--meta", meta, "--duration", 3600)
    assert d["duration_s"] == 3600.0


def test_slack_and_radius_options(cli, tmp_path):
    pred, truth = tmp_path / "p.jsonl", tmp_path / "t.jsonl"
    write_events(truth, [ev(10, 20, tracks=("a",))])
    write_events(pred, [ev(27, 30, 40, 0, tracks=("b",))])  # 7 s late, 40 m away
    args = ("--pred", pred, "--truth", truth)
    assert run_json(cli, *args)["all"]["tp"] == 0
    assert run_json(cli, *args, "--slack", 7)["all"]["tp"] == 0
    d = run_json(cli, *args, "--slack", 7, "--radius", 40)
    assert d["all"]["tp"] == 1 and d["match"]["radius_m"] == 40.0


@pytest.mark.parametrize("which", ["pred", "truth", "both"])
def test_empty_files(cli, files, tmp_path, which):
    pred, truth = files
    empty = tmp_path / "empty.jsonl"
    empty.write_bytes(b"")
    if which in ("pred", "both"):
        pred = empty
    if which in ("truth", "both"):
        truth = empty
    d = run_json(cli, "--pred", pred, "--truth", truth, "--duration", 3600)
    o = d["all"]
    expected = {"pred": (0, 0, 2), "truth": (0, 3, 0), "both": (0, 0, 0)}[which]
    assert (o["tp"], o["fp"], o["fn"]) == expected
    if which == "both":
        assert d["types"] == [] and o["ap"] is None and o["false_alarms_per_hour"] == 0.0
        # no events and no duration: the rate is unknown, not an error
        assert (
            run_json(cli, "--pred", pred, "--truth", truth)["all"]["false_alarms_per_hour"] is None
        )


def _bad_cases(tmp_path: Path, files: tuple[Path, Path]):
    pred, truth = files
    bad_json = tmp_path / "bad_json.jsonl"
    bad_json.write_bytes(orjson.dumps(TRUTH[0].to_dict()) + b"\n{not json\n")
    no_x = tmp_path / "no_x.jsonl"
    obj = TRUTH[0].to_dict()
    del obj["x"]
    no_x.write_bytes(orjson.dumps(obj) + b"\n")
    bad_meta = tmp_path / "bad_meta.json"
    bad_meta.write_bytes(b'{"kind": "normal", "duration_s": -5}')
    meta_absent = tmp_path / "meta_absent.json"
    meta_absent.write_bytes(b'{"kind": "normal", "duration_s": 60, "absent_types": ["accident"]}')
    missing = tmp_path / "missing.jsonl"
    return {
        "missing pred": (["--pred", missing, "--truth", truth], str(missing), "cannot read"),
        "missing truth": (["--pred", pred, "--truth", missing], str(missing), "cannot read"),
        "invalid json line": (["--pred", bad_json, "--truth", truth], str(bad_json), "row 2"),
        "missing key": (["--pred", pred, "--truth", no_x], str(no_x), "field 'x'"),
        "bad meta": (
            ["--pred", pred, "--truth", truth, "--meta", bad_meta],
            str(bad_meta),
            "field 'duration_s'",
        ),
        "missing meta": (
            ["--pred", pred, "--truth", truth, "--meta", missing],
            str(missing),
            "cannot read",
        ),
        "truth of absent type": (
            ["--pred", pred, "--truth", truth, "--meta", meta_absent],
            str(meta_absent),
            "declared absent",
        ),
        "negative duration": (
            ["--pred", pred, "--truth", truth, "--duration", -1],
            "--duration",
            "> 0",
        ),
        "negative slack": (["--pred", pred, "--truth", truth, "--slack", -1], "--slack", ">= 0"),
    }


CASES = [
    "missing pred",
    "missing truth",
    "invalid json line",
    "missing key",
    "bad meta",
    "missing meta",
    "truth of absent type",
    "negative duration",
    "negative slack",
]


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("as_json", [False, True])
def test_bad_input_exits_2_with_one_line(cli, files, tmp_path, case, as_json):
    args, name, fragment = _bad_cases(tmp_path, files)[case]
    res = cli("evaluate", *args, *(["--json"] if as_json else []))
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert name in lines[0] and fragment in lines[0]
    assert "Traceback" not in res.output
    assert res.stdout == ""


def test_missing_required_option_is_usage_error(cli, files):
    res = cli("evaluate", "--pred", files[0])
    assert res.exit_code == 2
    assert "--truth" in res.output


def test_help(cli):
    res = cli("evaluate", "--help")
    assert res.exit_code == 0
    for opt in ("--pred", "--truth", "--json", "--meta", "--duration", "--slack", "--radius"):
        assert opt in res.stdout


def test_events_span():
    from roadwatch.cli.evaluate import events_span

    assert events_span([]) is None
    # earliest start 5; latest of end 20 and detected 26 -> 21 s
    assert (
        events_span([ev(10, 20, detected_time=26.0), ev(5, 8), ev(7, 9, detected_time=0.0)]) == 21.0
    )
    assert events_span([ev(3, 3)]) == 0.0


def test_dont_care_truth_and_cause_links(cli, tmp_path):
    crash = ev(10, 200, tracks=("a", "b"))
    key = {"type": "accident", "start_time": 10.0, "track_ids": ["a", "b"]}
    truth = [
        crash,
        ev(20, 200, 60, 0, type="standing_vehicle", tracks=("q",), details={"dont_care": True}),
        ev(30, 200, 50, 0, type="traffic_jam", tracks=(), details={"cause_event": key}),
    ]
    p_key = {"type": "accident", "start_time": 10.5, "track_ids": ["a"]}
    pred = [
        ev(10.5, 200, tracks=("a",)),
        ev(25, 200, 60, 0, type="standing_vehicle", tracks=("q",)),  # queued: ignored
        ev(60, 200, 55, 0, type="traffic_jam", tracks=(), details={"cause_event": p_key}),
    ]
    p, t = tmp_path / "p.jsonl", tmp_path / "t.jsonl"
    write_events(p, pred)
    write_events(t, truth)
    d = run_json(cli, "--pred", p, "--truth", t, "--duration", 3600)
    sv = next(r for r in d["types"] if r["type"] == "standing_vehicle")
    assert (sv["tp"], sv["fp"], sv["fn"], sv["dont_care_pred"], sv["dont_care_truth"]) == (
        0, 0, 0, 1, 1
    )  # fmt: skip
    assert d["ignored"]["dont_care_pred"] == 1 and d["ignored"]["dont_care_truth"] == 1
    assert d["jam"]["cause_linked"] == 1 and d["jam"]["with_cause"] == 1
    res = cli("evaluate", "--pred", p, "--truth", t, "--duration", 3600)
    assert res.exit_code == 0, res.output
    assert "1 predictions on 1 don't-care truths ignored" in " ".join(res.stdout.split())
    assert "jam cause links 1/1" in " ".join(res.stdout.split())
