"""Fixtures of the service tests (helpers in :mod:`service_helpers`)."""

from __future__ import annotations

import uuid
from pathlib import Path

import pytest
from service_helpers import Server, synthetic_scenario

from roadwatch.service.replay import DEMO_DIR


@pytest.fixture
def server_factory(tmp_path: Path):
    """``make(args, env=None, data=None) -> Server`` (started); all are killed at the end."""
    made: list[Server] = []

    def make(args: list[str], env: dict[str, str] | None = None, data: Path | None = None):
        srv = Server(data or tmp_path / "data", args, env)
        made.append(srv)
        return srv.start()

    yield make
    for srv in made:
        srv.stop()


@pytest.fixture(scope="session")
def scenarios(tmp_path_factory) -> dict[str, Path]:
    """Scenario folders by site id: ``demo`` (bundled) and ``synth``."""
    return {
        "demo": DEMO_DIR,
        "synth": synthetic_scenario(tmp_path_factory.mktemp("synth")),
    }


PG = "postgresql://127.0.0.1:5432/test"


@pytest.fixture
def pg_url():
    """``(url, connection, schema)``: a schema of its own on the real PostgreSQL (127.0.0.1:5432
    db ``test``), dropped at the end; skips when no server answers."""
    psycopg = pytest.importorskip("psycopg")
    try:
        conn = psycopg.connect(PG, autocommit=True, connect_timeout=3)
    except psycopg.OperationalError as err:
        pytest.skip(f"no PostgreSQL on 127.0.0.1:5432 db test ({err})")
    schema = f"rwtest_{uuid.uuid4().hex[:12]}"
    conn.execute(f"CREATE SCHEMA {schema}")
    try:
        yield f"{PG}?options=-csearch_path%3D{schema}", conn, schema
    finally:
        conn.execute(f"DROP SCHEMA {schema} CASCADE")
        conn.close()
