"""The store on a real SQLite file: migrations are versioned and idempotent, a newer schema is
refused, accepted frames are there after the connection is gone, duplicates are refused."""

from __future__ import annotations

import sqlite3

import orjson
import pytest

from roadwatch.errors import InputError
from roadwatch.service.frames import parse_frame
from roadwatch.service.schema import MIGRATIONS
from roadwatch.service.store import DuplicateFrames, StoreFull, open_store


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


def _frame(t: float, n: int) -> object:
    objs = [{"track_id": f"v{i}", "x": 10.0 * i, "y": 1.75} for i in range(n)]
    return parse_frame({"timestamp": t, "objects": objs})


def test_a_full_store_refuses_the_body_whole_and_keeps_what_it_has(tmp_path):
    store = open_store(None, tmp_path, max_bytes=256 * 1024)
    store.site_state("a")
    accepted, t = [], 0.0
    with pytest.raises(StoreFull, match="full"):
        while t < 10_000:  # 64 frames of 40 objects per body, until the file is at its cap
            body = [_frame(t + 0.1 * k, 40) for k in range(64)]
            store.accept("a", body)
            accepted += [f.timestamp for f in body]
            t += 6.4
    assert accepted  # some bodies went in before the cap
    st = store.site_state("a")
    assert (st.last_accepted_t, st.frames) == (accepted[-1], len(accepted))
    got = [ft for ft, _ in store.frames_after("a", None, 10**6)]
    assert got == accepted  # nothing of the refused body, nothing accepted lost
    store.close()


def test_frame_log_pruned_to_its_byte_budget_before_the_checkpoint(tmp_path):
    store = open_store(None, tmp_path)
    store.site_state("a")
    frames = [_frame(float(t), 3) for t in range(10, 30)]  # two-digit times: equal lengths
    store.accept("a", frames)
    size = len(orjson.dumps(frames[0].body))  # every frame's JSON has the same length
    assert all(len(orjson.dumps(f.body)) == size for f in frames)
    # a budget of 5.5 frames keeps the newest 5 — but never drops at or after t = 27
    assert store.prune_frames_to_bytes("a", int(5.5 * size), before=27.0) == 15
    assert [t for t, _ in store.frames_after("a", None, 100)] == [25.0, 26.0, 27.0, 28.0, 29.0]
    assert store.prune_frames_to_bytes("a", int(5.5 * size), before=27.0) == 0
    assert store.prune_frames_to_bytes("a", size, before=27.0) == 2  # 25, 26 (27: checkpoint)
    assert [t for t, _ in store.frames_after("a", None, 100)] == [27.0, 28.0, 29.0]


def test_history_pruned_but_each_event_keeps_its_current_version(tmp_path):
    from roadwatch.service.book import Change, Incident

    store = open_store(None, tmp_path)
    inc = {
        k: Incident(id=k, site=s, type="breakdown", parts=[]) for k, s in (("e1", "a"), ("e2", "b"))
    }
    old, new = "2026-01-01T00:00:00.000Z", "2026-12-01T00:00:00.000Z"

    def change(k: str, version: int, at: str) -> Change:
        ev = {"id": k, "version": version, "status": "confirmed", "active": True, "updated_at": at}
        return Change(incident=inc[k], version=version, change="updated", event=ev)

    for k, site in (("e1", "a"), ("e2", "b")):
        store.commit_processed(site, 1.0, [change(k, 1, old), change(k, 2, old)], ["webhook"])
        store.commit_processed(site, 2.0, [change(k, 3, new)], ["webhook"])
    for seq, *_rest in store.outbox_due("webhook", ["a", "b"], 1e12, 100):
        store.outbox_delivered(seq, new)
    # site a: versions of before June go, the latest stays even if it were old; b is untouched
    store.prune_history("a", "2026-06-01T00:00:00.000Z", 1e12)
    assert [h["version"] for h in store.history("e1")] == [3]
    assert [h["version"] for h in store.history("e2")] == [1, 2, 3]
    assert store.deliveries("e1") == [] and len(store.deliveries("e2")) == 3
    store.prune_history("a", "2027-01-01T00:00:00.000Z", 0.0)
    assert [h["version"] for h in store.history("e1")] == [3]  # the current version is kept
    assert store.incident("e1")["version"] == 3
