"""The service on the real PostgreSQL (127.0.0.1:5432, db ``test``), in a schema of its own per
test run (dropped at the end): migrations, identity with ``detect --stream`` across a SIGKILL,
and the store's schema version."""

from __future__ import annotations

from service_helpers import detect_stream, frames_of, post_all, wait_for

from roadwatch.service.book import contract_event
from roadwatch.service.schema import MIGRATIONS


def test_postgres_store_survives_sigkill(server_factory, scenarios, cli, tmp_path, pg_url):
    url, conn, schema = pg_url
    folder = scenarios["synth"]
    srv = server_factory(["--site", f"s={folder / 'lanes.geojson'}", "--store", url])
    c = srv.client()
    frames = frames_of(folder)
    post_all(c, "s", frames[:260])
    srv.kill()
    srv.start()
    post_all(c, "s", frames[260:])
    # until the restarted instance holds the site's lease (the dead one's lock must go first),
    # /end answers 503 "being taken over; retry": retry as a client must
    ended = wait_for(lambda: (r := c.post("/api/v1/sites/s/end")).status_code != 503 and r)
    assert ended.status_code == 200, ended.text
    want = detect_stream(cli, folder, tmp_path / "out")
    key = lambda e: (e["detected_time"], e["type"], e["start_time"], e["track_ids"])  # noqa: E731
    got = [contract_event(e) for e in c.get("/api/v1/events").json()["events"]]
    assert sorted(got, key=key) == sorted(want, key=key)
    # everything is in the schema of this run, none of it under --data
    n = conn.execute(f"SELECT COUNT(*) FROM {schema}.incidents").fetchone()[0]
    assert n == len(want)
    assert conn.execute(f"SELECT version FROM {schema}.schema_version").fetchone()[0] == len(
        MIGRATIONS
    )
    assert not (srv.data / "roadwatch.sqlite3").exists()
