"""The service's typed settings: sites (lane map, detector preset, georeference) and limits.

Sites come from ``--site ID=LANES.geojson`` and/or a TOML file (``--config``)::

    [service]                      # all keys optional; the defaults of ServiceSettings
    queue_frames = 2000
    webhook_url = "http://127.0.0.1:9000/hook"
    mqtt = "127.0.0.1:1883"
    denm = true

    [sites.a9-north]
    lanes = "a9.geojson"           # relative to the TOML file
    preset = "default"             # a preset name or a detector TOML
    georef = { crs = "EPSG:25832", origin = [695000.0, 5347000.0] }
    cameras = "cameras.json"       # the hybrid, live: calibrations (as for detect --images)
    model = "model.onnx"           # the verifier's model (default: the shipped demo model)
    alerts = { types = ["accident", "breakdown"], cooldown_s = 300, cooldown_m = 200 }
                                   # alert rules (roadwatch.service.alert_rules; also the API)

Secrets never live here: tokens and the webhook secret come from the environment.
"""

from __future__ import annotations

import dataclasses
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from roadwatch.config import Config, load_config
from roadwatch.errors import InputError
from roadwatch.io.lanes import read_lanes
from roadwatch.road.georef import Georeference
from roadwatch.road.lanes import LaneMap
from roadwatch.service.alert_rules import AlertRules, parse_rules
from roadwatch.service.frames import MAX_TRACK_ID_CHARS
from roadwatch.vision.camera import Camera

SITE_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")
DEFAULT_PORT = 8470
DEFAULT_DATA = Path("roadwatch-data")


@dataclass(frozen=True, kw_only=True)
class SiteSpec:
    """One site: ``id``, its lane map (and the GeoJSON it came from), detector config and
    optional georeference (metric frame -> WGS84: the site's ``georef``, else the lane map's own);
    ``cameras`` (name -> calibration) and the
    verifier's ONNX ``model`` for the live hybrid (no cameras: rules only)."""

    id: str
    lanes_path: Path
    lanes: LaneMap
    config: Config
    georef: Georeference | None = None
    cameras: Mapping[str, Camera] = field(default_factory=dict)
    model: Path | None = None
    #: The site's alert rules from its TOML (``[sites.ID.alerts]``) and that document.
    alerts: AlertRules = field(default_factory=AlertRules)
    alerts_doc: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True, kw_only=True)
class ServiceSettings:
    """Limits and sinks of one service instance (units in the names; see the module docstring).

    ``queue_frames``: frames a site may have waiting for its detector (more: 503).
    ``max_body_bytes``: largest request body (more: 413). ``checkpoint_every_s``: data time
    between detector checkpoints (a restart replays at most this much). ``keep_ended_s``: data
    time an ended incident stays joinable in memory. ``frame_log_keep_s``: data time of frames
    the log keeps before the checkpoint. ``retry_base_s``/``retry_max_s``: back-off of the
    dispatchers (doubling). ``sse_rate_hz``: default rate of a site's live frame stream.
    ``image_buffer_bytes``: JPEG bytes each camera's ring keeps (the oldest dropped);
    ``max_image_bytes``: largest image body (more: 413); ``max_image_pixels``: largest image
    (width x height from its header, more: 400). ``max_id_chars``: longest track id of a frame;
    ``max_note_chars``: longest operator note (more: 400). Retention: ``frame_log_max_bytes``
    caps each site's frame log (frame JSON, bytes; the oldest frames before the checkpoint go
    first; 0: no cap); ``keep_history_days`` keeps superseded event versions and delivered
    outbox rows that long (0: for ever); ``store_max_bytes`` caps the SQLite file (0: no cap):
    a body that does not fit is refused whole with 507, as on a full disk. ``lease_poll_s``:
    how often an instance sharing a PostgreSQL store with others looks for sites and sinks
    nobody processes (a dead instance's are taken over within about this long).
    The live hybrid's verifier runs beside the sites' detectors, in ``verify_workers`` threads
    shared by all sites: a candidate is verified once its window is complete, and its verdict is
    applied ``verdict_after_s`` of data time later (frames wait for it only when the verifier
    needs longer; a fixed data time keeps a replay's versions the same as the first run's).
    """

    host: str = "127.0.0.1"
    port: int = DEFAULT_PORT
    data_dir: Path = DEFAULT_DATA
    store_url: str | None = None
    queue_frames: int = 2000
    max_body_bytes: int = 8 * 1024 * 1024
    checkpoint_every_s: float = 30.0
    keep_ended_s: float = 600.0
    frame_log_keep_s: float = 3600.0
    retry_base_s: float = 0.5
    retry_max_s: float = 30.0
    webhook_url: str | None = None
    mqtt: str | None = None
    mqtt_topic_prefix: str = "roadwatch"
    denm: bool = False
    station_id: int = 1
    sse_rate_hz: float = 10.0
    image_buffer_bytes: int = 64 * 1024 * 1024
    max_image_bytes: int = 4 * 1024 * 1024
    max_image_pixels: int = 40_000_000
    max_id_chars: int = MAX_TRACK_ID_CHARS
    max_note_chars: int = 2000
    frame_log_max_bytes: int = 0
    keep_history_days: float = 0.0
    store_max_bytes: int = 0
    lease_poll_s: float = 1.0
    verify_workers: int = 1
    verdict_after_s: float = 1.0
    sites: tuple[SiteSpec, ...] = field(default_factory=tuple)

    def with_(self, **changes: Any) -> ServiceSettings:
        return dataclasses.replace(self, **changes)


