"""``roadwatch report`` on batch output (field run), on predictions + truth and on suite /
evaluate JSON."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from roadwatch.events import Event
from roadwatch.io.events import write_events
from roadwatch.io.lanes import write_lanes
from roadwatch.io.table import write_table
from roadwatch.recording import Recording
from roadwatch.report.field_report import hotspot_figure
from roadwatch.road.lanes import straight_road

LANE_2_Y = 9.125
DAY_S = 86400.0
T0 = 1_700_000_000.0  # 2023-11-14 22:13:20 UTC


def _scene(seconds: int, t0: float) -> Recording:
    """A car standing in lane 2 at x = 500 m and one passing in lane 3, 10 Hz."""
    t = np.arange(seconds * 10 + 1) / 10
    return Recording.from_columns(
        np.concatenate([t0 + t, t0 + t]),
        np.array(["mover"] * t.size + ["stander"] * t.size),
        np.concatenate([10 + 100 / 3.6 * t, np.full(t.size, 500.0)]),
        np.concatenate([np.full(t.size, 12.875), np.full(t.size, LANE_2_Y)]),
    )


@pytest.fixture(scope="module")
def batch_out(tmp_path_factory) -> Path:
    from typer.testing import CliRunner

    from roadwatch.cli.main import app

    d = tmp_path_factory.mktemp("field")
    for k, t0 in enumerate((T0, T0 + 3600.0, T0 + DAY_S)):
        write_table(_scene(20, t0), d / "in" / f"s{k}" / "tracks.csv")
        write_lanes(straight_road(), d / "in" / f"s{k}" / "lanes.geojson")
    res = CliRunner().invoke(app, ["batch", str(d / "in"), "--out", str(d / "out"), "-j", "1"])
    assert res.exit_code == 0, res.output
    return d / "out"


def test_field_run_report(cli, batch_out, tmp_path):
    out = tmp_path / "field.html"
    res = cli("report", batch_out, "--out", out)
    assert res.exit_code == 0, res.output
    text = out.read_text()
    # by hand: 3 recordings of 20 s, 2 vehicles each, one standing vehicle each, no accident
    for row in (
        "<td>recordings</td><td>3</td><td>12,290</td>",
        f"<td>hours</td><td>{60 / 3600:,.2f}</td>",
        "<td>unique vehicles</td><td>6</td><td>831,969</td>",
        "<td>standing in lanes</td><td>3</td><td>3,748</td>",
        "<td>accidents</td><td>0</td><td>1</td>",
    ):
        assert row in text
    assert text.count("src='data:image/png;base64,") == 2  # per day/hour and hot spots
    names = sorted(p.name for p in (tmp_path / "field_files").iterdir())
    assert names == [
        "events-per-day-hour.png",
        "events-per-day-hour.svg",
        "hotspots.png",
        "hotspots.svg",
    ]


def test_hotspots_count_events_per_bin(batch_out):
    from roadwatch.io.events_dataset import read_events_dataset

    _ax_map, ax_hist = hotspot_figure(read_events_dataset(batch_out / "events.parquet")).axes[:2]
    bars = [(p.get_x(), p.get_height()) for p in ax_hist.patches if p.get_height() > 0]
    assert bars == [(500.0, 3.0)]  # all three standing cars at x = 500 m


def test_events_per_day_and_hour(batch_out):
    from roadwatch.io.events_dataset import read_events_dataset
    from roadwatch.report.field_report import counts_figure

    ax_d, ax_h = counts_figure(read_events_dataset(batch_out / "events.parquet")).axes[:2]
    # by hand: T0 is 2023-11-14 22:13 UTC; recordings at T0, T0 + 1 h and T0 + 1 day
    assert [p.get_height() for p in ax_d.patches] == [2, 1]
    assert [t.get_text() for t in ax_d.get_xticklabels()] == ["2023-11-14", "2023-11-15"]
    hours = {round(p.get_x() + p.get_width() / 2): p.get_height() for p in ax_h.patches}
    assert {h: n for h, n in hours.items() if n} == {22: 2, 23: 1}


def test_field_report_bad_folder(cli, tmp_path):
    res = cli("report", tmp_path, "--out", tmp_path / "r.html")
    assert res.exit_code == 2 and "not a batch output folder" in res.output


def test_evaluation_report_from_pred_and_truth(cli, tmp_path):
    truth = [
        Event(type="accident", track_ids=("1",), start_time=10.0, end_time=20.0, x=100.0, y=5.0)
    ]
    pred = [
        Event(
            type="accident",
            track_ids=("1",),
            start_time=10.5,
            end_time=20.0,
            x=101.0,
            y=5.0,
            detected_time=11.0,
        )
    ]
    write_events(tmp_path / "p.jsonl", pred)
    write_events(tmp_path / "t.jsonl", truth)
    out = tmp_path / "e.html"
    res = cli("report", tmp_path / "p.jsonl", "--truth", tmp_path / "t.jsonl", "--out", out)
    assert res.exit_code == 0, res.output
    text = out.read_text()
    # TP 1, P = R = F1 = AP = 1, delay 1.0 s; the paper's rule-based row beside it
    assert "<td>roadwatch </td><td>1</td><td>0</td><td>0</td><td>1.000</td>" in text
    assert "<td>1.00</td>" in text
    assert (
        "<td>paper rule-based</td><td>-</td><td>-</td><td>-</td><td>1.000</td><td>0.500</td>"
        in text
    )
    assert text.count("data:image/png;base64,") == 3


def test_suite_and_evaluate_json_reports(cli, tmp_path):
    from roadwatch.evaluate.metrics import evaluate

    truth = [
        Event(type="accident", track_ids=("1",), start_time=10.0, end_time=20.0, x=100.0, y=5.0)
    ]
    pred = [
        Event(type="accident", track_ids=("9",), start_time=50.0, end_time=60.0, x=900.0, y=5.0)
    ]
    rep = evaluate(pred, truth).to_dict()  # TP 0, FP 1, FN 1
    suite = {
        "commit": "abc",
        "spec": {"name": "quick"},
        "reports": {"default": {"n_scenarios": 1, "overall": rep, "by_noise": {"low": rep}}},
    }
    (tmp_path / "suite.json").write_text(json.dumps(suite))
    (tmp_path / "eval.json").write_text(json.dumps(rep))
    for name, figures in (("suite", 2), ("eval", 1)):
        out = tmp_path / f"{name}.html"
        res = cli("report", tmp_path / f"{name}.json", "--out", out)
        assert res.exit_code == 0, res.output
        text = out.read_text()
        assert "<td>0</td><td>1</td><td>1</td><td>0.000</td><td>0.000</td>" in text
        assert text.count("data:image/png;base64,") == figures
    (tmp_path / "other.json").write_text("{}")
    res = cli("report", tmp_path / "other.json", "--out", tmp_path / "o.html")
    assert res.exit_code == 2 and "not a 'roadwatch suite --json' file" in res.output
