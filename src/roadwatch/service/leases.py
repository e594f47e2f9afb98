"""Which instance processes which site, when several ``roadwatch serve`` share one PostgreSQL.

Every instance accepts frames for every site (they go to the shared frame log); each site's
detector runs in exactly one instance at a time, its *owner*, and each sink's outbox is
delivered by one instance at a time. Ownership is a PostgreSQL session advisory lock per site
(and per sink), held on one dedicated connection of the instance: when the instance dies, the
server closes its connection and the locks are free at once; the other instances try the free
locks every ``lease_poll_s`` and the first to get one takes the site over (from the site's
checkpoint and frame log, as after a restart, so its incidents keep their ids).

Fencing: taking a site over also writes the new owner's token into the site's row
(``sites.owner``), and the owner's commits are conditional on it
(:meth:`~roadwatch.service.store.Store.commit_processed`), so an instance that lost its lock
without noticing (its lock connection broke) cannot write over its successor; it stops that
site's worker at its next commit or heartbeat.

With SQLite (one process owns its data folder) :class:`LocalLeases` holds every lease.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import uuid
from collections.abc import Callable
from typing import Any

log = logging.getLogger("roadwatch.service")

#: The advisory-lock name space of roadwatch (the first key of ``pg_try_advisory_lock(a, b)``).
LOCK_SPACE = 0x524F4144  # "ROAD"


def new_instance_token(host: str, port: int) -> str:
    """A token naming this process: where it serves and a random part (unique per start)."""
    return f"{host}:{port}/{uuid.uuid4().hex[:12]}"


class LocalLeases:
    """Every lease held: one instance alone on its store (SQLite)."""

    shared = False

    def __init__(self, token: str) -> None:
        self.token = token

    def try_acquire(self, name: str) -> bool:
        return True

    def alive(self) -> bool:
        return True

    def held(self, name: str) -> bool:
        return True

    def release(self, name: str) -> None:
        pass

    def close(self) -> None:
        pass


class PgLeases:
    """Session advisory locks on one dedicated PostgreSQL connection (module docstring).

    ``connect()`` returns an autocommit psycopg connection. Lock keys are
    ``(LOCK_SPACE, hashtext(name))``; names are ``site:ID`` and ``sink:NAME``."""

    shared = True

    def __init__(self, connect: Callable[[], Any], token: str) -> None:
        self._connect = connect
        self.token = token
        self._conn: Any = None
        self._held: set[str] = set()
        self._lock = threading.Lock()

    def _c(self) -> Any:
        if self._conn is None or self._conn.closed:
            self._conn = self._connect()
            self._held.clear()  # a new session holds nothing
        return self._conn

    def try_acquire(self, name: str) -> bool:
        """Take the lease ``name`` if free (True also when this instance holds it)."""
        with self._lock:
            if name in self._held and self.alive_locked():
                return True
            try:
                row = (
                    self._c()
                    .execute("SELECT pg_try_advisory_lock(%s, hashtext(%s))", (LOCK_SPACE, name))
                    .fetchone()
                )
            except Exception as err:  # the server is away: nothing is held
                log.warning("lease %s: cannot reach the store (%s)", name, err)
                self._drop()
                return False
            if row and row[0]:
                self._held.add(name)
                return True
            return False

    def held(self, name: str) -> bool:
        with self._lock:
            return name in self._held

    def release(self, name: str) -> None:
        """Give the lease ``name`` back (another instance may take it)."""
        with self._lock:
            if name not in self._held:
                return
            self._held.discard(name)
            with contextlib.suppress(Exception):
                self._c().execute("SELECT pg_advisory_unlock(%s, hashtext(%s))", (LOCK_SPACE, name))

    def alive_locked(self) -> bool:
        try:
            self._c().execute("SELECT 1").fetchone()
            return True
        except Exception:
            self._drop()
            return False

    def alive(self) -> bool:
        """The lock connection still works (else every lease is gone)."""
        with self._lock:
            return self.alive_locked()

    def _drop(self) -> None:
        if self._conn is not None:
            with contextlib.suppress(Exception):
                self._conn.close()
        self._conn = None
        self._held.clear()

    def close(self) -> None:
        """Release every lease (closing the session frees its advisory locks)."""
        with self._lock:
            self._drop()
