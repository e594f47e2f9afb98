"""The OpenAPI 3.1 document at /api/v1/openapi.json against the real server: it lists every
route of contract section 5 and the dashboard's, and a bounded schemathesis run with each token
(ingest, operator, none) gets no 5xx and no status, media type or body the document does not
describe."""

from __future__ import annotations

import httpx
import pytest
from service_helpers import Server

INGEST, OPERATOR = "fuzz-ingest-token", "fuzz-operator-token"
#: Examples per operation and token: bounded, so that the run takes well under a minute.
EXAMPLES = 8
#: Endpoints that never end (Server-Sent Events): described, not fuzzed.
STREAMS = {"/api/v1/events/stream", "/api/v1/sites/{site}/live"}

pytestmark = pytest.mark.xdist_group("service_openapi")


@pytest.fixture(scope="module")
def srv(tmp_path_factory, scenarios):
    lanes = scenarios["synth"] / "lanes.geojson"
    data = tmp_path_factory.mktemp("openapi")
    toml = data / "service.toml"
    toml.write_text("[service]\nmax_body_bytes = 100000\n")
    s = Server(
        data / "data",
        ["--site", f"a={lanes}", "--config", str(toml)],
        env={"ROADWATCH_INGEST_TOKEN": INGEST, "ROADWATCH_OPERATOR_TOKEN": OPERATOR},
    )
    s.start()
    yield s
    s.stop()


def test_document_lists_every_route_without_a_token(srv):
    r = httpx.get(srv.url + "/api/v1/openapi.json")
    assert r.status_code == 200 and r.headers["content-type"] == "application/json"
    doc = r.json()
    assert doc["openapi"] == "3.1.0"
    want = {
        ("get", "/api/v1/health"),
        ("get", "/api/v1/openapi.json"),
        ("post", "/api/v1/sites/{site}/frames"),
        ("get", "/api/v1/sites/{site}/frames"),
        ("get", "/api/v1/events"),
        ("get", "/api/v1/events/{id}"),
        ("get", "/api/v1/events/stream"),
        ("get", "/api/v1/events/{id}/history"),
        ("get", "/api/v1/events/{id}/deliveries"),
        ("get", "/api/v1/events/{id}/bundle"),
        ("post", "/api/v1/events/{id}/{action}"),
        ("post", "/api/v1/sites/{site}/end"),
        ("post", "/api/v1/sites/{site}/cameras/{camera}/images"),
        ("get", "/api/v1/sites/{site}/live"),
        ("get", "/api/v1/sites/{site}/alert-rules"),
        ("get", "/api/v1/sites/{site}/traffic"),
        ("get", "/api/v1/sites/{site}/conflicts"),
        ("put", "/api/v1/sites/{site}/alert-rules"),
        ("get", "/api/v1/sites/{site}/alert-rules/history"),
        ("get", "/api/v1/sites"),
        ("get", "/api/v1/datex2"),
        ("get", "/metrics"),
    }
    assert {(m, p) for p, ops in doc["paths"].items() for m in ops} == want
    frames = doc["paths"]["/api/v1/sites/{site}/frames"]["post"]["responses"]
    assert set(frames) == {"202", "400", "401", "403", "404", "409", "413", "503", "507"}
    track_id = doc["components"]["schemas"]["Object"]["properties"]["track_id"]
    assert track_id["maxLength"] == 128  # the service setting's default
    # with a token the document is the same
    assert httpx.get(srv.url + "/api/v1/openapi.json", headers=_auth(OPERATOR)).json() == doc


def _auth(token: str | None) -> dict[str, str]:
    return {} if token is None else {"Authorization": f"Bearer {token}"}


@pytest.mark.parametrize("token", [INGEST, OPERATOR, None], ids=["ingest", "operator", "none"])
def test_schema_fuzz_no_5xx_and_responses_match(srv, token):
    schemathesis = pytest.importorskip("schemathesis")
    from hypothesis import HealthCheck, given, settings
    from schemathesis.checks import not_a_server_error
    from schemathesis.specs.openapi.checks import (
        content_type_conformance,
        response_schema_conformance,
        status_code_conformance,
    )

    schema = schemathesis.openapi.from_url(srv.url + "/api/v1/openapi.json")
    checks = [
        not_a_server_error,
        status_code_conformance,
        content_type_conformance,
        response_schema_conformance,
    ]
    ran = set()
    for result in schema.get_all_operations():
        op = result.ok()
        if op.path in STREAMS:
            continue

        @given(case=op.as_strategy())
        @settings(
            max_examples=EXAMPLES,
            deadline=None,
            derandomize=True,
            database=None,
            suppress_health_check=list(HealthCheck),
        )
        def run(case) -> None:
            case.call_and_validate(base_url=srv.url, headers=_auth(token), checks=checks)

        run()
        ran.add((op.method.lower(), op.path))
    doc = httpx.get(srv.url + "/api/v1/openapi.json").json()
    # schemathesis leaves out the document's own path; every other operation was fuzzed
    skip = {*STREAMS, "/api/v1/openapi.json"}
    assert ran == {(m, p) for p, ops in doc["paths"].items() for m in ops if p not in skip}
    assert httpx.get(srv.url + "/api/v1/health").status_code == 200  # still serving
