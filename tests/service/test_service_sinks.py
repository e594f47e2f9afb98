"""Every change delivered: a real webhook receiver on loopback (signed, idempotency keys) that
is down for a while — across a SIGKILL of the service — and the real Mosquitto broker (QoS 1,
event JSON and DENM), which the webhook's outage does not hold back."""

from __future__ import annotations

import hashlib
import hmac
import os
import socket
import subprocess
import threading
import time

import orjson
import pytest
from service_helpers import Receiver, frames_of, free_port, post_all, wait_for

SECRET = "webhook-secret-for-tests"
BROKER = ("127.0.0.1", 1883)


def _deliveries(client, event_id: str) -> list[dict]:
    return client.get(f"/api/v1/events/{event_id}/deliveries").json()["deliveries"]


def _failed(client, sink: str) -> bool:
    """Whether some delivery to ``sink`` has failed at least once so far."""
    for e in client.get("/api/v1/events").json()["events"]:
        for d in _deliveries(client, e["id"]):
            if d["sink"] == sink and d["status"] == "failed":
                return True
    return False


def _broker_up() -> bool:
    try:
        with socket.create_connection(BROKER, timeout=1):
            return True
    except OSError:
        return False


def _subscribe(prefix: str):
    import paho.mqtt.client as mqtt

    got: list[tuple[str, dict]] = []
    ready = threading.Event()
    cl = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2, client_id=f"test-{prefix}")
    cl.on_message = lambda c, u, m: got.append((m.topic, orjson.loads(m.payload)))
    cl.on_subscribe = lambda *a: ready.set()
    cl.on_connect = lambda c, u, f, rc, p: c.subscribe(f"{prefix}/#", qos=1)
    cl.connect(*BROKER)
    cl.loop_start()
    assert ready.wait(10)
    return cl, got


