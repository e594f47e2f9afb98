"""Shared fixtures: paths to the real data in ../shared/data (tests skip only when it is absent)."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"


@pytest.fixture
def shared_data() -> Path:
    """The folder of real recordings beside the checkout; skips the test when it is absent."""
    if not SHARED.is_dir():
        pytest.skip("../shared/data is absent")
    return SHARED


@pytest.fixture
def cli():
    """Run ``roadwatch ARGS…`` in-process; returns the click result (exit_code, stdout, stderr)."""
    from typer.testing import CliRunner

    from roadwatch.cli.main import app

    runner = CliRunner()

    def run(*args: object):
        return runner.invoke(app, [str(a) for a in args])

    return run
