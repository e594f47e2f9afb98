"""The running service: its store, one :class:`~roadwatch.service.site.SiteRunner` per site,
the outbox dispatchers and the notifier that wakes Server-Sent Event streams after a commit.

On a PostgreSQL store the instance may share its sites with other instances
(:mod:`.leases`): it accepts frames for every site, runs the detector of the sites whose lease
it holds, delivers the sinks whose lease it holds, and takes over free leases every
``lease_poll_s``."""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import threading
import time
from collections.abc import Callable

from roadwatch.service.leases import LocalLeases, PgLeases, new_instance_token
from roadwatch.service.metrics import Metrics
from roadwatch.service.security import Tokens
from roadwatch.service.settings import ServiceSettings, SiteSpec
from roadwatch.service.site import SiteRunner
from roadwatch.service.store import Store, open_store

log = logging.getLogger("roadwatch.service")
#: An instance whose heartbeat is older than this many lease rounds (plus a margin, s) counts
#: as gone when the others work out their share of the sites.
INSTANCE_STALE_POLLS = 3
INSTANCE_STALE_EXTRA_S = 2.0


class Notifier:
    """Wakes waiters after a commit: asyncio waiters of the server's loop (SSE streams) and
    threading events (dispatchers). ``generation`` counts the wake-ups (read it before a query,
    wait only if it has not moved: no wake-up is missed)."""

    def __init__(self) -> None:
        self.loop: asyncio.AbstractEventLoop | None = None
        self.generation = 0
        self._waiters: set[asyncio.Event] = set()
        self.threads: list[threading.Event] = []

    def notify(self) -> None:
        """From any thread."""
        for ev in self.threads:
            ev.set()
        loop = self.loop
        if loop is not None and not loop.is_closed():
            with contextlib.suppress(RuntimeError):  # the loop closed meanwhile (shutdown)
                loop.call_soon_threadsafe(self._wake)

    def _wake(self) -> None:
        self.generation += 1
        for ev in self._waiters:
            ev.set()

    async def wait(self, timeout: float) -> bool:
        """Until the next wake-up (True) or ``timeout`` s (False)."""
        ev = asyncio.Event()
        self._waiters.add(ev)
        try:
            await asyncio.wait_for(ev.wait(), timeout)
            return True
        except TimeoutError:
            return False
        finally:
            self._waiters.discard(ev)