def test_webhook_outage_and_mqtt(server_factory, scenarios, tmp_path):
    """Without a broker on 127.0.0.1:1883 the MQTT half is skipped, with its reason, after the
    webhook half has run."""
    broker = _broker_up()
    folder = scenarios["synth"]
    prefix = f"rwtest{int(time.time() * 1000)}"
    toml = tmp_path / "service.toml"
    toml.write_text(
        "[service]\nretry_base_s = 0.1\nretry_max_s = 0.5\n"
        + (
            f'mqtt = "127.0.0.1:1883"\nmqtt_topic_prefix = "{prefix}"\ndenm = true\n'
            if broker
            else ""
        )
        + f'[sites.s]\nlanes = "{folder / "lanes.geojson"}"\n'
        "georef = { origin_lat = 48.2, origin_lon = 11.6 }\n"
    )
    hook = Receiver()
    sub, got = _subscribe(prefix) if broker else (None, [])
    env = {"ROADWATCH_WEBHOOK_SECRET": SECRET}
    srv = server_factory(["--config", str(toml), "--webhook", hook.url], env=env)
    c = srv.client()
    post_all(c, "s", frames_of(folder)[:320])  # to 32 s: the wrong-way driver and its trail
    # DATEX II: the vehicle standing on the shoulder is an open situation, with its position
    wait_for(lambda: c.get("/api/v1/events", params={"active": "true"}).json()["events"])
    xml = c.get("/api/v1/datex2")
    assert xml.status_code == 200 and xml.headers["content-type"].startswith("application/xml")
    assert b'xsi:type="sit:VehicleObstruction"' in xml.content
    assert b"<loc:latitude>48.2" in xml.content
    assert c.post("/api/v1/sites/s/end").status_code == 200
    assert b"situationRecord" not in c.get("/api/v1/datex2").content  # all ended
    events = c.get("/api/v1/events").json()["events"]
    versions = {f"{e['id']}:{v}" for e in events for v in range(1, e["version"] + 1)}
    assert len(versions) > 10
    # MQTT is not held back by the webhook being down
    if broker:
        wait_for(lambda: len([t for t, _ in got if "/events/" in t]) >= len(versions))
    wait_for(lambda: hook.refused > 0)
    assert not hook.got
    dels = [d for e in events for d in _deliveries(c, e["id"])]
    sinks = {"webhook", "mqtt"} if broker else {"webhook"}
    assert {d["sink"] for d in dels} == sinks
    assert len(dels) == len(sinks) * len(versions)
    web = [d for d in dels if d["sink"] == "webhook"]
    assert not any(d["status"] == "delivered" for d in web)
    failed = [d for d in web if d["status"] == "failed"]
    assert failed and all(d["attempts"] >= 1 and "503" in d["last_error"] for d in failed)
    assert all(d["status"] == "delivered" for d in dels if d["sink"] == "mqtt")
    # the service dies during the outage; the outbox survives it
    srv.kill()
    srv.start()
    hook.down = False
    wait_for(lambda: len(hook.got) >= len(versions), timeout=60)
    time.sleep(1.0)  # nothing more may come
    keys = [h["Idempotency-Key"] for h, _ in hook.got]
    assert sorted(keys) == sorted(versions)  # every version once
    for headers, body in hook.got:
        want = "sha256=" + hmac.new(SECRET.encode(), body, hashlib.sha256).hexdigest()
        assert headers["X-Roadwatch-Signature"] == want
        ev = orjson.loads(body)
        assert headers["Idempotency-Key"] == f"{ev['id']}:{ev['version']}"
    # versions of one event arrive in order
    for e in events:
        seen = [orjson.loads(b)["version"] for _, b in hook.got if orjson.loads(b)["id"] == e["id"]]
        assert seen == sorted(seen)
    c = srv.client()
    dels = [d for e in events for d in _deliveries(c, e["id"])]
    assert all(d["status"] == "delivered" and d["delivered_at"] for d in dels)
    hook.http.shutdown()
    if not broker:
        pytest.skip("MQTT half: no broker on 127.0.0.1:1883 (the webhook half passed)")
    # MQTT: the event JSON per version on <prefix>/<site>/events/<type>, DENMs for confirmed
    for topic, ev in got:
        if "/events/" in topic:
            assert topic == f"{prefix}/s/events/{ev['type']}"
    mqtt_keys = [f"{ev['id']}:{ev['version']}" for t, ev in got if "/events/" in t]
    assert set(mqtt_keys) == versions
    denms = [ev for t, ev in got if t == f"{prefix}/s/denm"]
    ww = next(e for e in events if e["type"] == "wrong_way")
    ww_denms = [d for d in denms if d["message"]["management"]["action_id"]["sequence_number"]
                == int(ww["id"][:4], 16)]  # fmt: skip
    assert ww_denms[0]["message"]["situation"]["event_type"] == {"cause": 14, "subcause": 2}
    assert ww_denms[-1]["message"]["management"]["termination"] == 0
    assert not any(
        d["message"].get("situation", {}).get("event_type", {}).get("cause") == 2 for d in denms
    )  # fmt: skip  (the accidents were all withdrawn candidates)
    sub.loop_stop()
    sub.disconnect()


class Mosquitto:
    """A Mosquitto broker of the test's own on a free loopback port, with persistence, so that a
    durable subscriber keeps its queued messages across :meth:`stop` and :meth:`start`."""

    def __init__(self, folder) -> None:
        import shutil

        exe = shutil.which("mosquitto") or "/usr/sbin/mosquitto"
        if not os.path.exists(exe):
            pytest.skip("no mosquitto executable to run a broker of the test's own")
        self.exe, self.port = exe, free_port()
        self.conf = folder / "mosquitto.conf"
        self.conf.write_text(
            f"listener {self.port} 127.0.0.1\nallow_anonymous true\npersistence true\n"
            f"persistence_location {folder}/\n"
        )
        self.proc: subprocess.Popen | None = None

    def start(self) -> None:
        self.proc = subprocess.Popen(
            [self.exe, "-c", str(self.conf)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
        )
        wait_for(lambda: _port_open(self.port), timeout=10)

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            self.proc.wait(10)


def _port_open(port: int) -> bool:
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=0.5):
            return True
    except OSError:
        return False


