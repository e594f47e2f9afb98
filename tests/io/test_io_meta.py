"""Scenario meta.json: round trip, validation per key, atomic writes."""

from __future__ import annotations

import orjson
import pytest

from roadwatch.errors import InputError
from roadwatch.io.meta import read_meta, write_meta
from roadwatch.scenario import ScenarioMeta

FULL = {
    "kind": "accident",
    "seed": 7,
    "rate_hz": 10.0,
    "noise": "gaussian_0.3m",
    "duration_s": 600.0,
    "absent_types": ["breakdown", "wrong_way"],
    "counts": {"accident": 1, "vehicles": 412},
}


def test_round_trip(tmp_path):
    meta = ScenarioMeta.from_dict(FULL | {"sumo_version": "1.28.0"})
    path = write_meta(tmp_path / "out" / "meta.json", meta)
    back = read_meta(path)
    assert back == meta
    assert back.counts == {"accident": 1, "vehicles": 412}
    assert back.extra == {"sumo_version": "1.28.0"}
    assert back.absent_types == ("breakdown", "wrong_way")
    assert orjson.loads(path.read_bytes()) == FULL | {"sumo_version": "1.28.0"}
    assert [p.name for p in path.parent.iterdir()] == ["meta.json"]  # no temp file left


def test_minimal_meta_defaults(tmp_path):
    path = tmp_path / "meta.json"
    path.write_bytes(b'{"kind": "recorded", "duration_s": 30}')
    meta = read_meta(path)
    assert (meta.kind, meta.duration_s, meta.seed, meta.rate_hz, meta.noise) == (
        "recorded",
        30.0,
        None,
        None,
        None,
    )
    assert meta.absent_types == () and meta.counts == {}


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"kind": ""}, "kind"),
        ({"kind": 3}, "kind"),
        ({"duration_s": 0}, "duration_s"),
        ({"duration_s": "60"}, "duration_s"),
        ({"duration_s": True}, "duration_s"),
        ({"seed": 1.5}, "seed"),
        ({"rate_hz": -10}, "rate_hz"),
        ({"noise": 0.3}, "noise"),
        ({"absent_types": "accident"}, "absent_types"),
        ({"absent_types": ["accident", "accident"]}, "absent_types"),
        ({"absent_types": [""]}, "absent_types"),
        ({"counts": [1, 2]}, "counts"),
        ({"counts": {"accident": -1}}, "counts"),
        ({"counts": {"accident": 0.5}}, "counts"),
    ],
)
def test_bad_fields_name_file_and_key(tmp_path, change, field):
    path = tmp_path / "meta.json"
    path.write_bytes(orjson.dumps(FULL | change))
    with pytest.raises(InputError) as err:
        read_meta(path)
    assert str(path) in str(err.value) and f"field '{field}'" in str(err.value)
    assert err.value.field == field


@pytest.mark.parametrize("key", ["kind", "duration_s"])
def test_missing_required_key(tmp_path, key):
    path = tmp_path / "meta.json"
    path.write_bytes(orjson.dumps({k: v for k, v in FULL.items() if k != key}))
    with pytest.raises(InputError, match=f"field '{key}'.*missing"):
        read_meta(path)


@pytest.mark.parametrize(
    ("content", "fragment"), [(b"", "not valid JSON"), (b"[1]", "JSON object")]
)
def test_not_an_object(tmp_path, content, fragment):
    path = tmp_path / "meta.json"
    path.write_bytes(content)
    with pytest.raises(InputError, match=fragment):
        read_meta(path)


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="cannot read meta file"):
        read_meta(tmp_path / "nope.json")


def test_constructor_validates():
    with pytest.raises(InputError, match="duration_s"):
        ScenarioMeta(kind="normal", duration_s=float("nan"))
    with pytest.raises(InputError, match="absent_types"):
        ScenarioMeta(kind="normal", duration_s=1.0, absent_types=("a", "a"))


def test_failed_write_keeps_the_old_file(tmp_path, monkeypatch):
    path = write_meta(tmp_path / "meta.json", ScenarioMeta(kind="a", duration_s=1.0))
    before = path.read_bytes()

    def boom(*_a, **_k):
        raise OSError("disk full")

    monkeypatch.setattr("pathlib.Path.write_bytes", boom)
    with pytest.raises(OSError):
        write_meta(path, ScenarioMeta(kind="b", duration_s=2.0))
    monkeypatch.undo()
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["meta.json"]
