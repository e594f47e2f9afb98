"""Every change delivered: a real webhook receiver on loopback (signed, idempotency keys) that
is down for a while — across a SIGKILL of the service — and the real Mosquitto broker (QoS 1,
event JSON and DENM), which the webhook's outage does not hold back."""

from __future__ import annotations

import hashlib
import hmac
import socket
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import orjson
from service_helpers import frames_of, free_port, post_all, wait_for

SECRET = "webhook-secret-for-tests"
BROKER = ("127.0.0.1", 1883)


class Receiver:
    """A webhook endpoint: answers 503 while ``down``, else records and answers 204."""

    def __init__(self) -> None:
        self.down = True
        self.got: list[tuple[dict, bytes]] = []
        self.refused = 0
        outer = self

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self) -> None:
                body = self.rfile.read(int(self.headers["Content-Length"]))
                if outer.down:
                    outer.refused += 1
                    self.send_response(503)
                else:
                    outer.got.append((dict(self.headers), body))
                    self.send_response(204)
                self.end_headers()

            def log_message(self, *args) -> None:
                pass

        self.port = free_port()
        self.http = ThreadingHTTPServer(("127.0.0.1", self.port), Handler)
        threading.Thread(target=self.http.serve_forever, daemon=True).start()

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}/hook"


def _deliveries(client, event_id: str) -> list[dict]:
    return client.get(f"/api/v1/events/{event_id}/deliveries").json()["deliveries"]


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
    """Without a broker on 127.0.0.1:1883 the MQTT half is left out (the webhook half runs)."""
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
        return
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
