"""The service's TOML: keys checked by type and range, each error naming its key."""

from __future__ import annotations

from pathlib import Path

import pytest

from roadwatch.errors import InputError
from roadwatch.service.settings import load_service_toml


def _toml(tmp_path: Path, service: str) -> Path:
    path = tmp_path / "service.toml"
    path.write_text(f"[service]\n{service}\n")
    return path


def test_verifier_keys_are_read(tmp_path: Path) -> None:
    svc, sites = load_service_toml(
        _toml(tmp_path, "verify_workers = 2\nverdict_after_s = 0.5"), None
    )
    assert svc == {"verify_workers": 2, "verdict_after_s": 0.5}
    assert sites == []


@pytest.mark.parametrize(
    ("line", "field", "message"),
    [
        ("verify_workers = 0", "service.verify_workers", "at least 1"),
        ("verify_workers = 1.5", "service.verify_workers", "expected int"),
        ("verdict_after_s = -1.0", "service.verdict_after_s", "at least 0.0"),
        ("verdict_after_s = nan", "service.verdict_after_s", "at least 0.0"),
        ("verdict_after_s = true", "service.verdict_after_s", "expected float"),
        ("no_such_key = 1", "service.no_such_key", "unknown"),
    ],
)
def test_bad_service_keys_are_named(tmp_path: Path, line: str, field: str, message: str) -> None:
    with pytest.raises(InputError, match=message) as err:
        load_service_toml(_toml(tmp_path, line), None)
    assert err.value.field == field
