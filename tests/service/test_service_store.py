"""The store on a real SQLite file: migrations are versioned and idempotent, a newer schema is
refused, accepted frames are there after the connection is gone, duplicates are refused."""

from __future__ import annotations

import sqlite3

import pytest

from roadwatch.errors import InputError
from roadwatch.service.frames import parse_frame
from roadwatch.service.schema import MIGRATIONS
from roadwatch.service.store import DuplicateFrames, open_store


def test_migrations_idempotent_and_newer_refused(tmp_path):
    store = open_store(None, tmp_path)
    assert store.migrate() == len(MIGRATIONS)
    store.close()
    store = open_store(None, tmp_path)  # again: nothing to apply
    store.close()
    db = tmp_path / "roadwatch.sqlite3"
    with sqlite3.connect(db) as conn:
        assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        conn.execute("UPDATE schema_version SET version = 99")
    with pytest.raises(InputError, match="newer"):
        open_store(None, tmp_path)


def test_frames_durable_and_unique(tmp_path):
    store = open_store(None, tmp_path)
    frames = [parse_frame({"timestamp": t, "objects": []}) for t in (1.0, 2.0)]
    store.site_state("a")
    store.accept("a", frames)
    with pytest.raises(DuplicateFrames):
        store.accept("a", [parse_frame({"timestamp": 2.0, "objects": []})])
    store.close()
    again = open_store(f"sqlite://{tmp_path / 'roadwatch.sqlite3'}", tmp_path)
    st = again.site_state("a")
    assert (st.last_accepted_t, st.frames, st.last_processed_t) == (2.0, 2, None)
    assert [t for t, _ in again.frames_after("a", 1.0, 10)] == [2.0]


def test_unusable_store_is_input_error(tmp_path):
    (tmp_path / "roadwatch.sqlite3").write_bytes(b"this is not a database" * 100)
    with pytest.raises(InputError, match="cannot open the store"):
        open_store(None, tmp_path)
