"""Real dense traffic (NGSIM US-101, slightly curved lanes, lane changes): no accident,
breakdown or wrong-way alarm; stream and batch agree."""

from __future__ import annotations

import pytest

from roadwatch.config import load_config
from roadwatch.io.lanes import read_lanes
from roadwatch.io.table import read_table
from roadwatch.pipeline.detect import detect, run_stream

SCENES = ("USA_US101-22_1_T-1", "USA_US101-6_1_T-1")
ALARMS = {"accident", "breakdown", "wrong_way"}


@pytest.mark.parametrize("scene", SCENES)
@pytest.mark.parametrize("preset", ["default", "paper"])
def test_ngsim_raises_no_incident(shared_data, scene, preset):
    d = shared_data / "ngsim" / scene
    rec = read_table(d / "tracks.csv")
    lanes = read_lanes(d / "lanes.geojson")
    cfg = load_config(preset)
    events = detect(rec, lanes, cfg)
    claims = [e for e in events if e.counts and e.type in ALARMS]
    assert claims == []
    assert [e.to_dict() for e in events] == [e.to_dict() for e in run_stream(rec, lanes, cfg)]


def test_ngsim_leaders_on_curved_lanes(shared_data):
    from roadwatch.pipeline.batch import recording_features

    d = shared_data / "ngsim" / SCENES[0]
    rec = read_table(d / "tracks.csv")
    feat, _ = recording_features(rec, read_lanes(d / "lanes.geojson"), load_config())
    ctx = feat.ctx
    has = ctx.leader >= 0
    assert has.mean() > 0.5  # dense traffic: most vehicles follow someone
    lead = ctx.leader[has]
    # a leader is in the same lane and frame, ahead along the lane
    assert (feat.lane[lead] == feat.lane[has]).all()
    assert (rec.frame[lead] == rec.frame[has]).all()
    assert (feat.s[lead] > feat.s[has]).all()
    # bumper-to-bumper gaps of real traffic: positive (no crash), below the 250 m cap
    assert (ctx.gap_m[has] > 0).all() and (ctx.gap_m[has] <= 250).all()
