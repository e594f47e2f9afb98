"""Outbox dispatchers: deliver every event version to each sink, at least once, in order.

Each sink has its own thread reading its pending outbox rows (written in the transaction of the
version). A row is marked delivered only after the sink confirmed it (a webhook's 2xx, an MQTT
PUBACK); a failure marks it ``failed`` with the error and retries it with doubling back-off
(``retry_base_s`` .. ``retry_max_s``), the later versions of its event waiting behind it (per
event and sink, versions go out in version order: contract section 5). A sink that is down
therefore delays its own alerts, loses none, and holds no other sink back; an event that one
sink refuses holds back no other event.

* ``webhook``: HTTP POST of the event JSON; ``X-Roadwatch-Signature: sha256=<hex HMAC-SHA256 of
  the body>`` with the secret of ``ROADWATCH_WEBHOOK_SECRET``, ``Idempotency-Key: <id>:<version>``.
* ``mqtt``: QoS 1 publish of the event JSON to ``<prefix>/<site>/events/<type>``; with ``denm``
  also the ETSI DENM JSON (:mod:`roadwatch.alerts.denm`) to ``<prefix>/<site>/denm``.
"""

from __future__ import annotations

import hashlib
import hmac
import logging
import os
import threading
import time
from collections.abc import Callable
from typing import Any

import orjson

from roadwatch.errors import InputError
from roadwatch.service.book import now_iso
from roadwatch.service.security import WEBHOOK_SECRET_ENV
from roadwatch.service.settings import ServiceSettings
from roadwatch.service.store import Store

log = logging.getLogger("roadwatch.service")

#: Outbox rows a dispatcher takes per query.
BATCH_ROWS = 100
#: Seconds a webhook request or an MQTT acknowledgement may take.
SEND_TIMEOUT_S = 5.0
#: Longest sleep (s) of an idle dispatcher between looks at the outbox (other instances may
#: write to a shared store).
IDLE_POLL_S = 1.0


class Dispatcher:
    """One sink's delivery thread; subclasses implement :meth:`send`."""

    sink = "sink"

    def __init__(
        self, store: Store, settings: ServiceSettings, observe: Callable[[str, str, float], None]
    ) -> None:
        self.store = store
        self.settings = settings
        self.observe = observe
        self.wake = threading.Event()
        self._stop = threading.Event()
        #: Whether this instance delivers the sink now (one instance of several sharing a
        #: store holds its lease: :mod:`.leases`).
        self.gate: Callable[[], bool] = lambda: True
        self._thread = threading.Thread(target=self._run, name=f"sink-{self.sink}", daemon=True)

    def send(self, event_id: str, version: int, body: bytes, event: dict[str, Any]) -> None:
        """Deliver one version; raise on failure."""
        raise NotImplementedError

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self.wake.set()
        self._thread.join(SEND_TIMEOUT_S + 2)

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                wait = self._round()
            except Exception:  # a store hiccup: log it and try again later
                log.exception("sink %s: dispatch round failed", self.sink)
                wait = self.settings.retry_max_s
            self.wake.wait(wait)
            self.wake.clear()

    def _round(self) -> float:
        """Deliver what is due; returns how long to sleep. A failed version holds back the
        later versions of its event (this round: ``held``; later rounds: the store's query),
        so a consumer never sees an older state of an event after a newer one."""
        if not self.gate():
            return IDLE_POLL_S
        sites = [site.id for site in self.settings.sites]
        rows = self.store.outbox_due(self.sink, sites, time.time(), BATCH_ROWS)
        held: set[str] = set()
        for seq, event_id, version, text, attempts in rows:
            if self._stop.is_set():
                return 0.0
            if event_id in held:
                continue
            body = text.encode()
            try:
                self.send(event_id, version, body, orjson.loads(body))
            except Exception as err:
                back = min(self.settings.retry_base_s * 2**attempts, self.settings.retry_max_s)
                self.store.outbox_failed(seq, f"{type(err).__name__}: {err}", time.time() + back)
                held.add(event_id)
                log.warning(
                    "sink %s: %s:%s not delivered (attempt %d, retry in %.1f s): %s",
                    self.sink, event_id, version, attempts + 1, back, err,
                )  # fmt: skip
                continue
            age = self.store.outbox_delivered(seq, now_iso())
            self.observe("delivery_seconds", self.sink, age)
        if len(rows) == BATCH_ROWS and len(held) < len(rows):
            return 0.0
        retry = self.store.outbox_next_retry(self.sink)
        wait = IDLE_POLL_S if retry is None else retry - time.time()
        return min(IDLE_POLL_S, max(0.0, wait))


