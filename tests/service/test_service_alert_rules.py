"""Alert rules an operator controls: the rules themselves (types per sink, cooldown per type and
place, suppression windows, ignore zones, bad documents), then end to end on a real server with
a real webhook receiver: a suppressed type is stored and marked but reaches no sink, rules set
through the API apply without a restart and every change stays in the history."""

from __future__ import annotations

import orjson
import pytest
from service_helpers import Receiver, frames_of, post_all, wait_for

from roadwatch.errors import InputError
from roadwatch.io.lanes import read_lanes
from roadwatch.service.alert_rules import AlertGate, parse_rules

FUTURE = "2999-01-01T00:00:00Z"
PAST = "2000-01-01T00:00:00Z"
NOW = 1_800_000_000.0  # Unix s (2027)


def _ev(typ="accident", x=100.0, y=5.0, lane="1"):
    return {"type": typ, "x": x, "y": y, "lane_id": lane}


def test_types_and_sinks():
    gate = AlertGate(
        parse_rules({"types": ["accident", "wrong_way"], "sinks": {"mqtt": ["wrong_way"]}})
    )
    assert gate.route("a", _ev("accident"), ["webhook", "mqtt"], NOW)[0] == ["webhook"]
    assert gate.route("w", _ev("wrong_way"), ["webhook", "mqtt"], NOW)[0] == ["webhook", "mqtt"]
    sinks, mark = gate.route("j", _ev("traffic_jam"), ["webhook", "mqtt"], NOW)
    assert sinks == [] and mark == {
        "sent": False,
        "reason": "type traffic_jam does not alert at this site",
        "held": True,
    }
    # a type the rules allow but no sink of the site takes: not sent, not held by the rules
    only = AlertGate(parse_rules({"sinks": {"mqtt": ["wrong_way"]}}))
    assert only.route("a", _ev("accident"), ["mqtt"], NOW) == (
        [],
        {"sent": False, "reason": "no sink takes it"},
    )


def test_cooldown_per_type_and_place():
    gate = AlertGate(parse_rules({"cooldown_s": 300, "cooldown_m": 200}))
    assert gate.route("a1", _ev(x=100.0), ["webhook"], NOW)[0] == ["webhook"]
    # the same incident's later versions still go out
    assert gate.route("a1", _ev(x=100.0), ["webhook"], NOW + 10)[0] == ["webhook"]
    sinks, mark = gate.route("a2", _ev(x=250.0), ["webhook"], NOW + 60)  # 150 m, 60 s later
    assert sinks == [] and mark["reason"].startswith("cooldown")
    assert gate.route("a3", _ev(x=400.0), ["webhook"], NOW + 60)[0] == ["webhook"]  # 300 m away
    assert gate.route("b1", _ev("breakdown", x=100.0), ["webhook"], NOW + 60)[0] == ["webhook"]
    assert gate.route("a4", _ev(x=100.0), ["webhook"], NOW + 400)[0] == ["webhook"]  # over


def test_suppression_window_by_type_and_lane():
    until = "2027-01-15T08:00:00Z"  # NOW is 2027-01-15T08:00:00Z minus 1 h... computed below
    import datetime as dt

    end = dt.datetime.fromisoformat(until.replace("Z", "+00:00")).timestamp()
    rules = parse_rules(
        {
            "suppress": [
                {"type": "standing_vehicle", "lane": "2", "until": until, "reason": "roadworks"}
            ]
        }
    )
    gate = AlertGate(rules)
    sinks, mark = gate.route("s1", _ev("standing_vehicle", lane="2"), ["mqtt"], end - 60)
    assert sinks == [] and mark == {"sent": False, "reason": "roadworks", "held": True}
    assert gate.route("s2", _ev("standing_vehicle", lane="1"), ["mqtt"], end - 60)[0] == ["mqtt"]
    assert gate.route("s3", _ev("accident", lane="2"), ["mqtt"], end - 60)[0] == ["mqtt"]
    # after the window, the same incident's next version alerts
    assert gate.route("s1", _ev("standing_vehicle", lane="2"), ["mqtt"], end + 1)[0] == ["mqtt"]


def test_ignore_zone_polygon():
    rules = parse_rules(
        {"ignore": [{"polygon": [[0, 0], [200, 0], [200, 20], [0, 20]], "types": ["breakdown"]}]}
    )
    gate = AlertGate(rules)
    assert gate.route("b", _ev("breakdown", x=150.0, y=10.0), ["w"], NOW)[1] == {
        "sent": False,
        "reason": "in an ignore zone",
        "held": True,
    }
    assert gate.route("c", _ev("breakdown", x=250.0, y=10.0), ["w"], NOW)[0] == ["w"]
    assert gate.route("d", _ev("accident", x=150.0, y=10.0), ["w"], NOW)[0] == ["w"]


