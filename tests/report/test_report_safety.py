"""The report's traffic and safety section: exposure and conflicts per million vehicle-km
worked out by hand, and the section's figures drawn for the bundled example."""

from __future__ import annotations

import numpy as np
import pytest

from roadwatch.config import load_config
from roadwatch.io.lanes import read_lanes
from roadwatch.io.table import read_table
from roadwatch.recording import Recording
from roadwatch.report.data import lane_positions
from roadwatch.report.safety import exposure_km, hot_spots, safety_section
from roadwatch.road.lanes import straight_road
from roadwatch.rules.ssm import Conflict
from roadwatch.service.replay import DEMO_DIR


def test_exposure_and_rate_per_million_vehicle_km():
    # one car on lane 1 at 20 m/s for 100 s (2 km), one on lane 2 at 25 m/s for 40 s (1 km)
    t1, t2 = np.arange(0.0, 100.01, 0.5), np.arange(0.0, 40.01, 0.5)
    rec = Recording.from_columns(
        np.concatenate([t1, t2]),
        np.array(["a"] * len(t1) + ["b"] * len(t2)),
        np.concatenate([10.0 + 20.0 * t1, 10.0 + 25.0 * t2]),
        np.concatenate([np.full(len(t1), 5.375), np.full(len(t2), 9.125)]),
        vx=np.concatenate([np.full(len(t1), 20.0), np.full(len(t2), 25.0)]),
        vy=np.zeros(len(t1) + len(t2)),
    )
    lanes = straight_road(length=3000.0)
    cfg = load_config()
    km = exposure_km(rec, lane_positions(rec, lanes, cfg), len(lanes))
    assert km[0] == pytest.approx(2.0) and km[1] == pytest.approx(1.0) and km[2] == 0.0
    c = Conflict(
        type="rear_end", severity="low", follower="a", leader="b", time=30.0, x=0.0, y=0.0,
        lane_id="1", min_ttc_s=1.2, pet_s=float("nan"), max_drac_mps2=1.0, mttc_s=1.3,
        tet_s=0.5, tit_s2=0.1, gap_m=10.0, closing_mps=8.0, start_s=28.0, end_s=32.0,
    )  # fmt: skip
    rows = {r[0]: r for r in hot_spots([c], km, lanes, 0.0).rows}
    assert rows["1"][2:] == ("1", "2.00", "500,000")  # 1 conflict / 2 km = 500,000 per 1e6 km
    assert rows["2"][2:] == ("0", "1.00", "0")
    assert "3" not in rows  # nobody drove on lane 3


def test_section_of_the_bundled_example():
    rec = read_table(DEMO_DIR / "tracks.parquet")
    lanes = read_lanes(DEMO_DIR / "lanes.geojson")
    cfg = load_config()
    sec = safety_section(rec, lanes, cfg, lane_positions(rec, lanes, cfg))
    (card,) = sec.cards
    assert [f.name for f in card.figures] == [
        "fundamental-diagram", "speed-profile", "ttc-pet", "conflict-map",
    ]  # fmt: skip
    facts = dict(card.facts)
    assert float(facts["vehicle-km"]) > 0
