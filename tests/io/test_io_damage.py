"""Every reader against damaged files (property-based, bounded): a Parquet and a CSV table, a
one-file OpenLABEL, a ROS1 bag, a ROS 2 sqlite3 bag and an MCAP file, each truncated at an
arbitrary point or with bytes flipped. A reader either gives a recording or one-line
:class:`InputError` naming the file, never another exception and never a hang; an MCAP file cut
short gives exactly the messages of the chunks complete before the cut."""

from __future__ import annotations

import itertools
import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from roadwatch.errors import InputError
from roadwatch.io.bags import read_bag_full, write_bag
from roadwatch.io.inputs import open_recording
from roadwatch.io.openlabel.write import write_openlabel
from roadwatch.io.table import write_table
from roadwatch.recording import Recording

#: Examples per format and damage: bounded so the module takes seconds.
EXAMPLES = 60
SETTINGS = settings(
    max_examples=EXAMPLES,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


def _recording(n_frames: int = 120) -> Recording:
    t = np.repeat(np.arange(n_frames) / 10.0, 3)
    ids = np.tile(np.array(["a", "b", "c"]), n_frames)
    x = t * 25.0 + np.tile([0.0, 30.0, 60.0], n_frames)
    y = np.tile([1.75, 5.5, 9.25], n_frames)
    return Recording.from_columns(t, ids, x, y)


@pytest.fixture(scope="module")
def originals(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("whole")
    rec = _recording()
    return {
        "parquet": write_table(rec, d / "r.parquet"),
        "csv": write_table(rec, d / "r.csv"),
        "openlabel": write_openlabel(rec, d / "r.json"),
        "ros1": write_bag(rec, d / "r.bag"),
        "ros2-sqlite3": write_bag(rec, d / "r2", format="ros2-sqlite3"),
        "mcap": write_bag(rec, d / "r.mcap", format="mcap"),
    }


def _target(path: Path) -> Path:
    """The file of a format that holds the data (a ROS 2 bag's database, a folder's first
    OpenLABEL file)."""
    if not path.is_dir():
        return path
    return sorted([*path.glob("*.db3"), *path.glob("*.json")])[0]


def _read(path: Path) -> Recording | None:
    """The recording, or None for a one-line InputError naming the file; anything else fails."""
    try:
        return open_recording(path).recording
    except InputError as err:
        text = str(err)
        assert "\n" not in text and str(path) in text, text
        return None


_COPIES = itertools.count()


def _damaged_copy(src: Path, folder: Path) -> Path:
    """A fresh copy of ``src`` to damage (one per example)."""
    dst = folder / f"copy{next(_COPIES)}{src.suffix}"
    if src.is_dir():
        shutil.copytree(src, dst)
    else:
        shutil.copyfile(src, dst)
    return dst


@pytest.mark.parametrize("fmt", ["parquet", "csv", "openlabel", "ros1", "ros2-sqlite3", "mcap"])
@SETTINGS
@given(share=st.floats(0.0, 1.0), data=st.data())
def test_truncated_file_is_read_or_refused_in_one_line(tmp_path, originals, fmt, share, data):
    src = originals[fmt]
    dst = _damaged_copy(src, tmp_path)
    body = _target(dst).read_bytes()
    _target(dst).write_bytes(body[: int(len(body) * share)])
    rec = _read(dst)
    if rec is not None and fmt in ("parquet", "openlabel", "ros2-sqlite3"):
        # formats without a damaged-prefix reading: what they give is the whole recording
        assert rec.n_rows == _recording().n_rows or share == 1.0


@pytest.mark.parametrize("fmt", ["parquet", "csv", "openlabel", "ros1", "ros2-sqlite3", "mcap"])
@SETTINGS
@given(data=st.data())
def test_flipped_bytes_are_read_or_refused_in_one_line(tmp_path, originals, fmt, data):
    src = originals[fmt]
    dst = _damaged_copy(src, tmp_path)
    body = bytearray(_target(dst).read_bytes())
    for at in data.draw(st.lists(st.integers(0, len(body) - 1), min_size=1, max_size=8)):
        body[at] ^= data.draw(st.integers(1, 255))
    _target(dst).write_bytes(bytes(body))
    _read(dst)


@SETTINGS
@given(cut=st.integers(0, 10**9))
def test_mcap_cut_anywhere_is_the_undamaged_prefix(tmp_path, originals, cut):
    """At any cut the salvage is the messages written before the cut's chunk, never others."""
    whole = read_bag_full(originals["mcap"])
    body = originals["mcap"].read_bytes()
    at = cut % (len(body) + 1)
    dst = tmp_path / f"m{next(_COPIES)}.mcap"
    dst.write_bytes(body[:at])
    try:
        got = read_bag_full(dst)
    except InputError:
        return  # nothing complete before the cut (here: the one chunk is cut)
    rec, ref = got.recording, whole.recording
    keep = ref.timestamp <= rec.timestamp.max()  # rows are by track, then time
    assert int(keep.sum()) == rec.n_rows
    np.testing.assert_array_equal(rec.timestamp, ref.timestamp[keep])
    np.testing.assert_array_equal(rec.x, ref.x[keep])
