"""The running service: its store, one :class:`~roadwatch.service.site.SiteRunner` per site,
the outbox dispatchers and the notifier that wakes Server-Sent Event streams after a commit."""

from __future__ import annotations

import asyncio
import contextlib
import logging
import threading
from collections.abc import Callable

from roadwatch.service.metrics import Metrics
from roadwatch.service.security import Tokens
from roadwatch.service.settings import ServiceSettings
from roadwatch.service.site import SiteRunner
from roadwatch.service.store import Store, open_store

log = logging.getLogger("roadwatch.service")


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
        self.dispatchers = make_dispatchers(settings, self.store, self.metrics.observe)
        sinks = [d.sink for d in self.dispatchers]
        self.sites = {
            spec.id: SiteRunner(
                spec, self.store, settings, sinks, self.notifier.notify, self.metrics.observe
            )
            for spec in settings.sites
        }
        for d in self.dispatchers:
            self.notifier.threads.append(d.wake)
        self.on_stop: list[Callable[[], None]] = []

    def start(self, loop: asyncio.AbstractEventLoop | None = None) -> None:
        self.notifier.loop = loop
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
        for site in self.sites.values():
            site.stop()
        for d in self.dispatchers:
            d.stop()
        self.notifier.notify()
        self.store.close()

    def backlog(self) -> dict[str, int]:
        out = {d.sink: 0 for d in self.dispatchers}
        out.update(self.store.outbox_backlog())
        return out
