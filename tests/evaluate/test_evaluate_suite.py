"""The accuracy suite: spec enumeration, cache keys, pooled breakdowns on hand-made outcomes, the
targets, and one tiny end-to-end run in SUMO (skipped without ``roadwatch[sim]``)."""

from __future__ import annotations

import dataclasses
import re

import pytest

from roadwatch.errors import InputError
from roadwatch.evaluate.suite import (
    ACCURACY_TARGETS,
    DEFAULT_SPEC,
    PAPER_RESULTS,
    QUICK_SPEC,
    SIM_KINDS,
    SIM_NOISE_LEVELS,
    SIM_RATES_HZ,
    ScenarioKey,
    ScenarioOutcome,
    SuiteSpec,
    check_targets,
    get_spec,
    summarize,
)
from roadwatch.events import Event
from roadwatch.io.scenario_dir import SCENARIO_FILES, read_scenario_dir
from roadwatch.runners.suite import (
    cache_digest,
    cache_entry,
    default_cache_dir,
    resolve_configs,
    run_suite,
    sim_fingerprint,
)
from roadwatch.sim.run import sumo_available

# ---------------------------------------------------------------- spec


def test_spec_enumerates_the_grid_in_order() -> None:
    spec = SuiteSpec("t", ("jam", "rear_end"), (2, 5), ("heavy",), (25, 10), 45)
    keys = spec.keys()
    assert len(spec) == 8 == len(keys)
    assert keys[0] == ScenarioKey("jam", 2, "heavy", 25, 45.0)
    assert keys[1] == ScenarioKey("jam", 2, "heavy", 10, 45.0)
    assert keys[2] == ScenarioKey("jam", 5, "heavy", 25, 45.0)
    assert keys[-1] == ScenarioKey("rear_end", 5, "heavy", 10, 45.0)
    assert len(set(keys)) == 8
    assert spec.recorded_s == 8 * 45.0
    assert keys[0].name == "jam-s2-heavy-25hz-45s"
    assert spec.to_dict()["n_scenarios"] == 8


def test_named_specs() -> None:
    assert get_spec("default") is DEFAULT_SPEC
    assert get_spec("quick") is QUICK_SPEC
    # every kind but the on-ramp ones, which make the merge suite
    assert set(DEFAULT_SPEC.kinds) == set(SIM_KINDS) - {"on_ramp", "breakdown_ramp"}
    merge = get_spec("merge")
    assert set(merge.kinds) == {"on_ramp", "breakdown_ramp"}
    assert merge.roads == ("straight", "curved") and len(merge) == 2 * 2 * 3 * 2 * 2
    assert set(DEFAULT_SPEC.noises) == {"clean", "moderate", "heavy"}
    assert set(DEFAULT_SPEC.rates_hz) == {10, 25}
    assert len(DEFAULT_SPEC) == 11 * len(DEFAULT_SPEC.seeds) * 3 * 2
    assert DEFAULT_SPEC.roads == ("straight",)
    assert len(QUICK_SPEC) < len(DEFAULT_SPEC)
    with pytest.raises(InputError, match="unknown suite"):
        get_spec("huge")


def test_core_constants_match_the_simulator() -> None:
    """The kinds, roads, rates and lengths are one definition (roadwatch.scenario); the noise
    levels are the simulator's parameter table, named the same, mildest first."""
    from roadwatch.sim import export
    from roadwatch.sim.noise import NOISE_LEVELS

    assert tuple(NOISE_LEVELS) == SIM_NOISE_LEVELS
    from roadwatch.sim.simulate import REQUIRED_TYPES

    assert SIM_RATES_HZ == (10, 25) and len(SIM_KINDS) == 13
    assert set(SIM_KINDS) <= set(REQUIRED_TYPES)  # the simulator stages every kind
    assert SCENARIO_FILES == (
        export.TRACKS_FILE,
        export.LANES_FILE,
        export.TRUTH_FILE,
        export.META_FILE,
    )


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"kinds": ("rear_end", "crash")}, "unknown kinds"),
        ({"noises": ("foggy",)}, "unknown noises"),
        ({"rates_hz": (30,)}, "unknown rates_hz"),
        ({"seeds": (1, 1)}, "duplicate seeds"),
        ({"seeds": (-1,)}, "bad seed"),
        ({"seeds": ()}, "no seeds"),
        ({"duration_s": 10.0}, "outside"),
        ({"duration_s": float("nan")}, "outside"),
    ],
)
def test_spec_rejects_bad_values(change: dict, message: str) -> None:
    with pytest.raises(InputError, match=message):
        dataclasses.replace(QUICK_SPEC, **change)


