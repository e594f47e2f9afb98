"""Frame validation: the column-wise path and the per-object path agree."""

from __future__ import annotations

import math

import numpy as np
import pytest

from roadwatch.errors import InputError
from roadwatch.service import frames as F


def per_object(doc, monkeypatch):
    """The per-object check alone (what the column-wise path must agree with)."""
    with monkeypatch.context() as m:
        m.setattr(F, "_fast_frame", lambda d, max_id=None: None)
        return F.parse_frame(doc)


NORMAL = [
    {"timestamp": 1.0, "objects": []},
    {"timestamp": 2, "objects": [{"track_id": "a", "x": 1, "y": 2.5}]},
    {
        "timestamp": 3.0,
        "objects": [
            {"track_id": "a", "x": 1.0, "y": 2.0, "class": "TRUCK", "length": 12.0},
            {"track_id": "b", "x": 5.0, "y": 2.0, "width": 2.1, "score": 0.5, "vx": -3.0},
            {"track_id": "c", "x": 9.0, "y": 2.0, "class": "PEDESTRIAN", "height": 1.7, "z": 0},
        ],
    },
]


@pytest.mark.parametrize("doc", NORMAL)
def test_normal_frames_take_the_column_path_with_the_same_columns(doc, monkeypatch):
    fast = F._fast_frame(doc)
    assert fast is not None
    slow = per_object(doc, monkeypatch)
    assert fast.timestamp == slow.timestamp
    assert set(fast.cols) == set(slow.cols)
    assert fast.cols["track_id"] == slow.cols["track_id"]
    for key in set(fast.cols) - {"track_id"}:
        a, b = fast.cols[key], slow.cols[key]
        assert a.dtype == b.dtype and np.array_equal(a, b, equal_nan=True), key


def test_sizes_default_per_class_and_missing_optionals_are_nan():
    cols = F._fast_frame(NORMAL[2]).cols
    # TRUCK given 12 m; CAR default width 1.8 m except b's 2.1 m; PEDESTRIAN defaults
    assert cols["length"][0] == 12.0 and cols["width"][1] == 2.1
    assert cols["width"][0] == F.DEFAULT_SIZE_TABLE[F.CLASS_CODE["TRUCK"], 1]
    assert math.isnan(cols["score"][0]) and cols["score"][1] == 0.5
    assert "height" not in cols and "z" not in cols


@pytest.mark.parametrize(
    ("obj", "field"),
    [
        ({"track_id": "a", "x": math.nan, "y": 1.0}, "x"),
        ({"track_id": "a", "x": 1.0, "y": math.inf}, "y"),
        ({"track_id": "a", "x": 1.0}, "y"),
        ({"track_id": "a", "x": True, "y": 1.0}, "x"),
        ({"track_id": "a", "x": 1.0, "y": 1.0, "length": -1.0}, "length"),
        ({"track_id": "a", "x": 1.0, "y": 1.0, "score": 1.5}, "score"),
        ({"track_id": "a", "x": 1.0, "y": 1.0, "yaw": math.nan}, "yaw"),
        ({"track_id": "", "x": 1.0, "y": 1.0}, "track_id"),
        ({"track_id": "a", "x": 1.0, "y": 1.0, "class": "SPACESHIP"}, "class"),
    ],
)
def test_bad_objects_are_refused_naming_the_field(obj, field):
    doc = {"timestamp": 1.0, "objects": [{"track_id": "z", "x": 0.0, "y": 0.0}, obj]}
    assert F._fast_frame(doc) is None
    with pytest.raises(InputError, match=rf"objects\[1\]\.{field}"):
        F.parse_frame(doc)


def test_other_spellings_are_normalised_by_the_per_object_path():
    doc = {"timestamp": 1.0, "objects": [{"track_id": 7, "x": 0, "y": 0, "class": "car"}]}
    assert F._fast_frame(doc) is None
    fr = F.parse_frame(doc)
    assert fr.body["objects"] == [{"track_id": "7", "x": 0.0, "y": 0.0, "class": "CAR"}]
    assert fr.cols["track_id"] == ["7"] and fr.cols["cls"].tolist() == [F.CLASS_CODE["CAR"]]
