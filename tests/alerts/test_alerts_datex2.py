"""DATEX II v3 SituationPublication: root, namespaces, element order of a record (as the XSD
sequences in alerts.md), record types, and which events are open situations."""

from __future__ import annotations

import datetime as dt
from xml.etree import ElementTree as ET

import pytest

from roadwatch.alerts.datex2 import NS, situation_publication

ORDER = [
    "situationRecordCreationTime",
    "situationRecordObservationTime",
    "situationRecordVersionTime",
    "probabilityOfOccurrence",
    "validity",
    "locationReference",
]
XSI = "{http://www.w3.org/2001/XMLSchema-instance}type"


def ev(id: str, typ: str, **kw) -> dict:
    out = {
        "id": id,
        "version": 3,
        "type": typ,
        "track_ids": ["1", "2"],
        "status": "confirmed",
        "active": True,
        "created_at": "2026-01-01T00:00:00.000Z",
        "updated_at": "2026-01-01T00:01:00.000Z",
        "position": {"lat": 48.25, "lon": 11.5},
        "details": {},
    }
    out.update(kw)
    return out


def parse(events: list[dict]) -> ET.Element:
    when = dt.datetime(2026, 1, 1, 0, 2, tzinfo=dt.UTC)
    return ET.fromstring(situation_publication(events, now=when))


def local(el: ET.Element) -> str:
    return el.tag.split("}")[1]


def test_root_and_publication():
    root = parse([])
    assert root.tag == f"{{{NS['d2']}}}payload"
    assert root.get(XSI) == "sit:SituationPublication"
    assert root.get("modelBaseVersion") == "3" and root.get("lang") == "en"
    assert [local(c) for c in root] == ["publicationTime", "publicationCreator"]
    assert root[0].text == "2026-01-01T00:02:00Z"


def test_accident_record_in_schema_order():
    root = parse([ev("e1", "accident", track_ids=["1", "2", "3"])])
    (sit,) = root.findall(f"{{{NS['sit']}}}situation")
    assert sit.get("id") == "roadwatch-e1"
    rec = sit.find(f"{{{NS['sit']}}}situationRecord")
    assert rec.get("id") == "e1" and rec.get("version") == "3"
    assert rec.get(XSI) == "sit:Accident"
    names = [local(c) for c in rec]
    assert names[: len(ORDER)] == ORDER
    assert names[len(ORDER) :] == ["accidentType", "totalNumberOfVehiclesInvolved"]
    assert rec.find(f"{{{NS['sit']}}}accidentType").text == "multipleVehicleAccident"
    lat = rec.find(f".//{{{NS['loc']}}}latitude").text
    assert float(lat) == 48.25


@pytest.mark.parametrize(
    ("typ", "details", "xsi", "value"),
    [
        ("breakdown", {}, "sit:VehicleObstruction", "brokenDownVehicle"),
        ("wrong_way", {}, "sit:VehicleObstruction", "vehicleOnWrongCarriageway"),
        ("standing_vehicle", {"cause": "accident"}, "sit:VehicleObstruction", "damagedVehicle"),
        ("traffic_jam", {"vehicles": 12}, "sit:AbnormalTraffic", "stationaryTraffic"),
    ],
)
def test_record_types(typ, details, xsi, value):
    rec = parse([ev("e", typ, details=details)]).find(f".//{{{NS['sit']}}}situationRecord")
    assert rec.get(XSI) == xsi
    assert rec[len(ORDER)].text == value
    if typ == "traffic_jam":
        assert rec[len(ORDER) + 1].text == "12"


def test_only_open_announced_situations():
    events = [
        ev("ok", "breakdown"),
        ev("cand", "accident", status="candidate"),
        ev("ended", "accident", active=False),
        ev("false", "accident", operator={"state": "false_alarm"}),
        ev("nopos", "accident", position=None),
        ev("speed", "speeding"),
    ]
    ids = [s.get("id") for s in parse(events).findall(f"{{{NS['sit']}}}situation")]
    assert ids == ["roadwatch-ok"]


def test_a_queue_is_located_at_its_tail_with_vehicles_waiting_and_length():
    tail = {"lat": 48.1000001, "lon": 11.2000002}
    details = {"vehicles": 30, "vehicles_waiting": 14, "queue_length_m": 98.6}
    rec = parse([ev("q", "traffic_jam", details=details, tail_position=tail)]).find(
        f".//{{{NS['sit']}}}situationRecord"
    )
    lat = rec.find(f".//{{{NS['loc']}}}latitude").text
    lon = rec.find(f".//{{{NS['loc']}}}longitude").text
    assert (lat, lon) == ("48.1000001", "11.2000002")
    # stationaryTraffic, then the vehicles waiting (not all counted), then the length (m)
    assert [local(e) for e in rec[len(ORDER) :]] == [
        "abnormalTrafficType",
        "numberOfVehiclesWaiting",
        "queueLength",
    ]
    assert [e.text for e in rec[len(ORDER) :]] == ["stationaryTraffic", "14", "99"]
