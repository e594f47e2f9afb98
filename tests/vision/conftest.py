"""Vision tests: the ``train`` marker (tests that need the optional ultralytics extra); the
``cell_model`` fixture is in the tests' root conftest (the model-scoring tests use it too)."""

from __future__ import annotations

import pytest


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers", "train: needs the optional 'train' extra (ultralytics, torch)"
    )
