"""Which events are alerts, and when an alert is over: shared by DENM and DATEX II.

An event is *announced* while it is confirmed, active and neither closed nor marked a false
alarm by an operator; a confirmed event that ended, or that an operator closed or marked false,
is *over* (DENM sends a cancellation; DATEX II drops it from the open situations). Candidates
and withdrawn events are never announced: a false alarm the detector dismissed reaches nobody.
"""

from __future__ import annotations

from typing import Any

OPERATOR_ENDS = ("closed", "false_alarm")


def announced(ev: dict[str, Any]) -> bool:
    op = (ev.get("operator") or {}).get("state")
    return ev.get("status") == "confirmed" and bool(ev.get("active")) and op not in OPERATOR_ENDS


def over(ev: dict[str, Any]) -> bool:
    return ev.get("status") == "confirmed" and not announced(ev)
