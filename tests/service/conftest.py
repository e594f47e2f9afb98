"""Fixtures of the service tests (helpers in :mod:`service_helpers`)."""

from __future__ import annotations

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