SERVICE_KEYS = {
    f.name: f.type for f in dataclasses.fields(ServiceSettings) if f.name not in ("sites",)
}

#: Smallest allowed values of the service keys that have one.
SERVICE_MINIMA: dict[str, float] = {"verify_workers": 1, "verdict_after_s": 0.0}


def make_site(
    site_id: str,
    lanes: str | Path,
    preset: str | Path | None = None,
    georef: dict[str, Any] | None = None,
    *,
    cameras: str | Path | None = None,
    model: str | Path | None = None,
    alerts: dict[str, Any] | None = None,
    source: str = "--site",
) -> SiteSpec:
    """A :class:`SiteSpec`; bad ids, maps, presets or georeferences are :class:`InputError`."""
    if not SITE_ID.match(site_id):
        raise InputError(
            f"site id {site_id!r}: letters, digits, '_', '.', '-' (at most 64)", source=source
        )
    path = Path(lanes)
    ref = None if georef is None else Georeference.from_mapping(georef, source=source)
    cams: dict[str, Camera] = {}
    onnx = None
    if cameras is not None:
        from roadwatch.io.images import read_cameras_json
        from roadwatch.vision import demo_model_path

        cams = read_cameras_json(cameras)
        onnx = Path(model) if model is not None else demo_model_path()
        if not onnx.is_file():
            raise InputError("no such model file", source=source, field="model")
    elif model is not None:
        raise InputError("a model needs cameras (cameras.json)", source=source, field="model")
    cfg = load_config(str(preset or "default"))
    try:
        rules = parse_rules(alerts or {})
    except InputError as err:
        raise InputError(err.reason, source=source, field=err.field) from None
    lane_map = read_lanes(path)
    return SiteSpec(
        id=site_id,
        lanes_path=path,
        lanes=lane_map,
        config=cfg,
        georef=ref if ref is not None else lane_map.georef,  # the site's, else its map's
        cameras=cams,
        model=onnx,
        alerts=rules,
        alerts_doc=alerts or {},
    )


def parse_site_option(text: str, preset: str | None) -> SiteSpec:
    """``ID=LANES.geojson`` of ``--site``."""
    site_id, eq, lanes = text.partition("=")
    if not eq or not site_id or not lanes:
        raise InputError(f"expected ID=LANES.geojson, got {text!r}", field="--site")
    return make_site(site_id, lanes, preset)


def load_service_toml(path: Path, preset: str | None) -> tuple[dict[str, Any], list[SiteSpec]]:
    """The ``[service]`` overrides and the ``[sites.ID]`` of a service TOML file."""
    try:
        doc = tomllib.loads(path.read_text("utf-8"))
    except FileNotFoundError:
        raise InputError("no such file", source=path) from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
        raise InputError(f"cannot read the service config ({err})", source=path) from None
    unknown = set(doc) - {"service", "sites"}
    if unknown:
        raise InputError(
            "unknown section (expected service, sites)", source=path, field=min(unknown)
        )
    svc = doc.get("service", {})
    for key, value in svc.items():
        if key not in SERVICE_KEYS or key in ("data_dir", "host", "port", "store_url"):
            raise InputError(
                "unknown or command-line-only key", source=path, field=f"service.{key}"
            )
        want: dict[str, type | tuple[type, ...]] = {
            "int": int,
            "float": (int, float),
            "bool": bool,
            "str": str,
        }
        kind = str(SERVICE_KEYS[key]).split(" ")[0].replace("|", "").strip()
        ok = want.get(kind, str)
        if isinstance(value, bool) != (kind == "bool") or not isinstance(value, ok):
            raise InputError(f"expected {kind}, got {value!r}", source=path, field=f"service.{key}")
        low = SERVICE_MINIMA.get(key)
        if low is not None and not (isinstance(value, (int, float)) and value >= low):  # NaN too
            raise InputError(
                f"must be at least {low}, got {value!r}", source=path, field=f"service.{key}"
            )
    sites = []
    for site_id, body in doc.get("sites", {}).items():
        where = f"{path} [sites.{site_id}]"
        if not isinstance(body, dict) or "lanes" not in body:
            raise InputError(
                "a site needs 'lanes' (a GeoJSON lane map)", source=where, field="lanes"
            )
        extra = set(body) - {"lanes", "preset", "georef", "cameras", "model", "alerts"}
        if extra:
            raise InputError("unknown key", source=where, field=min(extra))
        lanes = (path.parent / body["lanes"]).resolve()
        site_preset = body.get("preset", preset)
        if isinstance(site_preset, str) and site_preset.endswith(".toml"):
            site_preset = str((path.parent / site_preset).resolve())
        files = {k: (path.parent / body[k]).resolve() for k in ("cameras", "model") if k in body}
        sites.append(
            make_site(
                site_id,
                lanes,
                site_preset,
                body.get("georef"),
                **files,
                alerts=body.get("alerts"),
                source=where,
            )
        )
    return dict(svc), sites
