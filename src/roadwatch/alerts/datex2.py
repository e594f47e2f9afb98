"""DATEX II v3 (CEN/TS 16157) SituationPublication of the open situations: one ``situation``
per announced event (:func:`roadwatch.alerts.mapping.announced`) that has a WGS84 position, with
one ``situationRecord`` (id = event id, version = event version) located by a PointLocation.

Record types: accident -> ``Accident`` (``accidentType`` accident, multipleVehicleAccident with
more than two vehicles; ``totalNumberOfVehiclesInvolved``); breakdown -> ``VehicleObstruction``
brokenDownVehicle; standing vehicles -> ``VehicleObstruction`` vehicleStuck (damagedVehicle after
an accident); wrong way -> ``VehicleObstruction`` vehicleOnWrongCarriageway; traffic jam ->
``AbnormalTraffic`` stationaryTraffic with ``numberOfVehiclesWaiting`` (the queue's
vehicles waiting, else the vehicles counted) and ``queueLength``, located at the queue's
current tail (``tail_position``) where it has one. Other types (near miss,
speeding, pedestrian) are not situations of this publication.
"""

from __future__ import annotations

import datetime as dt
from typing import Any
from xml.etree import ElementTree as ET

from roadwatch.alerts.mapping import announced

NS = {
    "d2": "http://datex2.eu/schema/3/d2Payload",
    "sit": "http://datex2.eu/schema/3/situation",
    "com": "http://datex2.eu/schema/3/common",
    "loc": "http://datex2.eu/schema/3/locationReferencing",
    "xsi": "http://www.w3.org/2001/XMLSchema-instance",
}
for _p, _u in NS.items():
    ET.register_namespace(_p, _u)


def _q(tag: str) -> str:
    p, _, name = tag.partition(":")
    return f"{{{NS[p]}}}{name}"


def _sub(parent: ET.Element, tag: str, text: str | None = None, **attrs: str) -> ET.Element:
    el = ET.SubElement(parent, _q(tag), {(_q(k) if ":" in k else k): v for k, v in attrs.items()})
    if text is not None:
        el.text = text
    return el


def record_type(ev: dict[str, Any]) -> tuple[str, str, str] | None:
    """(xsi:type, type element, value) of an event's record, or None."""
    typ, det = ev["type"], ev.get("details") or {}
    if typ == "accident":
        kind = "multipleVehicleAccident" if len(ev["track_ids"]) > 2 else "accident"
        return "sit:Accident", "sit:accidentType", kind
    if typ == "breakdown":
        return "sit:VehicleObstruction", "sit:vehicleObstructionType", "brokenDownVehicle"
    if typ in ("standing_vehicle", "standing_shoulder"):
        kind = "damagedVehicle" if det.get("cause") == "accident" else "vehicleStuck"
        return "sit:VehicleObstruction", "sit:vehicleObstructionType", kind
    if typ == "wrong_way":
        return "sit:VehicleObstruction", "sit:vehicleObstructionType", "vehicleOnWrongCarriageway"
    if typ == "traffic_jam":
        return "sit:AbnormalTraffic", "sit:abnormalTrafficType", "stationaryTraffic"
    return None


def situation_publication(
    events: list[dict[str, Any]],
    *,
    now: dt.datetime | None = None,
    country: str = "de",
    national_id: str = "roadwatch",
) -> bytes:
    """The XML document (UTF-8) of the open situations among ``events`` (API events)."""
    now = now or dt.datetime.now(dt.UTC)
    root = ET.Element(
        _q("d2:payload"),
        {_q("xsi:type"): "sit:SituationPublication", "lang": "en", "modelBaseVersion": "3"},
    )
    _sub(root, "com:publicationTime", now.isoformat(timespec="seconds").replace("+00:00", "Z"))
    creator = _sub(root, "com:publicationCreator")
    _sub(creator, "com:country", country)
    _sub(creator, "com:nationalIdentifier", national_id)
    for ev in events:
        kind = record_type(ev)
        pos = ev.get("position")
        if ev["type"] == "traffic_jam" and ev.get("tail_position") is not None:
            pos = ev["tail_position"]  # a queue is located at its tail, the dangerous end
        if kind is None or pos is None or not announced(ev):
            continue
        created = ev.get("created_at", ev["updated_at"])
        sit = _sub(root, "sit:situation", id=f"roadwatch-{ev['id']}")
        head = _sub(sit, "sit:headerInformation")
        _sub(head, "com:informationStatus", "real")
        rec = _sub(
            sit,
            "sit:situationRecord",
            id=ev["id"],
            version=str(ev["version"]),
            **{"xsi:type": kind[0]},
        )
        _sub(rec, "sit:situationRecordCreationTime", created)
        _sub(rec, "sit:situationRecordObservationTime", ev["updated_at"])
        _sub(rec, "sit:situationRecordVersionTime", ev["updated_at"])
        _sub(rec, "sit:probabilityOfOccurrence", "certain")
        validity = _sub(rec, "sit:validity")
        _sub(validity, "com:validityStatus", "active")
        spec = _sub(validity, "com:validityTimeSpecification")
        _sub(spec, "com:overallStartTime", created)
        locref = _sub(rec, "sit:locationReference", **{"xsi:type": "loc:PointLocation"})
        coords = _sub(_sub(locref, "loc:pointByCoordinates"), "loc:pointCoordinates")
        _sub(coords, "loc:latitude", f"{pos['lat']:.7f}")
        _sub(coords, "loc:longitude", f"{pos['lon']:.7f}")
        _sub(rec, kind[1], kind[2])
        if ev["type"] == "accident":
            _sub(rec, "sit:totalNumberOfVehiclesInvolved", str(len(ev["track_ids"])))
        det = ev.get("details") or {}
        if ev["type"] == "traffic_jam":
            waiting = det.get("vehicles_waiting") or det.get("vehicles")
            if waiting is not None:
                _sub(rec, "sit:numberOfVehiclesWaiting", str(int(waiting)))
            if det.get("queue_length_m") is not None:
                _sub(rec, "sit:queueLength", str(round(float(det["queue_length_m"]))))
    return ET.tostring(root, encoding="utf-8", xml_declaration=True)