# ---------------------------------------------------------------- cache keys

KEY = ScenarioKey("rear_end", 1, "moderate", 10, 60.0)


def test_cache_digest_is_stable_and_covers_every_field(tmp_path) -> None:
    d = cache_digest(KEY, "fp")
    assert re.fullmatch(r"[0-9a-f]{64}", d)
    assert cache_digest(ScenarioKey("rear_end", 1, "moderate", 10, 60.0), "fp") == d
    changed = [
        dataclasses.replace(KEY, kind="jam"),
        dataclasses.replace(KEY, seed=2),
        dataclasses.replace(KEY, noise="heavy"),
        dataclasses.replace(KEY, rate_hz=25),
        dataclasses.replace(KEY, duration_s=61.0),
    ]
    digests = {cache_digest(k, "fp") for k in changed} | {cache_digest(KEY, "other"), d}
    assert len(digests) == 7
    entry = cache_entry(tmp_path, KEY, "fp")
    assert entry.parent == tmp_path
    assert entry.name == f"rear_end-s1-moderate-10hz-60s-{d[:12]}"


def test_sim_fingerprint_is_deterministic() -> None:
    first = sim_fingerprint()
    sim_fingerprint.cache_clear()
    assert sim_fingerprint() == first
    assert re.fullmatch(r"[0-9a-f]{64}", first)


def test_default_cache_dir_honours_xdg(monkeypatch, tmp_path) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert default_cache_dir() == tmp_path / "roadwatch" / "suite"


def test_resolve_configs_rejects_duplicates() -> None:
    assert list(resolve_configs(["default", "paper"])) == ["default", "paper"]
    with pytest.raises(InputError, match="twice"):
        resolve_configs(["paper", "paper"])
    with pytest.raises(InputError, match="no detector"):
        resolve_configs([])


def test_read_scenario_dir_names_the_missing_file(tmp_path) -> None:
    with pytest.raises(InputError, match=r"tracks\.parquet"):
        read_scenario_dir(tmp_path)


# ---------------------------------------------------------------- pooled breakdowns

DUR = 90.0


def ev(t: float, x: float = 100.0, kind: str = "accident", delay: float = 0.0, **kw) -> Event:
    return Event(
        type=kind,
        track_ids=kw.pop("ids", ("1",)),
        start_time=t,
        end_time=t + 10.0,
        x=x,
        y=0.0,
        detected_time=t + delay,
        **kw,
    )


def outcome(kind, seed, noise, hz, pred, truth, absent=(), detect_s=0.0, rows=0):
    key = ScenarioKey(kind, seed, noise, hz, DUR)
    return ScenarioOutcome(key, tuple(pred), tuple(truth), tuple(absent), detect_s, rows)


@pytest.fixture
def outcomes() -> list[ScenarioOutcome]:
    quiet = ("accident", "breakdown")
    return [
        # clean 10 Hz: accident found 0.5 s after impact
        outcome(
            "rear_end", 1, "clean", 10, [ev(20.0, delay=0.5)], [ev(20.0)], detect_s=1.0, rows=100
        ),
        # heavy 10 Hz: a prediction 500 m and 40 s away: one FP and one FN
        outcome(
            "rear_end",
            1,
            "heavy",
            10,
            [ev(70.0, x=600.0, ids=("9",))],
            [ev(30.0)],
            detect_s=2.0,
            rows=200,
        ),
        # clean 25 Hz: found 1.5 s late
        outcome("rear_end", 1, "clean", 25, [ev(10.0, delay=1.5)], [ev(10.0)], detect_s=0.5),
        # jam, heavy 25 Hz: an accident, a breakdown candidate (both false) and a withdrawn one
        outcome(
            "jam",
            1,
            "heavy",
            25,
            [
                ev(40.0),
                ev(50.0, kind="breakdown", status="candidate"),
                ev(60.0, status="withdrawn"),
            ],
            [],
            absent=quiet,
        ),
        # normal, clean 10 Hz: quiet
        outcome("normal", 1, "clean", 10, [], [], absent=quiet),
    ]


