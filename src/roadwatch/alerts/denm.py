"""ETSI ITS DENM (EN 302 637-3 / TS 103 831) as the JSON of the open-source Orange its-client
(envelope schema 2.3.0, snake_case ASN.1 names), one message per change of an announced event.

* One action id per incident: ``originating_station_id`` the service's station id,
  ``sequence_number`` derived from the event id (its first 4 hex digits, 0..65535), kept for
  every update and the cancellation.
* Times are TimestampIts as the CDD defines them: TAI milliseconds since 2004-01-01T00:00:00,
  i.e. Unix ms - 1 072 915 200 000 + :data:`TAI_MINUS_UTC_SINCE_2004_MS` (5 leap seconds since
  2004). ``detection_time`` is when the service first stored the event (``created_at``, the
  same on every update), ``reference_time`` this version (``updated_at``).
* Cause codes: see :data:`CAUSES` (a jam with a queue is a dangerous end of queue, 27, at its
  current tail, ``tail_position``; each update of the jam moves it); a station type of 15 (roadside unit); awareness distance
  1 km, traffic direction upstream (the traffic approaching the incident), validity 600 s.
* A confirmed event that ended (or that an operator closed or marked false) gives a release-2
  cancellation: the management container with ``termination`` 0 (isCancellation) and no
  situation. Candidates, withdrawn events and speeding give no DENM.
"""

from __future__ import annotations

import datetime as dt
from typing import Any

from roadwatch.alerts.mapping import announced, over

ITS_EPOCH_UNIX_MS = 1_072_915_200_000
TAI_MINUS_UTC_SINCE_2004_MS = 5_000
STATION_TYPE_RSU = 15
AWARENESS_1000M = 4
DIRECTION_UPSTREAM = 1
VALIDITY_S = 600
ENVELOPE_VERSION = "2.3.0"
PROTOCOL_VERSION = 2
#: Altitude "unavailable" (0.01 m units) and an unknown confidence (cm).
ALTITUDE_UNAVAILABLE = 800001
CONFIDENCE_UNAVAILABLE = 4095


def _cause(ev: dict[str, Any]) -> tuple[int, int] | None:
    """(causeCode, subCauseCode) of an event, or None for types without a DENM."""
    typ, det = ev["type"], ev.get("details") or {}
    if typ == "accident":
        return 2, 1 if len(ev["track_ids"]) > 2 else 0  # multi-vehicle accident
    if typ == "wrong_way":
        return 14, 2  # wrongWayDriving / wrong direction
    if typ == "breakdown":
        return 91, 0  # vehicleBreakdown
    if typ == "standing_vehicle":
        return 94, {"accident": 3, "breakdown": 2}.get(str(det.get("cause")), 0)
    if typ == "standing_shoulder":
        return 94, 0  # stationaryVehicle
    if typ == "traffic_jam":
        # a queue with a tail (tail_position): dangerousEndOfQueue, announced at the tail
        return (27, 0) if ev.get("tail_position") is not None else (1, 0)  # else trafficCondition
    if typ == "near_miss":
        return 97, 0  # collisionRisk
    if typ == "pedestrian_on_road":
        return 12, 0  # humanPresenceOnTheRoad
    return None


#: The event types that give a DENM, with their (cause, subcause) when no detail refines it.
CAUSES = {
    t: _cause({"type": t, "track_ids": []})
    for t in (
        "accident",
        "wrong_way",
        "breakdown",
        "standing_vehicle",
        "standing_shoulder",
        "traffic_jam",
        "near_miss",
        "pedestrian_on_road",
    )
}


def its_ms(iso: str) -> int:
    """TimestampIts (TAI ms since 2004) of an ISO 8601 UTC time."""
    when = dt.datetime.fromisoformat(iso.replace("Z", "+00:00"))
    return round(when.timestamp() * 1000) - ITS_EPOCH_UNIX_MS + TAI_MINUS_UTC_SINCE_2004_MS


def sequence_number(event_id: str) -> int:
    """The action id's sequence number of an incident (0..65535, from its id)."""
    return int(event_id[:4], 16) if len(event_id) >= 4 else sum(map(ord, event_id)) % 65536


def denm_message(ev: dict[str, Any], *, station_id: int) -> dict[str, Any] | None:
    """The its-client DENM of one event version, or None when this version sends none."""
    cause = _cause(ev)
    pos = ev.get("tail_position") if ev["type"] == "traffic_jam" else None
    pos = pos or ev.get("position")
    if cause is None or pos is None or not (announced(ev) or over(ev)):
        return None
    ref = ev["updated_at"]
    management: dict[str, Any] = {
        "action_id": {
            "originating_station_id": station_id,
            "sequence_number": sequence_number(ev["id"]),
        },
        "detection_time": its_ms(ev.get("created_at", ref)),
        "reference_time": its_ms(ref),
        "event_position": {
            "latitude": round(pos["lat"] * 1e7),
            "longitude": round(pos["lon"] * 1e7),
            "altitude": ALTITUDE_UNAVAILABLE,
            "position_confidence_ellipse": {
                "semi_major_confidence": CONFIDENCE_UNAVAILABLE,
                "semi_minor_confidence": CONFIDENCE_UNAVAILABLE,
                "semi_major_orientation": 3601,
            },
        },
        "awareness_distance": AWARENESS_1000M,
        "traffic_direction": DIRECTION_UPSTREAM,
        "validity_duration": VALIDITY_S,
        "station_type": STATION_TYPE_RSU,
    }
    message: dict[str, Any] = {
        "protocol_version": PROTOCOL_VERSION,
        "station_id": station_id,
        "management": management,
    }
    if over(ev):
        management["termination"] = 0  # isCancellation: we end our own event
    else:
        conf = ev.get("confidence")
        quality = 0 if conf is None else max(1, min(7, round(conf * 7)))
        message["situation"] = {
            "information_quality": quality,
            "event_type": {"cause": cause[0], "subcause": cause[1]},
        }
    return {
        "message_type": "denm",
        "source_uuid": f"roadwatch-{station_id}",
        "timestamp": round(
            dt.datetime.fromisoformat(ref.replace("Z", "+00:00")).timestamp() * 1000
        ),
        "version": ENVELOPE_VERSION,
        "message": message,
    }
