"""Detector config: presets, partial files over a base, and clear errors for bad keys."""

from __future__ import annotations

import dataclasses

import pytest

from roadwatch.config import PRESETS, Config, load_config
from roadwatch.errors import InputError


@pytest.mark.parametrize("name", PRESETS)
def test_presets_load_completely(name):
    cfg = load_config(name)
    assert isinstance(cfg, Config) and cfg.name == name
    for f in dataclasses.fields(cfg):
        if f.name != "name":
            assert dataclasses.is_dataclass(getattr(cfg, f.name))


def test_paper_thresholds():
    a = load_config("paper").accident
    assert (a.min_speed_kmh, a.min_gap_m, a.closing_divisor_kmh, a.ttc_s) == (15.0, 0.1, 30.0, 0.1)
    assert a.require_evidence is False
    p = load_config("paper")
    assert p.standing.speed_mps == 0.04 and p.standing.min_s == 1.0
    assert p.breakdown.min_s == 30.0 and p.breakdown.jam_speed_kmh == 20.0
    assert p.speeding.limit_kmh == 130.0


def test_file_overrides_base_preset(tmp_path):
    f = tmp_path / "mine.toml"
    f.write_text('base = "paper"\n[accident]\nttc_s = 0.25\n')
    cfg = load_config(f)
    paper = load_config("paper")
    assert cfg.accident.ttc_s == 0.25
    assert cfg.accident.min_gap_m == paper.accident.min_gap_m
    assert cfg.standing == paper.standing


def test_default_base_and_int_for_float(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text("[standing]\nmin_s = 3\n")
    cfg = load_config(str(f))
    assert cfg.standing.min_s == 3.0 and isinstance(cfg.standing.min_s, float)
    assert cfg.accident == load_config("default").accident


@pytest.mark.parametrize(
    ("text", "field", "words"),
    [
        ("[accident]\nttc_seconds = 1.0\n", "accident.ttc_seconds", "unknown key"),
        ("[accident]\nttc_s = 'fast'\n", "accident.ttc_s", "expected a number"),
        ("[accident]\nenabled = 1\n", "accident.enabled", "true or false"),
        ("[accident]\nmin_speed_mps = 4.0\n", "accident.min_speed_mps", "wrong unit"),
        ("[kinematics]\nmax_samples = 2.5\n", "kinematics.max_samples", "integer"),
        ("[kinematics]\nmax_samples = 1\n", "kinematics.max_samples", "at least 2"),
        ("[standing]\nmin_s = -1\n", "standing.min_s", ">= 0"),
        ("[accident]\nconfidence = 1.5\n", "accident.confidence", "0..1"),
        ("[acident]\nttc_s = 1.0\n", "acident", "unknown section"),
        ("accident = 3\n", "accident", "expected a table"),
        ('base = "fast"\n', "base", "base must be one of"),
    ],
)
def test_bad_keys_name_file_and_key(tmp_path, text, field, words):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(InputError) as err:
        load_config(f)
    assert err.value.field == field
    assert str(f) in str(err.value)
    assert words in str(err.value)


def test_not_toml_and_missing_file(tmp_path):
    f = tmp_path / "broken.toml"
    f.write_text("[accident\n")
    with pytest.raises(InputError, match="not valid TOML"):
        load_config(f)
    with pytest.raises(InputError, match="not a preset"):
        load_config(tmp_path / "nope.toml")


def test_with_changes_validates():
    cfg = load_config("default")
    c2 = cfg.with_(accident={"ttc_s": 0.35})
    assert c2.accident.ttc_s == 0.35
    assert cfg.accident.ttc_s == load_config("default").accident.ttc_s != 0.35
    with pytest.raises(InputError):
        cfg.with_(accident={"ttc_s": "x"})
    with pytest.raises(InputError):
        cfg.with_(nonsense={"a": 1})
