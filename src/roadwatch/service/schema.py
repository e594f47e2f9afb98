"""The store's schema: one list of versioned migrations for SQLite and PostgreSQL.

Each migration is a list of statements with the placeholders ``{real}`` (a float column),
``{blob}`` (bytes) and ``{serial}`` (an auto-increment primary key), filled per dialect. The
table ``schema_version`` holds the version applied; :func:`roadwatch.service.store.open_store`
applies the missing ones in order, each in its own transaction.

Tables: ``sites`` (per site the last accepted and processed frame time, the frame count and the
detector checkpoint, and the token of the instance processing it: :mod:`.leases`), ``frames`` (the durable frame log), ``incidents`` (the current version of
each event and its detector parts), ``versions`` (every version of every event: the history,
and the log that Server-Sent Events resume from), ``outbox`` (one row per version and sink,
written in the transaction of the version), ``alert_rules`` (the operator's rules per site,
every change: :mod:`.alert_rules`), ``instances`` (heartbeats of the instances sharing a
store), ``conflicts`` (the live detector's conflicts per site, surrogate safety measures).
"""

from __future__ import annotations

DIALECTS: dict[str, dict[str, str]] = {
    "sqlite": {"real": "REAL", "blob": "BLOB", "serial": "INTEGER PRIMARY KEY AUTOINCREMENT"},
    "postgresql": {"real": "DOUBLE PRECISION", "blob": "BYTEA", "serial": "BIGSERIAL PRIMARY KEY"},
}

MIGRATIONS: list[list[str]] = [
    [  # 1: the first schema
        """CREATE TABLE sites (
            site TEXT PRIMARY KEY,
            last_accepted_t {real},
            last_processed_t {real},
            frames BIGINT NOT NULL DEFAULT 0,
            checkpoint_t {real},
            checkpoint {blob}
        )""",
        """CREATE TABLE frames (
            site TEXT NOT NULL,
            t {real} NOT NULL,
            body TEXT NOT NULL,
            PRIMARY KEY (site, t)
        )""",
        """CREATE TABLE incidents (
            id TEXT PRIMARY KEY,
            site TEXT NOT NULL,
            type TEXT NOT NULL,
            status TEXT NOT NULL,
            version INTEGER NOT NULL,
            active INTEGER NOT NULL,
            updated_at TEXT NOT NULL,
            last_t {real} NOT NULL,
            parts TEXT NOT NULL,
            event TEXT NOT NULL
        )""",
        "CREATE INDEX incidents_site ON incidents (site, active)",
        """CREATE TABLE versions (
            seq {serial},
            id TEXT NOT NULL,
            version INTEGER NOT NULL,
            change TEXT NOT NULL,
            updated_at TEXT NOT NULL,
            event TEXT NOT NULL,
            UNIQUE (id, version)
        )""",
        """CREATE TABLE outbox (
            seq {serial},
            id TEXT NOT NULL,
            version INTEGER NOT NULL,
            sink TEXT NOT NULL,
            status TEXT NOT NULL DEFAULT 'pending',
            attempts INTEGER NOT NULL DEFAULT 0,
            next_at {real} NOT NULL,
            created_at {real} NOT NULL,
            delivered_at TEXT,
            last_error TEXT,
            UNIQUE (id, version, sink)
        )""",
        "CREATE INDEX outbox_pending ON outbox (sink, status, seq)",
    ],
    [  # 2: per-event order of deliveries (a row in back-off holds back its event's later rows)
        "CREATE INDEX outbox_event ON outbox (sink, id, seq)",
    ],
    [  # 3: several instances over one PostgreSQL: the token of the instance processing a site
        "ALTER TABLE sites ADD COLUMN owner TEXT",
    ],
    [  # 4: the operator's alert rules per site, every change kept (the latest applies)
        """CREATE TABLE alert_rules (
            seq {serial},
            site TEXT NOT NULL,
            rules TEXT NOT NULL,
            updated_at TEXT NOT NULL,
            note TEXT
        )""",
        "CREATE INDEX alert_rules_site ON alert_rules (site, seq)",
    ],
    [  # 5: the instances sharing a PostgreSQL store, by heartbeat (each takes its share of sites)
        """CREATE TABLE instances (
            token TEXT PRIMARY KEY,
            seen_at {real} NOT NULL
        )""",
    ],
    [  # 6: the conflicts the live detector found (one per pair and encounter; replays add none)
        """CREATE TABLE conflicts (
            site TEXT NOT NULL,
            follower TEXT NOT NULL,
            leader TEXT NOT NULL,
            start_t {real} NOT NULL,
            t {real} NOT NULL,
            type TEXT NOT NULL,
            severity TEXT NOT NULL,
            body TEXT NOT NULL,
            PRIMARY KEY (site, follower, leader, start_t)
        )""",
        "CREATE INDEX conflicts_time ON conflicts (site, t)",
    ],
]


def statements(version: int, dialect: str) -> list[str]:
    """The statements of migration ``version`` (1-based) for ``dialect``."""
    return [s.format(**DIALECTS[dialect]) for s in MIGRATIONS[version - 1]]