def _durable_subscriber(port: int, topic: str):
    """A QoS 1 subscriber with a persistent session (its messages wait while it is away)."""
    import paho.mqtt.client as mqtt

    got: list[dict] = []
    ready = threading.Event()
    cl = mqtt.Client(
        mqtt.CallbackAPIVersion.VERSION2, client_id=f"order-{port}", clean_session=False
    )
    cl.on_message = lambda c, u, m: got.append(orjson.loads(m.payload))
    cl.on_subscribe = lambda *a: ready.set()
    cl.on_connect = lambda c, u, f, rc, p: c.subscribe(topic, qos=1)
    cl.reconnect_delay_set(1, 1)
    cl.connect("127.0.0.1", port)
    cl.loop_start()
    assert ready.wait(10)
    return cl, got


def _in_order(received: list[dict]) -> dict[str, list[int]]:
    """Versions per event id in the order they arrived; asserts none is older than one seen
    before it (a repeat of the newest is at least once, allowed)."""
    seen: dict[str, list[int]] = {}
    for ev in received:
        versions = seen.setdefault(ev["id"], [])
        assert not versions or ev["version"] >= versions[-1], (ev["id"], versions, ev["version"])
        versions.append(ev["version"])
    return seen


def test_versions_arrive_in_order_through_outages(server_factory, scenarios, tmp_path):
    """A burst of updates while the broker is stopped and the webhook down; when they are
    back, the webhook refuses the first attempt of every odd version. Each sink gets every
    version of each event, never an older one after a newer one."""
    broker = Mosquitto(tmp_path)
    broker.start()
    folder = scenarios["synth"]
    toml = tmp_path / "service.toml"
    toml.write_text(
        "[service]\nretry_base_s = 0.5\nretry_max_s = 2.0\n"
        f'mqtt = "127.0.0.1:{broker.port}"\nmqtt_topic_prefix = "order"\n'
        f'[sites.s]\nlanes = "{folder / "lanes.geojson"}"\n'
    )
    hook = Receiver(down=False, flaky=True)
    sub, got = _durable_subscriber(broker.port, "order/s/events/#")
    try:
        srv = server_factory(["--config", str(toml), "--webhook", hook.url])
        c = srv.client()
        frames = frames_of(folder)
        post_all(c, "s", frames[:100])
        broker.stop()  # the broker and the webhook go away in the middle of the burst
        hook.down = True
        post_all(c, "s", frames[100:])
        # rows fail and back off while they are away: wait until an MQTT one has (under load the
        # dispatcher may not have tried yet after a fixed sleep)
        wait_for(lambda: _failed(c, "mqtt"), 30)
        time.sleep(1.0)
        broker.start()
        hook.down = False
        # ending the stream now writes the last versions while earlier ones are backing off
        assert c.post("/api/v1/sites/s/end").status_code == 200
        events = c.get("/api/v1/events").json()["events"]
        want = {e["id"]: list(range(1, e["version"] + 1)) for e in events}
        assert sum(map(len, want.values())) > 10
        assert any(len(v) >= 2 for v in want.values())
        wait_for(lambda: {k: sorted(set(v)) for k, v in _in_order(got).items()} == want, 60)
        wait_for(
            lambda: (
                {
                    k: sorted(set(v))
                    for k, v in _in_order([orjson.loads(b) for _, b in hook.got]).items()
                }
                == want
            ),
            60,
        )
        assert hook.refused >= sum(1 for v in want.values() for n in v if n % 2)
        dels = [d for e in events for d in _deliveries(c, e["id"])]
        assert {d["status"] for d in dels} == {"delivered"}
        assert any(d["attempts"] > 1 for d in dels if d["sink"] == "mqtt")
    finally:
        sub.loop_stop()
        sub.disconnect()
        hook.http.shutdown()
        broker.stop()
