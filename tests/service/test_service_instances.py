"""Several ``roadwatch serve`` instances over one PostgreSQL (contract section 5): every
instance accepts frames for every site with the same 202 / 409 rules, each site is processed by
one instance at a time (each instance takes its share of the sites), and when that instance is
killed another takes the site over within 10 s, processes every frame it had accepted and
continues its incidents under the same ids."""

from __future__ import annotations

import time

from service_helpers import detect_stream, frames_of, ndjson, post_all, wait_for

from roadwatch.service.book import contract_event

SITES = ("s", "d")


def _health(srv) -> dict:
    return srv.client().get("/api/v1/health").json()["sites"]


def _owner(servers, site):
    """The one server processing ``site`` (asserting there is exactly one)."""
    mine = [s for s in servers if _health(s)[site].get("processed_here")]
    return mine[0] if len(mine) == 1 else None


def _spread(servers) -> dict | None:
    """The owner of each site once every site has one and no instance has two (2 sites over
    3 instances: each takes at most ceil(2 / 3) = 1), else None."""
    owners = {sid: _owner(servers, sid) for sid in SITES}
    if None in owners.values() or len({id(o) for o in owners.values()}) < len(SITES):
        return None
    return owners


def _key(e):
    return (e["detected_time"], e["type"], e["start_time"], e["track_ids"])


def test_three_instances_share_sites_and_take_over_a_killed_one(
    server_factory, scenarios, cli, tmp_path, pg_url
):
    url = pg_url[0]
    folders = {"s": scenarios["synth"], "d": scenarios["demo"]}
    args = [a for sid in SITES for a in ("--site", f"{sid}={folders[sid] / 'lanes.geojson'}")]
    servers = [
        server_factory([*args, "--store", url], data=tmp_path / f"data{k}") for k in range(3)
    ]
    frames = {sid: frames_of(folders[sid]) for sid in SITES}
    # each instance takes its share (2 sites over 3 instances: at most one each)
    owners = wait_for(lambda: _spread(servers), timeout=20)
    # every instance accepts frames of every site; order is the shared log's
    half = {sid: len(frames[sid]) // 2 for sid in SITES}
    for sid in SITES:
        for k in range(0, half[sid], 40):
            post_all(servers[(k // 40) % 3].client(), sid, frames[sid][k : min(k + 40, half[sid])])
    for srv in servers:  # a frame another instance accepted already: 409 everywhere
        r = srv.client().post(
            "/api/v1/sites/s/frames",
            content=ndjson(frames["s"][half["s"] - 1 : half["s"]]),
            headers={"Content-Type": "application/x-ndjson"},
        )
        assert r.status_code == 409 and "not after the last accepted" in r.json()["error"]
    # kill the instance processing site s in the middle of its incidents
    victim = owners["s"]
    assert owners["d"] is not victim
    open_before = [
        e for e in victim.client().get("/api/v1/events", params={"site": "s"}).json()["events"]
    ]
    assert any(e["active"] for e in open_before)
    victim_token = _health(victim)["s"]["processed_by"]
    victim.kill()
    alive = [s for s in servers if s is not victim]
    t_kill = time.monotonic()
    new_owner = wait_for(lambda: _owner(alive, "s"), timeout=15, every=0.2)
    took = time.monotonic() - t_kill
    print(f"\nsite s taken over {took:.2f} s after its instance was killed")
    assert took <= 10.0
    assert _health(new_owner)["s"]["processed_by"] not in (None, victim_token)
    for sid in SITES:
        rest = frames[sid][half[sid] :]
        for k in range(0, len(rest), 40):
            post_all(alive[(k // 40) % 2].client(), sid, rest[k : k + 40])
    for sid in SITES:
        owner = wait_for(lambda sid=sid: _owner(alive, sid), timeout=15)
        assert owner.client().post(f"/api/v1/sites/{sid}/end").status_code == 200
        other = next(s for s in alive if s is not owner)  # forwarded to the owner
        r = other.client().post(f"/api/v1/sites/{sid}/end")
        assert r.status_code == 200 and r.json()["ended"], r.text
    for sid in SITES:  # exactly what one uninterrupted detector gives, ids kept
        want = detect_stream(cli, folders[sid], tmp_path / f"out-{sid}")
        got = alive[0].client().get("/api/v1/events", params={"site": sid}).json()["events"]
        assert sorted(map(contract_event, got), key=_key) == sorted(want, key=_key)
    after = {e["id"]: e for e in alive[1].client().get("/api/v1/events").json()["events"]}
    for e in open_before:
        assert e["id"] in after and after[e["id"]]["version"] >= e["version"]
    # an operator action at an instance that does not process the site goes to the one that does
    eid = open_before[0]["id"]
    owner = _owner(alive, "s")
    other = next(s for s in alive if s is not owner)
    r = other.client().post(f"/api/v1/events/{eid}/acknowledge", content=b'{"note": "on scene"}')
    assert r.status_code == 200, r.text
    assert owner.client().get(f"/api/v1/events/{eid}").json()["version"] == r.json()["version"]
