from __future__ import annotations

import numpy as np
import pytest

from roadwatch.classes import DEFAULT_SIZE
from roadwatch.errors import InputError
from roadwatch.recording import Recording


def make(ts, tid, x=None, y=None, **kw) -> Recording:
    n = len(ts)
    x = np.arange(n, dtype=float) if x is None else x
    y = np.zeros(n) if y is None else y
    return Recording.from_columns(np.asarray(ts, float), np.asarray(tid), x, y, **kw)


def test_rows_sorted_by_track_then_time_and_views():
    rec = make([0.2, 0.0, 0.1, 0.0, 0.2], ["b", "b", "a", "a", "a"])
    assert list(rec.track_names) == ["a", "b"]
    assert list(rec.track_id) == ["a", "a", "a", "b", "b"]
    assert rec.timestamp.tolist() == [0.0, 0.1, 0.2, 0.0, 0.2]
    # x followed the rows: input x = row index
    assert rec.x.tolist() == [3.0, 2.0, 4.0, 1.0, 0.0]
    assert rec.track_offsets.tolist() == [0, 3, 5]
    assert rec.track_slice(1) == slice(3, 5)
    # frames from distinct timestamps 0.0, 0.1, 0.2
    assert rec.frame.tolist() == [0, 1, 2, 0, 2]
    assert rec.frame_ids.tolist() == [0, 1, 2]
    assert rec.frame_times.tolist() == [0.0, 0.1, 0.2]
    frames = [(f, t, rec.track_id[rows].tolist()) for f, t, rows in rec.iter_frames()]
    assert frames == [(0, 0.0, ["a", "b"]), (1, 0.1, ["a"]), (2, 0.2, ["a", "b"])]


def test_frame_rate_is_measured_with_dropped_frames_and_jitter():
    # 10 Hz with frame 0.3 missing: intervals 0.1, 0.1, 0.2, 0.1
    rec = make([0.0, 0.1, 0.2, 0.4, 0.5], ["a"] * 5)
    rate = rec.frame_rate()
    assert rate.rate_hz == pytest.approx(10.0)
    assert rate.dropped == 1
    dt = np.array([0.1, 0.1, 0.2, 0.1])
    assert rate.jitter_s == pytest.approx(dt.std())
    assert rate.max_dt_s == pytest.approx(0.2)


def test_class_defaults_fill_missing_sizes_only():
    rec = make(
        [0.0, 0.0, 0.0],
        ["a", "b", "c"],
        classes=np.array(["truck", "emergency vehicle", "Car"]),
        length=np.array([np.nan, 7.0, np.nan]),
    )
    assert rec.class_name.tolist() == ["TRUCK", "EMERGENCY_VEHICLE", "CAR"]
    assert rec.length.tolist() == [DEFAULT_SIZE["TRUCK"][0], 7.0, DEFAULT_SIZE["CAR"][0]]
    assert rec.width.tolist() == [
        DEFAULT_SIZE["TRUCK"][1],
        DEFAULT_SIZE["EMERGENCY_VEHICLE"][1],
        DEFAULT_SIZE["CAR"][1],
    ]


def test_take_keeps_columns_and_recodes_tracks():
    rec = make([0.0, 0.1, 0.0], ["a", "a", "b"], extras={"lane": np.array([1, 2, 3])})
    sub = rec.take(np.array([2]))
    assert sub.track_names.tolist() == ["b"]
    assert sub.track.tolist() == [0]
    assert sub.extras["lane"].tolist() == [3]


@pytest.mark.parametrize(
    ("kwargs", "field", "row", "text"),
    [
        ({"x": np.array([0.0, np.nan])}, "x", 2, "missing value"),
        ({"y": np.array([0.0, np.inf])}, "y", 2, "infinite"),
        ({"ts": [0.0, np.nan]}, "timestamp", 2, "missing value"),
        ({"tid": ["a", "a"], "ts": [1.0, 1.0]}, "timestamp", 2, "duplicate"),
        ({"classes": np.array(["CAR", "SPACESHIP"])}, "class", 2, "unknown class"),
        ({"length": np.array([4.0, -1.0])}, "length", 2, "positive"),
        ({"tid": ["a", ""]}, "track_id", 2, "empty track id"),
        ({"x": np.array(["1.0", "abc"], dtype=object)}, "x", 2, "not a number"),
    ],
)
def test_bad_columns_name_field_and_row(kwargs, field, row, text):
    ts = kwargs.pop("ts", [0.0, 1.0])
    tid = kwargs.pop("tid", ["a", "b"])
    with pytest.raises(InputError) as info:
        make(ts, tid, source="f.csv", **kwargs)
    err = info.value
    assert (err.field, err.row) == (field, row)
    assert text in str(err)
    assert str(err).startswith("f.csv: ")
    assert "\n" not in str(err)


def test_empty_is_an_error():
    with pytest.raises(InputError, match="empty"):
        make([], [])
