"""Running the service under uvicorn: structured (JSON) logs, the token check at start, a
graceful stop on SIGTERM / SIGINT (streams end, accepted frames are processed, checkpoints are
written) and the optional replay source."""

from __future__ import annotations

import contextlib
import logging
import sys
import threading
from collections.abc import Iterator
from pathlib import Path
from types import FrameType

import orjson
import uvicorn

from roadwatch.service.app import create_app
from roadwatch.service.replay import DEMO_DIR
from roadwatch.service.runtime import Service
from roadwatch.service.security import ENV, Tokens, check_bind
from roadwatch.service.settings import ServiceSettings

log = logging.getLogger("roadwatch.service")
#: Seconds uvicorn waits for open connections at shutdown.
GRACEFUL_S = 5


class JsonFormatter(logging.Formatter):
    """One JSON object per line: ``ts``, ``level``, ``logger``, ``msg`` (and ``exc``)."""

    def format(self, record: logging.LogRecord) -> str:
        out = {
            "ts": self.formatTime(record, "%Y-%m-%dT%H:%M:%S") + f".{int(record.msecs):03d}Z",
            "level": record.levelname.lower(),
            "logger": record.name,
            "msg": record.getMessage(),
        }
        if record.exc_info:
            out["exc"] = self.formatException(record.exc_info)
        return orjson.dumps(out).decode()


def setup_logging(level: str) -> None:
    handler = logging.StreamHandler(sys.stderr)
    formatter = JsonFormatter()
    formatter.converter = __import__("time").gmtime
    handler.setFormatter(formatter)
    root = logging.getLogger()
    root.handlers[:] = [handler]
    root.setLevel(level.upper())


class _Server(uvicorn.Server):
    """Sets the service's stop flag first, so that event streams end and the shutdown is quick;
    exits 0 after a graceful stop."""

    def __init__(self, config: uvicorn.Config, service: Service) -> None:
        super().__init__(config)
        self.service = service

    @contextlib.contextmanager
    def capture_signals(self) -> Iterator[None]:
        """As uvicorn's, but a graceful stop ends with exit code 0 (not the signal re-raised)."""
        with super().capture_signals():
            yield
            self._captured_signals.clear()

    def handle_exit(self, sig: int, frame: FrameType | None) -> None:
        self.service.stopping.set()
        self.service.notifier.notify()
        super().handle_exit(sig, frame)


def start_banner(settings: ServiceSettings, replay: Path | None) -> str:
    """The lines ``serve`` prints on stdout before its JSON logs: where the dashboard and API
    are, the sites served (with their lane maps), the store, and the replay when there is one."""
    base = f"http://{settings.host}:{settings.port}"
    if settings.store_url:  # never the credentials
        store = "PostgreSQL " + settings.store_url.rpartition("@")[2].rpartition("://")[2]
    else:
        store = f"SQLite in {settings.data_dir}"
    lines = [
        f"roadwatch serve: dashboard {base}/  API {base}/api/v1/  (OpenAPI {base}/api/v1/openapi.json)",
        f"store: {store}",
    ]
    lines += [f"site {s.id}: {s.lanes_path} ({len(s.lanes)} lanes)" for s in settings.sites]
    if replay is not None:
        what = "the bundled example" if replay.resolve() == DEMO_DIR.resolve() else str(replay)
        lines.append(f"replaying {what} into site {settings.sites[0].id}")
    return "\n".join(lines)


def run_server(
    settings: ServiceSettings,
    *,
    replay: Path | None = None,
    speed: float = 1.0,
    log_level: str = "info",
) -> None:
    """Serve until SIGTERM / SIGINT."""
    print(start_banner(settings, replay), flush=True)
    setup_logging(log_level)
    tokens = Tokens.from_env()
    check_bind(settings.host, tokens)
    if tokens.open:
        log.warning(
            "NO TOKENS SET: the service is OPEN to anyone on this machine (loopback only). "
            "Set %s and %s for any real use.",
            ENV["ingest"],
            ENV["operator"],
        )
    else:
        for role, tok in (("ingest", tokens.ingest), ("operator", tokens.operator)):
            if tok is None:
                log.warning("%s is not set: no request can act as %s", ENV[role], role)
    service = Service(settings, tokens)
    if replay is not None:
        from roadwatch.service.replay import Replay

        rep = Replay(service, settings.sites[0].id, replay, speed)
        service.on_stop.append(rep.stop)
        threading.Thread(target=rep.run, name="replay", daemon=True).start()
    config = uvicorn.Config(
        create_app(service),
        host=settings.host,
        port=settings.port,
        log_config=None,
        access_log=False,
        timeout_graceful_shutdown=GRACEFUL_S,
        lifespan="on",
    )
    _Server(config, service).run()
