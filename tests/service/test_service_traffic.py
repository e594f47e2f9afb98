"""``GET /api/v1/sites/{id}/traffic`` on a real server fed the bundled example: the same counts
and conflicts as ``roadwatch stats`` on the recording, and bad windows refused with one line."""

from __future__ import annotations

import csv

import pytest
from service_helpers import frames_of, post_all, wait_for

from roadwatch.service.replay import DEMO_DIR


@pytest.fixture(scope="module")
def fed(tmp_path_factory):
    from service_helpers import Server

    data = tmp_path_factory.mktemp("traffic")
    srv = Server(data / "data", ["--site", f"d={DEMO_DIR / 'lanes.geojson'}"]).start()
    c = srv.client()
    frames = frames_of(DEMO_DIR)
    post_all(c, "d", frames)
    wait_for(lambda: c.get("/api/v1/health").json()["sites"]["d"]["frames"] == len(frames))
    yield srv, c
    srv.stop()


def test_same_figures_as_stats(fed, cli, tmp_path):
    _, c = fed
    r = c.get("/api/v1/sites/d/traffic", params={"minutes": 60})
    assert r.status_code == 200, r.text
    doc = r.json()
    assert cli("stats", DEMO_DIR, "--out", tmp_path).exit_code == 0
    with (tmp_path / "traffic.csv").open() as f:
        want = sum(int(row["vehicles"]) for row in csv.DictReader(f))
    assert sum(row["vehicles"] for row in doc["traffic"]) == want > 0
    with (tmp_path / "conflicts.csv").open() as f:
        pairs = sorted((row["follower"], row["leader"]) for row in csv.DictReader(f))
    assert sorted((x["follower"], x["leader"]) for x in doc["conflicts"]) == pairs
    # the window reaches back 60 min; the log holds the example's 3 minutes of it
    assert doc["start"] == pytest.approx(frames_of(DEMO_DIR)[0]["timestamp"])
    assert doc["end"] == pytest.approx(frames_of(DEMO_DIR)[-1]["timestamp"])


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"minutes": "0"}, "minutes"),
        ({"minutes": "61"}, "minutes"),
        ({"minutes": "x"}, "numbers"),
        ({"interval": "-5"}, "interval"),
    ],
)
def test_bad_window_is_400(fed, params, message):
    _, c = fed
    r = c.get("/api/v1/sites/d/traffic", params=params)
    assert r.status_code == 400 and message in r.json()["error"]
