"""Tokens and roles (contract section 5): ``ROADWATCH_INGEST_TOKEN`` may post frames,
``ROADWATCH_OPERATOR_TOKEN`` may read events and change their state.

Every request but health and the dashboard's static files carries ``Authorization: Bearer
<token>``: a missing or unknown token is 401, a token of the other role 403. Tokens are
compared in constant time (:func:`hmac.compare_digest`) and never logged. With no token set the
service is open — on a loopback address only; :func:`check_bind` refuses any other host then.
"""

from __future__ import annotations

import hmac
import ipaddress
import os
from collections.abc import Mapping
from dataclasses import dataclass

from roadwatch.errors import InputError

ROLES = ("ingest", "operator")
ENV = {"ingest": "ROADWATCH_INGEST_TOKEN", "operator": "ROADWATCH_OPERATOR_TOKEN"}
WEBHOOK_SECRET_ENV = "ROADWATCH_WEBHOOK_SECRET"


@dataclass(frozen=True)
class Tokens:
    """The token of each role (None: unset). ``open``: no token at all is set."""

    ingest: str | None
    operator: str | None

    @classmethod
    def from_env(cls, env: Mapping[str, str] | None = None) -> Tokens:
        env = os.environ if env is None else env
        return cls(*(env.get(ENV[r]) or None for r in ROLES))

    @property
    def open(self) -> bool:
        return self.ingest is None and self.operator is None

    def check(self, authorization: str | None, role: str) -> int | None:
        """None when the request may act in ``role``, else the HTTP status (401 or 403)."""
        if self.open:
            return None
        scheme, _, given = (authorization or "").partition(" ")
        if scheme.lower() != "bearer" or not given:
            return 401
        given_b = given.strip().encode()
        match = {
            r: tok is not None and hmac.compare_digest(given_b, tok.encode())
            for r, tok in (("ingest", self.ingest), ("operator", self.operator))
        }
        if match[role]:
            return None
        return 403 if any(match.values()) else 401


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def check_bind(host: str, tokens: Tokens) -> None:
    """Refuse to serve an open (token-less) service on anything but loopback."""
    if not is_loopback(host) and (tokens.ingest is None or tokens.operator is None):
        raise InputError(
            f"refusing to bind {host} without tokens: set {ENV['ingest']} and "
            f"{ENV['operator']} (or bind 127.0.0.1)",
            field="--host",
        )