def test_pooled_counts_and_rates(outcomes) -> None:
    rep = summarize(outcomes, label="x")
    assert rep.label == "x" and rep.n_scenarios == 5
    a = rep.accident()
    # TP: clean 10 Hz, clean 25 Hz; FP: the heavy stray one and the jam one; FN: heavy's truth
    assert (a.tp, a.fp, a.fn) == (2, 2, 1)
    assert a.precision == pytest.approx(0.5)
    assert a.recall == pytest.approx(2 / 3)
    assert a.f1 == pytest.approx(4 / 7)
    assert a.mean_delay_s == pytest.approx(1.0)
    assert a.max_delay_s == pytest.approx(1.5)
    # 5 x 90 s = 0.125 h; 2 accident FPs -> 16 per hour
    assert rep.overall.duration_s == pytest.approx(450.0)
    assert a.false_alarms_per_hour == pytest.approx(16.0)
    assert rep.accident_counts == {
        "rear_end-s1-clean-10hz-90s": (1, 0, 0),
        "rear_end-s1-heavy-10hz-90s": (0, 1, 1),
        "rear_end-s1-clean-25hz-90s": (1, 0, 0),
        "jam-s1-heavy-25hz-90s": (0, 1, 0),
        "normal-s1-clean-10hz-90s": (0, 0, 0),
    }
    assert list(rep.accident_errors()) == ["rear_end-s1-heavy-10hz-90s", "jam-s1-heavy-25hz-90s"]
    assert rep.detect_s == pytest.approx(3.5)
    assert rep.n_detections == 300


def test_breakdown_by_noise_rate_kind(outcomes) -> None:
    rep = summarize(outcomes)
    assert list(rep.by_noise) == ["clean", "heavy"]
    clean, heavy = rep.accident("clean"), rep.accident("heavy")
    assert (clean.tp, clean.fp, clean.fn) == (2, 0, 0)
    assert clean.precision == 1.0 and clean.recall == 1.0
    assert clean.mean_delay_s == pytest.approx(1.0)
    assert (heavy.tp, heavy.fp, heavy.fn) == (0, 2, 1)
    assert heavy.precision == 0.0 and heavy.mean_delay_s is None
    # three clean scenarios: 270 s, no FP; two heavy: 180 s = 0.05 h, 2 FP -> 40 per hour
    assert rep.by_noise["clean"].duration_s == pytest.approx(270.0)
    assert heavy.false_alarms_per_hour == pytest.approx(40.0)
    r10, r25 = (rep.by_rate[hz].row("accident") for hz in (10, 25))
    assert (r10.tp, r10.fp, r10.fn) == (1, 1, 1)
    assert (r25.tp, r25.fp, r25.fn) == (1, 1, 0)
    assert list(rep.by_kind) == ["rear_end", "jam", "normal"]
    rear = rep.by_kind["rear_end"].row("accident")
    assert (rear.tp, rear.fp, rear.fn) == (2, 1, 1)
    jam = rep.by_kind["jam"].row("accident")
    assert (jam.tp, jam.fp, jam.fn, jam.absent) == (0, 1, 0, True)
    normal = rep.by_kind["normal"].row("accident")
    assert (normal.n_pred, normal.false_alarms_per_hour) == (0, 0.0)
    assert rep.accident("foggy") is None


