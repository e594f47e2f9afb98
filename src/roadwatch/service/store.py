"""The durable store: SQLite (WAL, the default, under ``--data``) or PostgreSQL (``--store
postgresql://…``), one schema (:mod:`.schema`) and one set of queries for both.

Every method is one transaction. Accepted frames are written before ``202`` is answered; the
versions of a frame's event changes, their outbox rows and the site's last processed frame time
(plus, now and then, the detector checkpoint) are written in one transaction, so after a crash
the service knows exactly which frames it still has to process. Connections are per thread.
"""

from __future__ import annotations

import contextlib
import sqlite3
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import orjson

from roadwatch.errors import InputError
from roadwatch.service.book import Change
from roadwatch.service.frames import Frame
from roadwatch.service.schema import MIGRATIONS, statements

SQLITE_FILE = "roadwatch.sqlite3"
#: Advisory-lock key under which instances sharing a PostgreSQL migrate its schema.
MIGRATION_LOCK = 0x524F4157
#: How long a writer waits for another one's lock (ms).
BUSY_TIMEOUT_MS = 10_000


@dataclass(frozen=True, kw_only=True)
class SiteState:
    """What the store knows of a site: times in s on its data clock."""

    last_accepted_t: float | None
    last_processed_t: float | None
    frames: int
    checkpoint_t: float | None
    checkpoint: bytes | None


class StoreFull(Exception):
    """The store has no room (SQLite's page limit or a full disk, PostgreSQL's disk full): the
    write was rolled back whole."""


def _is_full(err: BaseException) -> bool:
    """A write failed for want of space: SQLITE_FULL, PostgreSQL's SQLSTATE 53100, ENOSPC."""
    import errno

    if isinstance(err, OSError) and err.errno == errno.ENOSPC:
        return True
    if getattr(err, "sqlstate", None) == "53100":
        return True
    return isinstance(err, sqlite3.Error) and "full" in str(err).lower()


class DuplicateFrames(Exception):
    """A frame not after the site's last accepted one (another writer, perhaps another
    instance, got there first); ``last`` the last accepted time (s)."""

    def __init__(self, site: str, last: float | None = None) -> None:
        super().__init__(site)
        self.last = last


class LeaseLost(Exception):
    """A commit of an instance that no longer owns the site (another instance took it over):
    nothing was written."""


def _dumps(obj: Any) -> str:
    return orjson.dumps(obj).decode()