def signature(secret: str, body: bytes) -> str:
    """The ``X-Roadwatch-Signature`` value of a webhook body."""
    return "sha256=" + hmac.new(secret.encode(), body, hashlib.sha256).hexdigest()


class WebhookDispatcher(Dispatcher):
    sink = "webhook"

    def __init__(self, *args: Any, url: str, secret: str | None) -> None:
        import httpx

        super().__init__(*args)
        self.url = url
        self.secret = secret
        self._client = httpx.Client(timeout=SEND_TIMEOUT_S)

    def send(self, event_id: str, version: int, body: bytes, event: dict[str, Any]) -> None:
        headers = {
            "Content-Type": "application/json",
            "Idempotency-Key": f"{event_id}:{version}",
        }
        if self.secret:
            headers["X-Roadwatch-Signature"] = signature(self.secret, body)
        r = self._client.post(self.url, content=body, headers=headers)
        if not 200 <= r.status_code < 300:
            raise RuntimeError(f"HTTP {r.status_code} from the webhook")


class MqttDispatcher(Dispatcher):
    sink = "mqtt"

    def __init__(self, *args: Any, host: str, port: int) -> None:
        import paho.mqtt.client as mqtt

        super().__init__(*args)
        self._client = mqtt.Client(
            mqtt.CallbackAPIVersion.VERSION2,
            client_id=f"roadwatch-{os.getpid()}-{id(self):x}",
            clean_session=True,
        )
        self._client.reconnect_delay_set(1, int(self.settings.retry_max_s))
        self._client.connect_async(host, port, keepalive=30)
        self._client.loop_start()

    def stop(self) -> None:
        super().stop()
        self._client.loop_stop()
        self._client.disconnect()

    def _publish(self, topic: str, payload: bytes) -> None:
        if not self._client.is_connected():
            raise ConnectionError("not connected to the MQTT broker")
        info = self._client.publish(topic, payload, qos=1)
        info.wait_for_publish(SEND_TIMEOUT_S)
        if not info.is_published():
            raise TimeoutError("no PUBACK from the MQTT broker")

    def send(self, event_id: str, version: int, body: bytes, event: dict[str, Any]) -> None:
        prefix = self.settings.mqtt_topic_prefix
        self._publish(f"{prefix}/{event['site']}/events/{event['type']}", body)
        if self.settings.denm:
            from roadwatch.alerts.denm import denm_message

            msg = denm_message(event, station_id=self.settings.station_id)
            if msg is not None:
                self._publish(f"{prefix}/{event['site']}/denm", orjson.dumps(msg))


def parse_broker(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    if not host or not port.isdigit():
        raise InputError(f"expected HOST:PORT, got {text!r}", field="--mqtt")
    return host, int(port)


def make_dispatchers(
    settings: ServiceSettings, store: Store, observe: Callable[[str, str, float], None]
) -> list[Dispatcher]:
    """The dispatchers the settings ask for (webhook, MQTT)."""
    out: list[Dispatcher] = []
    if settings.webhook_url:
        secret = os.environ.get(WEBHOOK_SECRET_ENV) or None
        if secret is None:
            log.warning("%s is not set: webhook bodies go out unsigned", WEBHOOK_SECRET_ENV)
        out.append(
            WebhookDispatcher(store, settings, observe, url=settings.webhook_url, secret=secret)
        )
    if settings.mqtt:
        host, port = parse_broker(settings.mqtt)
        if settings.denm:
            missing = [s.id for s in settings.sites if s.georef is None]
            if missing:
                raise InputError(
                    f"DENM needs WGS84 positions: sites {', '.join(missing)} have no georef",
                    field="denm",
                )
        out.append(MqttDispatcher(store, settings, observe, host=host, port=port))
    return out
