"""``roadwatch serve`` on the command line: bad options exit 2 with one line, and ``--replay``
feeds a recording through the ingest path with ``detect --stream``'s events at its end."""

from __future__ import annotations

import httpx
import pytest
from service_helpers import detect_stream, synthetic_scenario, wait_for

from roadwatch.service.book import contract_event


@pytest.mark.parametrize(
    ("args", "env", "message"),
    [
        (["--site", "nolanes"], {}, "ID=LANES.geojson"),
        (["--site", "a=/nonexistent.geojson"], {}, "nonexistent"),
        (["--site", "bad id=x.geojson"], {}, "site id"),
        (["--host", "0.0.0.0"], {}, "refusing to bind"),
        (["--store", "mysql://x"], {}, "--store"),
        (["--speed", "-1"], {}, "--speed"),
    ],
)
def test_bad_options_exit_2(cli, scenarios, monkeypatch, args, env, message):
    for key in ("ROADWATCH_INGEST_TOKEN", "ROADWATCH_OPERATOR_TOKEN"):
        monkeypatch.delenv(key, raising=False)
    if "--site" not in args:
        args = ["--site", f"a={scenarios['synth'] / 'lanes.geojson'}", *args]
    res = cli("serve", *args)
    assert res.exit_code == 2
    assert message in res.output
    assert "Traceback" not in res.output


def test_replay_through_ingest(server_factory, cli, tmp_path):
    folder = synthetic_scenario(tmp_path / "short", duration_s=15.0)
    srv = server_factory(["--replay", str(folder), "--speed", "0"])
    c = srv.client()
    # before the JSON logs: the dashboard's address, the site served and the replay
    first = srv.log.read_text().splitlines()[:4]
    assert first[0].startswith(f"roadwatch serve: dashboard {srv.url}/")
    assert first[1] == f"store: SQLite in {srv.data}"
    assert (
        first[2] == f"site replay: {folder / 'lanes.geojson'} (4 lanes)"
    )  # 3 driving lanes and the shoulder
    assert first[3] == f"replaying {folder} into site replay"
    wait_for(
        lambda: httpx.get(srv.url + "/api/v1/health").json()["sites"]["replay"]["frames"] == 150
    )
    wait_for(lambda: "stream ended" in srv.log.read_text())
    want = detect_stream(cli, folder, tmp_path / "out")
    assert {e["type"] for e in want} >= {"wrong_way", "standing_shoulder"}
    got = [contract_event(e) for e in c.get("/api/v1/events").json()["events"]]
    key = lambda e: (e["detected_time"], e["type"], e["start_time"], e["track_ids"])  # noqa: E731
    assert sorted(got, key=key) == sorted(want, key=key)