@pytest.mark.parametrize(
    ("doc", "field"),
    [
        ({"typez": []}, "alerts.typez"),
        ({"types": ["crash"]}, "alerts.types"),
        ({"sinks": {"mqtt": "accident"}}, "alerts.sinks.mqtt"),
        ({"cooldown_s": -1}, "alerts.cooldown_s"),
        ({"suppress": [{"until": "tomorrow"}]}, "alerts.suppress[0].until"),
        ({"suppress": [{"until": "2027-01-01T00:00:00"}]}, "alerts.suppress[0].until"),
        ({"suppress": [{"until": FUTURE, "kind": "x"}]}, "alerts.suppress[0].kind"),
        ({"ignore": [{"polygon": [[0, 0], [1, 1]]}]}, "alerts.ignore[0].polygon"),
        ({"ignore": [{"polygon": "square"}]}, "alerts.ignore[0].polygon"),
    ],
)
def test_bad_rules_name_the_key(doc, field):
    with pytest.raises(InputError) as err:
        parse_rules(doc)
    assert err.value.field == field


def test_lane_thresholds_hold_speeding_below_the_limit_and_short_stops():
    gate = AlertGate(parse_rules({"lanes": {"2": {"speed_limit_kmh": 100, "standing_min_s": 60}}}))
    fast = {**_ev("speeding", lane="2"), "details": {"speed_kmh": 112.5}, "active": True}
    slow = {**fast, "details": {"speed_kmh": 95.0}}
    assert gate.route("f", fast, ["webhook"], NOW)[0] == ["webhook"]
    sinks, mark = gate.route("s", slow, ["webhook"], NOW)
    assert sinks == [] and mark["reason"] == "lane 2: 95.0 km/h is within its alert limit 100"
    assert gate.route("o", {**slow, "lane_id": "1"}, ["webhook"], NOW)[0] == ["webhook"]
    # a stop on lane 2 raised after 2 s: held, due when it has stood 60 s (start 100 s + 60)
    stop = {**_ev("standing_vehicle", lane="2"), "start_time": 100.0, "end_time": 102.0}
    sinks, mark = gate.route("v", {**stop, "active": True}, ["webhook"], NOW)
    assert sinks == [] and mark["reason"] == "lane 2: stood 2.0 s of the 60 s it needs"
    assert gate.due == {"v": 160.0}
    # its version at 160 s alerts (and is no longer due); one that ended at 130 s never did
    assert gate.route("v", {**stop, "end_time": 160.0, "active": True}, ["webhook"], NOW)[0] == [
        "webhook"
    ]
    assert gate.due == {}
    gate.route("e", {**stop, "end_time": 130.0, "active": False}, ["webhook"], NOW)
    assert gate.due == {}


@pytest.mark.parametrize(
    ("doc", "field"),
    [
        ({"lanes": ["2"]}, "alerts.lanes"),
        ({"lanes": {"2": {"speed": 100}}}, "alerts.lanes.2.speed"),
        ({"lanes": {"2": {"standing_min_s": -5}}}, "alerts.lanes.2.standing_min_s"),
        ({"lanes": {"2": {"speed_limit_kmh": "fast"}}}, "alerts.lanes.2.speed_limit_kmh"),
    ],
)
def test_bad_lane_thresholds_name_the_key(doc, field):
    with pytest.raises(InputError) as err:
        parse_rules(doc)
    assert err.value.field == field