class Store:
    """Queries over a DB-API connection factory; ``dialect`` ``sqlite`` or ``postgresql``."""

    def __init__(self, connect: Callable[[], Any], dialect: str, where: str) -> None:
        self._connect = connect
        self.dialect = dialect
        self.where = where  # for messages: the file or the server (no password)
        self._local = threading.local()
        self._all: list[Any] = []
        self._lock = threading.Lock()
        # SQLite has one writer at a time; its busy handler waits by sleeping (1, 2, 5, ... ms),
        # so the service's threads take turns on this lock instead (handed over at once).
        self._write_lock = threading.Lock() if dialect == "sqlite" else contextlib.nullcontext()

    # ------------------------------------------------------------------ plumbing
    def new_connection(self) -> Any:
        """A connection of its own (not the thread's), e.g. to hold session locks."""
        return self._connect()

    def _conn(self) -> Any:
        conn = getattr(self._local, "conn", None)
        if conn is None:
            conn = self._connect()
            self._local.conn = conn
            with self._lock:
                self._all.append(conn)
        return conn

    def _sql(self, sql: str) -> str:
        return sql if self.dialect == "sqlite" else sql.replace("?", "%s")

    @contextmanager
    def tx(self) -> Iterator[Callable[..., Any]]:
        """A transaction; yields ``run(sql, params=()) -> cursor``."""
        conn = self._conn()
        if self.dialect == "sqlite":
            with self._write_lock:
                conn.execute("BEGIN IMMEDIATE")
                try:
                    yield lambda sql, params=(): conn.execute(sql, params)
                except BaseException:
                    if conn.in_transaction:  # SQLITE_FULL (and others) roll back by themselves
                        conn.execute("ROLLBACK")
                    raise
                conn.execute("COMMIT")
        else:
            with conn.transaction(), conn.cursor() as cur:

                def run(sql: str, params: Sequence[Any] = ()) -> Any:
                    cur.execute(self._sql(sql), params)
                    return cur

                yield run

    def _query(self, sql: str, params: Sequence[Any] = ()) -> list[tuple]:
        """A read: in SQLite's WAL a statement of its own sees one snapshot and takes no write
        lock (readers never wait for the writer)."""
        if self.dialect == "sqlite":
            return self._conn().execute(sql, params).fetchall()
        with self.tx() as run:
            return list(run(sql, params).fetchall())

    def close(self) -> None:
        """Close every connection opened by any thread."""
        with self._lock:
            for conn in self._all:
                with contextlib.suppress(Exception):  # at shutdown: nothing to do with an error
                    conn.close()
            self._all.clear()
        self._local = threading.local()

    def migrate(self) -> int:
        """Apply the missing migrations in order, all in one transaction; returns the schema
        version. Instances starting together on one PostgreSQL take turns (an advisory lock
        for the transaction), so each migration runs once."""
        with self.tx() as run:
            if self.dialect == "postgresql":
                run("SELECT pg_advisory_xact_lock(?, 0)", (MIGRATION_LOCK,))
            run("CREATE TABLE IF NOT EXISTS schema_version (version INTEGER NOT NULL)")
            rows = run("SELECT version FROM schema_version").fetchall()
            if not rows:
                run("INSERT INTO schema_version (version) VALUES (0)")
            current = int(rows[0][0]) if rows else 0
            if current > len(MIGRATIONS):
                raise InputError(
                    f"store schema version {current} is newer than this roadwatch's "
                    f"({len(MIGRATIONS)}); upgrade roadwatch",
                    source=self.where,
                )
            for v in range(current + 1, len(MIGRATIONS) + 1):
                for stmt in statements(v, self.dialect):
                    run(stmt)
                run("UPDATE schema_version SET version = ?", (v,))
        return len(MIGRATIONS)

    # ------------------------------------------------------------------ sites and frames
    def site_state(self, site: str) -> SiteState:
        with self.tx() as run:
            run(
                "INSERT INTO sites (site, frames) VALUES (?, 0) ON CONFLICT (site) DO NOTHING",
                (site,),
            )
            row = run(
                "SELECT last_accepted_t, last_processed_t, frames, checkpoint_t, checkpoint "
                "FROM sites WHERE site = ?",
                (site,),
            ).fetchone()
        blob = None if row[4] is None else bytes(row[4])
        return SiteState(
            last_accepted_t=row[0],
            last_processed_t=row[1],
            frames=int(row[2]),
            checkpoint_t=row[3],
            checkpoint=blob,
        )

    def accept(self, site: str, frames: Sequence[Frame]) -> None:
        """Write accepted frames to the log (raises :class:`DuplicateFrames` for a time it
        holds already)."""
        rows = [(site, f.timestamp, _dumps(f.body)) for f in frames]
        try:
            lock = " FOR UPDATE" if self.dialect == "postgresql" else ""  # SQLite: one writer
            with self.tx() as run:
                last = run(
                    "SELECT last_accepted_t FROM sites WHERE site = ?" + lock, (site,)
                ).fetchone()
                if last is not None and last[0] is not None and rows[0][1] <= last[0]:
                    raise DuplicateFrames(site, float(last[0]))
                for row in rows:
                    run("INSERT INTO frames (site, t, body) VALUES (?, ?, ?)", row)
                run(
                    "UPDATE sites SET last_accepted_t = ?, frames = frames + ? WHERE site = ?",
                    (rows[-1][1], len(rows), site),
                )
        except DuplicateFrames:
            raise
        except Exception as err:
            if _is_full(err):
                raise StoreFull(" ".join(str(err).split())) from None
            if "unique" in str(err).lower() or "primary key" in str(err).lower():
                raise DuplicateFrames(site) from None
            raise

    def site_summaries(self) -> dict[str, tuple[float | None, int, str | None]]:
        """Per site: the last accepted frame time (s), the frames accepted, the owner token."""
        rows = self._query("SELECT site, last_accepted_t, frames, owner FROM sites")
        return {r[0]: (r[1], int(r[2]), r[3]) for r in rows}

    def frames_after(self, site: str, t: float | None, limit: int) -> list[tuple[float, dict]]:
        """Up to ``limit`` logged frames after ``t`` (all when None), in time order."""
        lo = -1e300 if t is None else t
        rows = self._query(
            "SELECT t, body FROM frames WHERE site = ? AND t > ? ORDER BY t LIMIT ?",
            (site, lo, limit),
        )
        return [(float(r[0]), orjson.loads(r[1])) for r in rows]

    def frames_between(self, site: str, start: float, end: float) -> list[dict]:
        rows = self._query(
            "SELECT body FROM frames WHERE site = ? AND t >= ? AND t <= ? ORDER BY t",
            (site, start, end),
        )
        return [orjson.loads(r[0]) for r in rows]

    def conflicts_between(
        self, site: str, start: float, end: float, limit: int
    ) -> list[dict[str, Any]]:
        """Up to ``limit`` of the site's stored conflicts with their minimum TTC (``time``, s,
        data clock) from ``start`` to ``end``, in time order."""
        rows = self._query(
            "SELECT body FROM conflicts WHERE site = ? AND t >= ? AND t <= ? "
            "ORDER BY t, follower, leader LIMIT ?",
            (site, start, end, limit),
        )
        return [orjson.loads(r[0]) for r in rows]

    def prune_frames(self, site: str, before: float) -> None:
        """Drop logged frames before ``before`` (s; never at or after the checkpoint)."""
        with self.tx() as run:
            run("DELETE FROM frames WHERE site = ? AND t < ?", (site, before))

    def prune_frames_to_bytes(self, site: str, max_bytes: int, before: float) -> int:
        """Drop the oldest logged frames before ``before`` (s, the checkpoint) until the site's
        log holds at most ``max_bytes`` of frame JSON; returns the frames dropped."""
        rows = self._query(  # the newest frame whose running total from the newest is over
            "SELECT t FROM (SELECT t, SUM(LENGTH(body)) OVER (ORDER BY t DESC) AS total "
            "FROM frames WHERE site = ?) newest WHERE total > ? ORDER BY t DESC LIMIT 1",
            (site, max_bytes),
        )
        if not rows:
            return 0
        cut = min(float(rows[0][0]), before)
        with self.tx() as run:
            cur = run("DELETE FROM frames WHERE site = ? AND t <= ? AND t < ?", (site, cut, before))
            return int(cur.rowcount or 0)

    def prune_history(self, site: str, before_iso: str, before_unix: float) -> None:
        """Drop the site's event versions last updated before ``before_iso`` (ISO 8601 UTC)
        but each event's latest (its current state stays), and its delivered outbox rows
        written before ``before_unix`` (s)."""
        with self.tx() as run:
            run(
                "DELETE FROM versions WHERE updated_at < ? AND id IN "
                "(SELECT id FROM incidents WHERE site = ?) AND version < "
                "(SELECT i.version FROM incidents i WHERE i.id = versions.id)",
                (before_iso, site),
            )
            run(
                "DELETE FROM outbox WHERE status = 'delivered' AND created_at < ? AND id IN "
                "(SELECT id FROM incidents WHERE site = ?)",
                (before_unix, site),
            )

    # ------------------------------------------------------------------ event changes
    def _write_changes(
        self, run: Callable, changes: Sequence[Change], sinks: Sequence[str]
    ) -> None:
        now = time.time()
        for ch in changes:
            inc = ch.incident
            ev = _dumps(ch.event)
            run(
                "INSERT INTO versions (id, version, change, updated_at, event) VALUES (?, ?, ?, ?, ?)",
                (inc.id, ch.version, ch.change, ch.event["updated_at"], ev),
            )
            run(
                "INSERT INTO incidents (id, site, type, status, version, active, updated_at, "
                "last_t, parts, event) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?) "
                "ON CONFLICT (id) DO UPDATE SET status = excluded.status, "
                "version = excluded.version, active = excluded.active, "
                "updated_at = excluded.updated_at, last_t = excluded.last_t, "
                "parts = excluded.parts, event = excluded.event",
                (
                    inc.id,
                    inc.site,
                    inc.type,
                    ch.event["status"],
                    ch.version,
                    int(ch.event["active"]),
                    ch.event["updated_at"],
                    inc.last_t,
                    _dumps(inc.parts_json()),
                    ev,
                ),
            )
            for sink in sinks if ch.sinks is None else ch.sinks:
                run(
                    "INSERT INTO outbox (id, version, sink, next_at, created_at) "
                    "VALUES (?, ?, ?, ?, ?)",
                    (inc.id, ch.version, sink, now, now),
                )

    def heartbeat(self, token: str, now: float, stale_s: float) -> int:
        """Record that instance ``token`` is alive at ``now`` (Unix s), forget instances not
        seen for ``stale_s``; returns how many are alive."""
        with self.tx() as run:
            run(
                "INSERT INTO instances (token, seen_at) VALUES (?, ?) "
                "ON CONFLICT (token) DO UPDATE SET seen_at = excluded.seen_at",
                (token, now),
            )
            run("DELETE FROM instances WHERE seen_at < ?", (now - stale_s,))
            row = run("SELECT COUNT(*) FROM instances").fetchone()
        return int(row[0])

    def leave(self, token: str) -> None:
        """Instance ``token`` stops: the others need not wait for its heartbeat to go stale."""
        with self.tx() as run:
            run("DELETE FROM instances WHERE token = ?", (token,))

    def claim_site(self, site: str, owner: str) -> None:
        """Record ``owner`` (an instance token) as the instance processing ``site``: from now
        on only its commits go through (:class:`LeaseLost` for the others')."""
        with self.tx() as run:
            run(
                "INSERT INTO sites (site, frames) VALUES (?, 0) ON CONFLICT (site) DO NOTHING",
                (site,),
            )
            run("UPDATE sites SET owner = ? WHERE site = ?", (owner, site))

    def _fence(self, run: Callable, site: str, owner: str | None) -> None:
        """Raise :class:`LeaseLost` unless ``owner`` (if given) owns ``site``; the site's row
        stays locked to the end of the transaction (PostgreSQL), so no takeover slips between
        the check and the write."""
        if owner is None:
            return
        lock = " FOR UPDATE" if self.dialect == "postgresql" else ""
        row = run("SELECT owner FROM sites WHERE site = ?" + lock, (site,)).fetchone()
        if row is None or row[0] != owner:
            raise LeaseLost(f"site {site} is processed by {row[0] if row else 'nobody'} now")

    def commit_processed(
        self,
        site: str,
        t: float,
        changes: Sequence[Change],
        sinks: Sequence[str],
        checkpoint: bytes | None = None,
        owner: str | None = None,
        conflicts: Sequence[dict[str, Any]] = (),
    ) -> None:
        """The frames up to ``t`` (s) are processed: their changes, outbox rows, conflicts
        (:class:`~roadwatch.rules.ssm.Conflict` as dicts; one already stored, replayed, is kept
        as it is), and the detector checkpoint taken after the frame at ``t`` (if given), in
        one transaction. With ``owner`` only while that instance owns the site (else
        :class:`LeaseLost`)."""
        with self.tx() as run:
            self._fence(run, site, owner)
            self._write_changes(run, changes, sinks)
            for c in conflicts:
                run(
                    "INSERT INTO conflicts (site, follower, leader, start_t, t, type, severity, "
                    "body) VALUES (?, ?, ?, ?, ?, ?, ?, ?) "
                    "ON CONFLICT (site, follower, leader, start_t) DO NOTHING",
                    (site, c["follower"], c["leader"], c["start_s"], c["time"], c["type"],
                     c["severity"], _dumps(c)),
                )  # fmt: skip
            if checkpoint is None:
                run("UPDATE sites SET last_processed_t = ? WHERE site = ?", (t, site))
            else:
                run(
                    "UPDATE sites SET last_processed_t = ?, checkpoint_t = ?, checkpoint = ? "
                    "WHERE site = ?",
                    (t, t, checkpoint, site),
                )

    def commit_changes(
        self,
        changes: Sequence[Change],
        sinks: Sequence[str],
        site: str | None = None,
        owner: str | None = None,
    ) -> None:
        """Changes that no frame made (operator actions); fenced as :meth:`commit_processed`."""
        with self.tx() as run:
            if site is not None:
                self._fence(run, site, owner)
            self._write_changes(run, changes, sinks)

    # ------------------------------------------------------------------ alert rules
    def save_alert_rules(self, site: str, rules: dict[str, Any], at: str, note: str | None) -> int:
        """A new version of the site's alert rules (``at`` ISO 8601); returns its number."""
        with self.tx() as run:
            run(
                "INSERT INTO alert_rules (site, rules, updated_at, note) VALUES (?, ?, ?, ?)",
                (site, _dumps(rules), at, note),
            )
            row = run("SELECT COUNT(*) FROM alert_rules WHERE site = ?", (site,)).fetchone()
        return int(row[0])

    def alert_rules_history(self, site: str) -> list[dict[str, Any]]:
        """Every version of the site's alert rules, oldest first."""
        rows = self._query(
            "SELECT rules, updated_at, note FROM alert_rules WHERE site = ? ORDER BY seq", (site,)
        )
        return [
            {"version": k + 1, "rules": orjson.loads(r[0]), "updated_at": r[1], "note": r[2]}
            for k, r in enumerate(rows)
        ]

    def latest_alert_rules(self, site: str) -> dict[str, Any] | None:
        """The site's latest alert rules set through the API (None: none yet)."""
        hist = self.alert_rules_history(site)
        return hist[-1] if hist else None

    # ------------------------------------------------------------------ reading events
    _INC = "SELECT id, site, type, version, active, last_t, parts, event FROM incidents"

    @staticmethod
    def _incident_row(r: tuple) -> dict[str, Any]:
        return {
            "id": r[0],
            "site": r[1],
            "type": r[2],
            "version": r[3],
            "active": r[4],
            "last_t": r[5],
            "parts": orjson.loads(r[6]),
            "event": orjson.loads(r[7]),
        }

    def incidents_of(self, site: str, since_t: float) -> list[dict[str, Any]]:
        """The site's active incidents and those changed at or after ``since_t`` (data clock)."""
        rows = self._query(
            self._INC + " WHERE site = ? AND (active = 1 OR last_t >= ?)", (site, since_t)
        )
        return [self._incident_row(r) for r in rows]

    def incident(self, id: str) -> dict[str, Any] | None:
        rows = self._query(self._INC + " WHERE id = ?", (id,))
        return self._incident_row(rows[0]) if rows else None

    def events(
        self,
        *,
        site: str | None = None,
        type: str | None = None,
        status: str | None = None,
        since: str | None = None,
        active: bool | None = None,
        limit: int = 10_000,
    ) -> list[dict[str, Any]]:
        """Current versions, oldest change first; ``since`` an ISO 8601 UTC time (updated at or
        after it)."""
        where: list[str] = []
        params: list[str | int] = []
        for col, val in (("site", site), ("type", type), ("status", status)):
            if val is not None:
                where.append(f"{col} = ?")
                params.append(val)
        if since is not None:
            where.append("updated_at >= ?")
            params.append(since)
        if active is not None:
            where.append("active = ?")
            params.append(int(active))
        sql = "SELECT event FROM incidents" + (" WHERE " + " AND ".join(where) if where else "")
        rows = self._query(sql + " ORDER BY updated_at, id LIMIT ?", (*params, limit))
        return [orjson.loads(r[0]) for r in rows]

    def history(self, id: str) -> list[dict[str, Any]]:
        rows = self._query(
            "SELECT change, event FROM versions WHERE id = ? ORDER BY version", (id,)
        )
        return [{**orjson.loads(ev), "change": ch} for ch, ev in rows]

    def deliveries(self, id: str) -> list[dict[str, Any]]:
        rows = self._query(
            "SELECT sink, version, status, attempts, delivered_at, last_error FROM outbox "
            "WHERE id = ? ORDER BY version, sink",
            (id,),
        )
        keys = ("sink", "version", "status", "attempts", "delivered_at", "last_error")
        return [dict(zip(keys, r, strict=True)) for r in rows]

    def versions_after(self, seq: int, limit: int) -> list[tuple[int, str, int, str]]:
        """``(seq, id, version, event JSON)`` of the versions after ``seq``, in order."""
        return self._query(
            "SELECT seq, id, version, event FROM versions WHERE seq > ? ORDER BY seq LIMIT ?",
            (seq, limit),
        )

    def seq_of(self, id: str, version: int) -> int | None:
        rows = self._query("SELECT seq FROM versions WHERE id = ? AND version = ?", (id, version))
        return int(rows[0][0]) if rows else None

    def last_seq(self) -> int:
        rows = self._query("SELECT MAX(seq) FROM versions")
        return int(rows[0][0] or 0)

    # ------------------------------------------------------------------ outbox
    def outbox_due(
        self, sink: str, sites: Sequence[str], now: float, limit: int
    ) -> list[tuple[int, str, int, str, int]]:
        """Pending rows of ``sink`` for events of ``sites`` due at ``now`` (Unix s): ``(seq, id,
        version, event JSON, attempts)`` in order. A row waiting out its back-off holds back
        the later versions of its event (per-event order, contract section 5), not the other
        events. (Instances sharing a store each deliver the events of their own sites.)"""
        marks = ", ".join("?" for _ in sites)
        return self._query(
            "SELECT o.seq, o.id, o.version, v.event, o.attempts FROM outbox o "
            "JOIN versions v ON v.id = o.id AND v.version = o.version "
            "JOIN incidents i ON i.id = o.id "
            f"WHERE o.sink = ? AND o.status <> 'delivered' AND o.next_at <= ? AND i.site IN ({marks}) "
            "AND NOT EXISTS (SELECT 1 FROM outbox p WHERE p.sink = o.sink AND p.id = o.id "
            "AND p.seq < o.seq AND p.status <> 'delivered' AND p.next_at > ?) "
            "ORDER BY o.seq LIMIT ?",
            (sink, now, *sites, now, limit),
        )

    def outbox_next_retry(self, sink: str) -> float | None:
        """The earliest back-off end (Unix s) of ``sink``'s failed rows; None when none."""
        rows = self._query(
            "SELECT MIN(next_at) FROM outbox WHERE sink = ? AND status = 'failed'", (sink,)
        )
        return None if rows[0][0] is None else float(rows[0][0])

    def outbox_delivered(self, seq: int, at: str) -> float:
        """Mark delivered; returns the row's age (s since it was written)."""
        with self.tx() as run:
            run(
                "UPDATE outbox SET status = 'delivered', attempts = attempts + 1, "
                "delivered_at = ?, last_error = NULL WHERE seq = ?",
                (at, seq),
            )
            row = run("SELECT created_at FROM outbox WHERE seq = ?", (seq,)).fetchone()
        return time.time() - float(row[0])

    def outbox_failed(self, seq: int, error: str, next_at: float) -> None:
        """The last attempt failed (``status`` failed); retried at ``next_at`` (Unix s)."""
        with self.tx() as run:
            run(
                "UPDATE outbox SET status = 'failed', attempts = attempts + 1, last_error = ?, "
                "next_at = ? WHERE seq = ?",
                (error[:500], next_at, seq),
            )

    def outbox_backlog(self) -> dict[str, int]:
        rows = self._query(
            "SELECT sink, COUNT(*) FROM outbox WHERE status <> 'delivered' GROUP BY sink"
        )
        return {r[0]: int(r[1]) for r in rows}


