"""``GET /api/v1/sites/{id}/traffic`` and ``…/conflicts`` on a real server fed the bundled
example: the same counts and conflicts (found live, stored) as ``roadwatch stats`` on the
recording, none twice after a restart replays the frame log, and bad windows refused with one
line."""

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
    assert c.post("/api/v1/sites/d/end").status_code == 200  # the open encounters end too
    yield srv, c
    srv.stop()


def _stats_conflicts(cli, out):
    assert cli("stats", DEMO_DIR, "--out", out).exit_code == 0
    with (out / "conflicts.csv").open() as f:
        return list(csv.DictReader(f))


def test_same_figures_as_stats(fed, cli, tmp_path):
    _, c = fed
    r = c.get("/api/v1/sites/d/traffic", params={"minutes": 60})
    assert r.status_code == 200, r.text
    doc = r.json()
    assert cli("stats", DEMO_DIR, "--out", tmp_path).exit_code == 0
    with (tmp_path / "traffic.csv").open() as f:
        want = sum(int(row["vehicles"]) for row in csv.DictReader(f))
    assert sum(row["vehicles"] for row in doc["traffic"]) == want > 0
    pairs = sorted((row["follower"], row["leader"]) for row in _stats_conflicts(cli, tmp_path))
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


def test_live_conflicts_are_those_of_stats_and_survive_a_restart(fed, cli, tmp_path):
    srv, c = fed
    want = _stats_conflicts(cli, tmp_path)
    assert want  # the example has conflicts

    def stored():
        r = c.get("/api/v1/sites/d/conflicts")
        assert r.status_code == 200, r.text
        return r.json()["conflicts"]

    got = stored()
    assert len(got) == len(want)
    for g, w in zip(got, want, strict=True):
        assert (g["type"], g["follower"], g["leader"], g["lane_id"]) == (
            w["type"], w["follower"], w["leader"], w["lane_id"],
        )  # fmt: skip
        for k in ("time", "min_ttc_s", "pet_s", "max_drac_mps2"):  # empty / null: not defined
            assert (g[k] is None) == (w[k] == ""), k
            if g[k] is not None:
                assert g[k] == pytest.approx(float(w[k]), rel=1e-6, abs=1e-9), k
    t = got[len(got) // 2]["time"]
    r = c.get("/api/v1/sites/d/conflicts", params={"start": t, "end": t})
    assert [x["time"] for x in r.json()["conflicts"]] == [x["time"] for x in got if x["time"] == t]
    srv.kill()  # the restart replays the log after the checkpoint: no conflict twice
    srv.start()
    c = srv.client()
    assert stored() == got


@pytest.mark.parametrize(
    ("params", "message"),
    [({"limit": "0"}, "limit"), ({"start": "5", "end": "1"}, "end"), ({"start": "x"}, "numbers")],
)
def test_bad_conflict_query_is_400(fed, params, message):
    _, c = fed
    r = c.get("/api/v1/sites/d/conflicts", params=params)
    assert r.status_code == 400 and message in r.json()["error"]