def test_suppressed_type_is_stored_marked_and_never_sent(server_factory, scenarios, tmp_path):
    folder = scenarios["synth"]  # a breakdown on the shoulder and a wrong-way driver
    hook = Receiver(down=False)
    toml = tmp_path / "service.toml"
    toml.write_text(
        f'[sites.s]\nlanes = "{folder / "lanes.geojson"}"\n'
        f'alerts = {{ suppress = [{{ type = "wrong_way", until = "{FUTURE}", reason = "drill" }}] }}\n'
    )
    try:
        srv = server_factory(["--config", str(toml), "--webhook", hook.url])
        c = srv.client()
        got = c.get("/api/v1/sites/s/alert-rules").json()
        assert got["source"] == "config" and got["rules"]["suppress"][0]["reason"] == "drill"
        frames = frames_of(folder)
        post_all(c, "s", frames[:200])
        wait_for(  # processed: the wrong-way driver and the car on the shoulder are events by now
            lambda: (
                {"wrong_way", "standing_shoulder"}
                <= {e["type"] for e in c.get("/api/v1/events").json()["events"]}
            ),
            30,
        )
        # the operator also silences breakdowns from now on, through the API (no restart)
        r = c.put(
            "/api/v1/sites/s/alert-rules",
            json={"rules": {"types": ["accident", "traffic_jam"]}, "note": "night shift"},
        )
        assert r.status_code == 200 and r.json()["version"] == 1
        post_all(c, "s", frames[200:])
        assert c.post("/api/v1/sites/s/end").status_code == 200
        events = c.get("/api/v1/events").json()["events"]
        wrong = [e for e in events if e["type"] == "wrong_way"]
        assert wrong and all(e["alert"]["sent"] is False for e in wrong)
        first = c.get(f"/api/v1/events/{wrong[0]['id']}/history").json()["history"][0]
        assert first["alert"] == {"sent": False, "reason": "drill", "held": True}
        for e in wrong:  # stored, with every version, none delivered anywhere
            assert c.get(f"/api/v1/events/{e['id']}/deliveries").json()["deliveries"] == []
        sent = [e for e in events if e["alert"]["sent"]]
        shoulder = next(e for e in events if e["type"] == "standing_shoulder")
        versions = c.get(f"/api/v1/events/{shoulder['id']}/history").json()["history"]
        assert versions[0]["alert"] == {"sent": True}  # raised before the change: alerted
        assert versions[-1]["alert"]["sent"] is False  # after it: held, still stored
        assert all(not e["alert"]["sent"] for e in events if e["type"] == "breakdown")
        wait_for(lambda: len(hook.got) >= sum(e["version"] for e in sent) - 5, 30)
        hooked = {
            (b["id"], b["version"]) for b in (__import__("orjson").loads(x) for _, x in hook.got)
        }
        assert not any(eid in {e["id"] for e in wrong} for eid, _ in hooked)
        # the history keeps the change; a bad document is a 400 naming the key, nothing stored
        bad = c.put("/api/v1/sites/s/alert-rules", json={"rules": {"types": ["crash"]}})
        assert bad.status_code == 400 and "alerts.types" in bad.json()["error"]
        hist = c.get("/api/v1/sites/s/alert-rules/history").json()["history"]
        assert [h["note"] for h in hist] == ["night shift"]
        assert c.get("/api/v1/sites/s/alert-rules").json()["source"] == "api"
    finally:
        hook.http.shutdown()


def test_a_stop_alerts_when_it_has_stood_its_lanes_time(server_factory, scenarios):
    folder = scenarios["synth"]  # a car broken down on the shoulder for most of the recording
    shoulder = next(ln.lane_id for ln in read_lanes(folder / "lanes.geojson").lanes
                    if ln.kind == "shoulder")  # fmt: skip
    hook = Receiver(down=False)
    try:
        srv = server_factory(["--site", f"s={folder / 'lanes.geojson'}", "--webhook", hook.url])
        c = srv.client()
        rules = {"lanes": {shoulder: {"standing_min_s": 10}}}
        assert c.put("/api/v1/sites/s/alert-rules", json={"rules": rules}).status_code == 200
        post_all(c, "s", frames_of(folder))
        assert c.post("/api/v1/sites/s/end").status_code == 200
        events = c.get("/api/v1/events").json()["events"]
        stop = next(e for e in events if e["type"] == "standing_shoulder")
        hist = c.get(f"/api/v1/events/{stop['id']}/history").json()["history"]
        stood = [h["end_time"] - h["start_time"] for h in hist]
        # the versions before 10 s of standing are held and say why; the first one at 10 s or
        # more alerts, written at the first frame the stop had stood 10 s (10 Hz: within 0.1 s)
        first = next(k for k, v in enumerate(stood) if v >= 10)
        assert all(not h["alert"]["sent"] for h in hist[:first])
        assert hist[0]["alert"]["reason"].startswith(f"lane {shoulder}: stood ")
        assert hist[first]["alert"] == {"sent": True}
        assert 10.0 <= stood[first] <= 10.0 + 0.1 + 1e-6 and hist[first]["change"] == "updated"
        wait_for(lambda: any(orjson.loads(b)["id"] == stop["id"] for _, b in hook.got), 30)
        sent = sorted(orjson.loads(b)["version"] for _, b in hook.got
                      if orjson.loads(b)["id"] == stop["id"])  # fmt: skip
        assert sent[0] == hist[first]["version"]
    finally:
        hook.http.shutdown()
