"""``roadwatch simulate``: bad usage exits 2; outputs are contract files, byte-identical per seed."""

from __future__ import annotations

import json

import pytest

from roadwatch.sim.run import sumo_available

needs_sumo = pytest.mark.skipif(
    not sumo_available(), reason="SUMO (roadwatch[sim]) is not installed"
)


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--kind", "crash"], "--kind: unknown scenario kind 'crash'"),
        (["--kind", "normal", "--duration", "-5"], "--duration: duration must be 30..3600 s"),
        (["--kind", "normal", "--hz", "12"], "--hz: rate must be one of 10, 25 Hz"),
        (["--kind", "normal", "--noise", "loud"], "--noise: unknown noise level 'loud'"),
        (["--kind", "normal", "--lanes", "5"], "--lanes: expected 2..4 driving lanes, got 5"),
        (["--kind", "normal", "--radius", "150"], "--radius: radius must be 0 (straight) or 200"),
        (["--kind", "normal", "--radius", "nan"], "--radius: radius must be a finite number"),
        (
            ["--kind", "normal", "--radius", "-300", "--fov-length", "1000"],
            "--radius: a FOV of 1000 m is more than half a circle of radius 300 m",
        ),
        (["--kind", "normal", "--heading", "400"], "--heading: heading must be -360..360"),
        (["--kind", "normal", "--fov-length", "1500"], "--fov-length: FOV length must be 50..1000"),
    ],
)
def test_bad_requests_exit_2_before_simulating(cli, tmp_path, args, fragment):
    out = tmp_path / "out"
    res = cli("simulate", out, *args)
    assert res.exit_code == 2, res.output
    assert fragment in res.stderr
    assert "Traceback" not in res.output
    assert len(res.stderr.strip().splitlines()) == 1
    assert not out.exists()  # nothing written


@pytest.mark.sim
@needs_sumo
def test_same_seed_gives_byte_identical_files(cli, tmp_path):
    from roadwatch.io.events import read_events
    from roadwatch.io.lanes import read_lanes
    from roadwatch.io.meta import read_meta
    from roadwatch.io.table import read_table

    outs = [tmp_path / "a", tmp_path / "b"]
    for out in outs:
        res = cli("simulate", out, "--kind", "rear_end", "--seed", "4", "--duration", "30",
                  "--noise", "moderate", "--openlabel")  # fmt: skip
        assert res.exit_code == 0, res.output
    names = ["tracks.parquet", "lanes.geojson", "truth.jsonl", "meta.json"]
    for name in names:
        assert (outs[0] / name).read_bytes() == (outs[1] / name).read_bytes(), name
    frames = sorted(p.name for p in (outs[0] / "openlabel").iterdir())
    assert len(frames) == 300  # 30 s at 10 Hz, one file per frame
    assert frames == sorted(p.name for p in (outs[1] / "openlabel").iterdir())
    for name in frames[::50]:
        assert (outs[0] / "openlabel" / name).read_bytes() == (
            outs[1] / "openlabel" / name
        ).read_bytes()
    rec = read_table(outs[0] / "tracks.parquet")
    lanes = read_lanes(outs[0] / "lanes.geojson")
    assert sorted(lanes.lane_ids) == ["1", "2", "3", "shoulder"]
    assert lanes.locate(rec.x, rec.y).on_lane.mean() > 0.95
    events = read_events(outs[0] / "truth.jsonl")
    # the accident, and its wrecks standing in their lanes (standing_vehicle truth); besides,
    # speeding truth and don't-care events (queued vehicles, the speeding band)
    cared = [e for e in events if not e.details.get("dont_care") and e.type != "speeding"]
    assert [e.type for e in cared if e.type != "standing_vehicle"] == ["accident"]
    (acc,) = [e for e in events if e.type == "accident"]
    assert set(acc.track_ids) <= set(rec.track_names.tolist())
    meta = read_meta(outs[0] / "meta.json")
    assert (meta.kind, meta.seed, meta.rate_hz, meta.noise, meta.duration_s) == (
        "rear_end", 4, 10.0, "moderate", 30.0,
    )  # fmt: skip
    assert meta.counts["detections"] == rec.n_rows
    assert "wrong_way" in meta.absent_types
    raw = json.loads((outs[0] / "meta.json").read_text())
    assert set(raw) == {"kind", "seed", "rate_hz", "noise", "duration_s", "absent_types", "counts"}