class Service:
    """Everything ``roadwatch serve`` runs, without the HTTP layer (:mod:`.app`)."""

    def __init__(self, settings: ServiceSettings, tokens: Tokens, store: Store | None = None):
        from roadwatch.service.dispatch import make_dispatchers

        self.settings = settings
        self.tokens = tokens
        self.store = (
            store
            if store is not None
            else open_store(
                settings.store_url, settings.data_dir, max_bytes=settings.store_max_bytes
            )
        )
        self.metrics = Metrics()
        self.notifier = Notifier()
        self.stopping = threading.Event()
        token = new_instance_token(settings.host, settings.port)
        #: Several instances may share a PostgreSQL store (module docstring).
        self.shared = self.store.dialect == "postgresql"
        self.leases: LocalLeases | PgLeases = (
            PgLeases(self.store.new_connection, token) if self.shared else LocalLeases(token)
        )
        self.dispatchers = make_dispatchers(settings, self.store, self.metrics.observe)
        self._sinks = [d.sink for d in self.dispatchers]
        #: The sites whose detector runs in this instance.
        self.owned: set[str] = set()
        self.sites = {spec.id: self._runner(spec) for spec in settings.sites}
        for d in self.dispatchers:
            self.notifier.threads.append(d.wake)
            if self.shared:

                def gate(sink: str = d.sink) -> bool:
                    return self.leases.held(f"sink:{sink}")

                d.gate = gate
        self.on_stop: list[Callable[[], None]] = []
        self._lease_thread = threading.Thread(target=self._lease_loop, name="leases", daemon=True)

    def _runner(self, spec: SiteSpec) -> SiteRunner:
        return SiteRunner(
            spec,
            self.store,
            self.settings,
            self._sinks,
            self.notifier.notify,
            self.metrics.observe,
            owner=self.leases.token if self.shared else None,
        )

    def share(self) -> int:
        """How many sites this instance processes at most: the sites over the instances
        alive (by heartbeat), rounded up, so that every site has room somewhere."""
        stale = INSTANCE_STALE_POLLS * self.settings.lease_poll_s + INSTANCE_STALE_EXTRA_S
        live = self.store.heartbeat(self.leases.token, time.time(), stale)
        return math.ceil(len(self.settings.sites) / max(live, 1))

    def _lease_round(self) -> None:
        """Take free site leases up to this instance's share and the free sink leases; give up
        the sites another instance took, and hand over the sites beyond the share (an instance
        that joins gets its part of the work)."""
        if not self.leases.alive():
            for sid in list(self.owned):
                self._demote(sid, "the store connection holding its lease broke")
        share = self.share()
        for spec in self.settings.sites:
            if spec.id in self.owned and self.sites[spec.id].lost:
                self._demote(spec.id, "another instance took it over")
        for sid in sorted(self.owned)[share:]:
            self._demote(sid, f"handed over: this instance's share is {share} sites", graceful=True)
        for spec in self.settings.sites:
            if len(self.owned) >= share:
                break
            if spec.id not in self.owned and self.leases.try_acquire(f"site:{spec.id}"):
                self._promote(spec)
        for d in self.dispatchers:
            self.leases.try_acquire(f"sink:{d.sink}")

    def _promote(self, spec: SiteSpec) -> None:
        """This instance processes ``spec``'s site from now on: claim it in the store, then
        start a worker from the site's stored state (checkpoint, frame log, incidents)."""
        self.store.claim_site(spec.id, self.leases.token)
        runner = self._runner(spec)
        runner.start()
        self.sites[spec.id] = runner
        self.owned.add(spec.id)
        log.info("site %s: processed by this instance (%s)", spec.id, self.leases.token)

    def _demote(self, sid: str, why: str, graceful: bool = False) -> None:
        """Stop processing ``sid`` here: ``graceful`` (a hand-over) processes what the log holds
        and checkpoints first; else (the lease is lost) the worker stops writing at once."""
        old = self.sites[sid]
        if not graceful:
            old.lost = True
        old.stop(timeout=30.0 if graceful else 5.0)
        self.owned.discard(sid)
        self.sites[sid] = self._runner(old.spec)  # accepts frames; another instance processes them
        self.leases.release(f"site:{sid}")
        log.warning("site %s: no longer processed here (%s)", sid, why)

    def _lease_loop(self) -> None:
        while not self.stopping.wait(self.settings.lease_poll_s):
            try:
                self._lease_round()
            except Exception:  # a store hiccup: the next round tries again
                log.exception("lease round failed")

    def start(self, loop: asyncio.AbstractEventLoop | None = None) -> None:
        self.notifier.loop = loop
        if self.shared:
            self._lease_round()
            self._lease_thread.start()
        else:
            self.owned = set(self.sites)
            for site in self.sites.values():
                site.start()
        for d in self.dispatchers:
            d.start()
        log.info(
            "serving sites %s; store %s; sinks %s",
            ", ".join(self.sites),
            self.store.where,
            ", ".join(d.sink for d in self.dispatchers) or "none",
        )

    def stop(self) -> None:
        """Graceful: process every accepted frame, checkpoint, let dispatchers finish what is
        in flight, close the store."""
        self.stopping.set()
        for fn in self.on_stop:
            fn()
        if self._lease_thread.is_alive():
            self._lease_thread.join(self.settings.lease_poll_s + 5.0)
        for site in self.sites.values():
            site.stop()
        for d in self.dispatchers:
            d.stop()
        self.notifier.notify()
        self.leases.close()
        if self.shared:
            with contextlib.suppress(Exception):  # the store is away: the heartbeat goes stale
                self.store.leave(self.leases.token)
        self.store.close()

    def backlog(self) -> dict[str, int]:
        out = {d.sink: 0 for d in self.dispatchers}
        out.update(self.store.outbox_backlog())
        return out
