"""``roadwatch serve``: the live incident service (contract section 5, docs/service.md).

Sites from ``--site ID=LANES.geojson`` (repeatable) and/or ``--config service.toml``; tokens
from ``ROADWATCH_INGEST_TOKEN`` / ``ROADWATCH_OPERATOR_TOKEN``. ``--replay`` feeds a recording
(default: the bundled example) through the ingest path of the first site.
"""

from __future__ import annotations

from pathlib import Path

import typer

from roadwatch.errors import InputError


def serve(
    site: list[str] = typer.Option([], "--site", help="A site: ID=LANES.geojson (repeatable)."),
    config: Path | None = typer.Option(
        None,
        "--config",
        help="Service TOML: \\[service] settings and \\[sites.ID] tables (docs/service.md).",
    ),
    host: str = typer.Option("127.0.0.1", "--host", help="Address to bind (loopback by default)."),
    port: int = typer.Option(8470, "--port", help="TCP port."),
    data: Path = typer.Option(
        Path("roadwatch-data"), "--data", help="Folder of the embedded store and state."
    ),
    store: str | None = typer.Option(
        None, "--store", help="postgresql://… to keep events in PostgreSQL instead of SQLite."
    ),
    preset: str | None = typer.Option(
        None, "--preset", help="Detector preset (default or paper) or detector TOML for all sites."
    ),
    webhook: str | None = typer.Option(
        None,
        "--webhook",
        help="POST every event change to this URL (ROADWATCH_WEBHOOK_SECRET signs).",
    ),
    mqtt: str | None = typer.Option(None, "--mqtt", help="MQTT broker HOST:PORT (QoS 1)."),
    denm: bool = typer.Option(False, "--denm", help="Also publish ETSI DENM JSON over MQTT."),
    replay: Path | None = typer.Option(
        None, "--replay", help="Feed this recording through ingest (a scenario folder or file)."
    ),
    demo: bool = typer.Option(
        False, "--demo", help="Replay the bundled example (site 'demo' with its lane map)."
    ),
    speed: float = typer.Option(
        1.0, "--speed", help="Replay speed factor (0: as fast as possible)."
    ),
    log_level: str = typer.Option("info", "--log-level", help="debug, info, warning, error."),
) -> None:
    """Run the live incident service: ingest frames, detect, keep events, push alerts."""
    from roadwatch.cli.extras import require_extra

    require_extra(
        "serve", "roadwatch serve", ("starlette", "uvicorn", "httpx", "prometheus_client")
    )
    if store is not None:
        require_extra("serve", "roadwatch serve --store", ("psycopg",))
    if mqtt is not None:
        require_extra("serve", "roadwatch serve --mqtt", ("paho",))
    from roadwatch.io.scenario_dir import LANES_FILE
    from roadwatch.service.server import run_server
    from roadwatch.service.settings import (
        ServiceSettings,
        load_service_toml,
        make_site,
        parse_site_option,
    )

    settings = ServiceSettings(host=host, port=port, data_dir=data, store_url=store)
    sites = [parse_site_option(s, preset) for s in site]
    if config is not None:
        overrides, more = load_service_toml(config, preset)
        settings = settings.with_(**overrides)
        sites += more
    if demo or (replay is None and not sites):
        from roadwatch.service.replay import DEMO_DIR

        if not sites:
            sites.append(make_site("demo", DEMO_DIR / LANES_FILE, preset))
        replay = replay or DEMO_DIR
    if not sites and replay is not None and (replay / LANES_FILE).is_file():
        sites.append(make_site("replay", replay / LANES_FILE, preset))
    if not sites:
        raise InputError("no site: give --site ID=LANES.geojson or --config FILE", field="--site")
    ids = [s.id for s in sites]
    if len(set(ids)) != len(ids):
        raise InputError(f"a site id is given twice: {', '.join(ids)}", field="--site")
    if speed < 0:
        raise InputError(f"must be >= 0, got {speed}", field="--speed")
    settings = settings.with_(
        sites=tuple(sites),
        webhook_url=webhook or settings.webhook_url,
        mqtt=mqtt or settings.mqtt,
        denm=denm or settings.denm,
    )
    run_server(settings, replay=replay, speed=speed, log_level=log_level)