def test_quiet_alarms(outcomes) -> None:
    rep = summarize(outcomes)
    assert rep.quiet_scenarios == 2
    # the withdrawn accident does not count; the candidate breakdown does
    assert [(a.scenario, a.type, a.status) for a in rep.quiet_alarms] == [
        ("jam-s1-heavy-25hz-90s", "accident", "confirmed"),
        ("jam-s1-heavy-25hz-90s", "breakdown", "candidate"),
    ]
    assert rep.quiet_alarm_counts() == {"accident": 1, "breakdown": 1}
    assert rep.quiet_alarm_counts("heavy") == {"accident": 1, "breakdown": 1}
    assert rep.quiet_alarm_counts("clean") == {"accident": 0, "breakdown": 0}
    d = rep.to_dict()
    assert d["quiet_alarm_counts"] == {"accident": 1, "breakdown": 1}
    assert set(d["by_rate"]) == {"10", "25"}


def test_targets(outcomes) -> None:
    rep = summarize(outcomes)
    clean = check_targets(rep, noise="clean")
    assert [c.measured for c in clean] == [1.0, 1.0, 0.0, pytest.approx(1.0)]
    assert [c.passed for c in clean] == [True, True, True, True]
    heavy = check_targets(rep, noise="heavy")
    assert [c.measured for c in heavy] == [0.0, 0.0, 2.0, None]
    assert [c.passed for c in heavy] == [False, False, False, None]
    assert [c.passed for c in check_targets(rep, noise="moderate")] == [None] * 4
    assert [t.value for t in ACCURACY_TARGETS] == [0.95, 0.95, 0, 1.0]


def test_paper_rows_are_consistent() -> None:
    # F1 = 2PR / (P + R), rounded to 3 places as the paper reports it
    for p in PAPER_RESULTS:
        assert round(2 * p.precision * p.recall / (p.precision + p.recall), 3) == p.f1


# ---------------------------------------------------------------- end to end (SUMO)


@pytest.mark.sim
@pytest.mark.skipif(not sumo_available(), reason="SUMO (roadwatch[sim]) is not installed")
def test_tiny_suite_end_to_end_with_cache(tmp_path) -> None:
    spec = SuiteSpec("tiny", ("rear_end", "normal"), (1,), ("moderate",), (10,), 30.0)
    seen: list[tuple[int, int, bool]] = []
    first = run_suite(
        spec,
        ("paper",),
        cache_dir=tmp_path,
        workers=1,
        progress=lambda r, done, total: seen.append((done, total, r.cached)),
    )
    assert seen == [(1, 2, False), (2, 2, False)]
    assert not first.failures and first.n_generated == 2
    entries = sorted(p.name for p in tmp_path.iterdir())
    assert len(entries) == 2 and all(e.startswith(("rear_end-s1-", "normal-s1-")) for e in entries)
    second = run_suite(spec, ("paper",), cache_dir=tmp_path, workers=1)
    assert second.n_cached == 2 and second.n_generated == 0
    # the cached scenario gives the detector exactly what the fresh one did
    for a, b in zip(first.runs, second.runs, strict=True):
        assert a.outcomes[0].pred == b.outcomes[0].pred
        assert a.outcomes[0].truth == b.outcomes[0].truth
    rep1, rep2 = first.reports["paper"], second.reports["paper"]
    assert rep1.overall.to_dict() == rep2.overall.to_dict()
    truth_acc = sum(e.type == "accident" for r in first.runs for e in r.outcomes[0].truth)
    assert truth_acc >= 1
    assert rep1.accident().n_truth == truth_acc
    assert rep1.quiet_scenarios == 1
    assert rep1.overall.duration_s == pytest.approx(60.0)


def test_the_scenes_suite_is_long_recordings_of_the_blocking_kinds():
    from roadwatch.evaluate.suite import SCENES_SPEC, get_spec

    assert get_spec("scenes") is SCENES_SPEC
    # 9 kinds x 2 seeds x 3 noise levels x 2 rates x 1 road (curved), 5 min each
    assert len(SCENES_SPEC) == 108 and SCENES_SPEC.recorded_s == 108 * 300.0
    assert {"breakdown_lane", "rear_end", "pileup", "side_swipe"} <= set(SCENES_SPEC.kinds)
    assert {"jam", "normal", "wrong_way", "unmapped_beside", "lane_closure"} <= set(
        SCENES_SPEC.kinds
    )
    assert SCENES_SPEC.roads == ("curved",) and SCENES_SPEC.rates_hz == (10, 25)
    assert all(k.road == "curved" for k in SCENES_SPEC.keys())  # noqa: SIM118 (a method, not a dict)
    # the long spec: the same scenes, one seed, 15 min each
    long_spec = get_spec("long")
    assert len(long_spec) == 54 and long_spec.recorded_s == 54 * 900.0