def _sqlite(path: Path, max_bytes: int = 0) -> Callable[[], sqlite3.Connection]:
    def connect() -> sqlite3.Connection:
        conn = sqlite3.connect(path, isolation_level=None, check_same_thread=False, timeout=10)
        conn.execute("PRAGMA journal_mode=WAL")
        conn.execute("PRAGMA synchronous=NORMAL")
        conn.execute(f"PRAGMA busy_timeout={BUSY_TIMEOUT_MS}")
        if max_bytes > 0:
            page = int(conn.execute("PRAGMA page_size").fetchone()[0])
            conn.execute(f"PRAGMA max_page_count={max(1, max_bytes // page)}")
        return conn

    return connect


def open_store(url: str | None, data_dir: Path, *, max_bytes: int = 0) -> Store:
    """The store at ``url`` (``postgresql://…``, ``sqlite:///PATH``) or, when None, SQLite in
    ``data_dir``; migrated to the current schema. ``max_bytes`` (SQLite; 0: no limit) caps the
    database file (``PRAGMA max_page_count``): a write beyond it fails as a full disk would."""
    if url is None or url.startswith("sqlite:"):
        path = data_dir / SQLITE_FILE if url is None else Path(url.removeprefix("sqlite://"))
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise InputError(f"cannot create the data folder ({err})", source=path.parent) from None
        store = Store(_sqlite(path, max_bytes), "sqlite", str(path))
    elif url.startswith(("postgresql://", "postgres://")):
        import psycopg

        def connect() -> Any:
            return psycopg.connect(url, autocommit=True)

        where = url.split("@")[-1] if "@" in url else url
        store = Store(connect, "postgresql", where)
    else:
        raise InputError("expected postgresql://… or sqlite:///PATH", field="--store")
    try:
        store.migrate()
    except InputError:
        raise
    except Exception as err:
        raise InputError(f"cannot open the store ({err})", source=store.where) from None
    return store
