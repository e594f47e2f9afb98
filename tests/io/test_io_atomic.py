from __future__ import annotations

import os
import stat

import pytest

from roadwatch.io.atomic import atomic_dir, atomic_path


def test_replaces_and_respects_umask(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("old")
    old = os.umask(0o022)
    try:
        with atomic_path(target) as tmp:
            tmp.write_text("new")
            assert target.read_text() == "old"
    finally:
        os.umask(old)
    assert target.read_text() == "new"
    assert stat.S_IMODE(target.stat().st_mode) == 0o644
    assert [p.name for p in tmp_path.iterdir()] == ["out.txt"]


def test_error_keeps_old_file_and_leaves_no_temp(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("crash")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["out.txt"]


def test_dir_swaps_in_and_keeps_old_on_error(tmp_path):
    target = tmp_path / "frames"
    with atomic_dir(target) as tmp:
        (tmp / "a.json").write_text("1")
    assert [p.name for p in target.iterdir()] == ["a.json"]
    with pytest.raises(RuntimeError), atomic_dir(target) as tmp:
        (tmp / "b.json").write_text("2")
        raise RuntimeError("crash")
    assert [p.name for p in target.iterdir()] == ["a.json"]
    with atomic_dir(target) as tmp:
        (tmp / "c.json").write_text("3")
    assert [p.name for p in target.iterdir()] == ["c.json"]
    assert [p.name for p in tmp_path.iterdir()] == ["frames"]