def test_scenario_keys_name_and_digest_the_road() -> None:
    from roadwatch.evaluate.suite import ScenarioKey
    from roadwatch.runners.suite import cache_digest

    straight = ScenarioKey("jam", 2, "heavy", 10, 300.0)
    curved = ScenarioKey("jam", 2, "heavy", 10, 300.0, "curved")
    assert straight.name == "jam-s2-heavy-10hz-300s"
    assert curved.name == "jam-s2-heavy-10hz-300s-curved"
    assert "road" not in straight.to_dict() and curved.to_dict()["road"] == "curved"
    assert cache_digest(straight, "f") != cache_digest(curved, "f")
    with pytest.raises(InputError, match="roads"):
        SuiteSpec("x", ("jam",), (2,), ("clean",), (10,), 60.0, roads=("bent",))


def test_override_spec_replaces_grid_fields_and_validates() -> None:
    from roadwatch.evaluate.suite import DEFAULT_SPEC, override_spec

    spec = override_spec(
        DEFAULT_SPEC,
        {
            "kinds": "rear_end, jam",
            "seeds": "2,3",
            "noises": "heavy",
            "rates_hz": None,
            "duration_s": "120",
        },
    )
    assert spec.name == "default+custom"
    assert (spec.kinds, spec.seeds, spec.noises) == (("rear_end", "jam"), (2, 3), ("heavy",))
    assert spec.rates_hz == DEFAULT_SPEC.rates_hz and spec.duration_s == 120.0
    assert len(spec) == 2 * 2 * 1 * 2
    assert override_spec(DEFAULT_SPEC, {"seeds": None}) is DEFAULT_SPEC


@pytest.mark.parametrize(
    ("overrides", "field"),
    [
        ({"seeds": "2,x"}, "seeds"),
        ({"kinds": "crash"}, "kinds"),
        ({"duration_s": "10,20"}, "duration_s"),
        ({"rates_hz": "30"}, "rates_hz"),
        ({"colour": "red"}, "colour"),
    ],
)
def test_override_spec_bad_values_name_the_field(overrides: dict, field: str) -> None:
    from roadwatch.evaluate.suite import DEFAULT_SPEC, override_spec

    with pytest.raises(InputError) as err:
        override_spec(DEFAULT_SPEC, overrides)
    assert err.value.field == field


@pytest.mark.sim
@pytest.mark.skipif(not sumo_available(), reason="SUMO (roadwatch[sim]) is not installed")
def test_one_sumo_run_caches_every_noise_level_of_the_spec(tmp_path) -> None:
    from roadwatch.runners.suite import load_or_generate
    from roadwatch.sim.simulate import simulate

    spec = SuiteSpec("noises", ("normal",), (1,), ("clean", "heavy"), (10,), 30.0)
    seen: list[bool] = []
    run = run_suite(
        spec, ("default",), cache_dir=tmp_path, workers=1,
        progress=lambda r, done, total: seen.append(r.cached),
    )  # fmt: skip
    # the clean run simulated once and stored the heavy entry too: the heavy key was a cache hit
    assert seen == [False, True] and run.n_generated == 1 and run.n_cached == 1
    assert len(list(tmp_path.iterdir())) == 2
    heavy = next(k for k in spec.keys() if k.noise == "heavy")  # noqa: SIM118 (a method)
    files, cached = load_or_generate(heavy, tmp_path)
    fresh = simulate("normal", 1, 30.0, 10, "heavy")
    assert cached
    assert files.recording.n_rows == fresh.recording.n_rows
    for col in ("timestamp", "x", "y", "yaw", "vx"):
        assert getattr(files.recording, col) == pytest.approx(
            getattr(fresh.recording, col), abs=1e-6
        )
    assert files.truth == fresh.events
