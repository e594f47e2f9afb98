"""``roadwatch serve``: the live incident service (contract section 5), a thin layer over the core.

Frames come in over HTTP (or the WebSocket stream, or a replay), are written to a durable frame
log, run through one :class:`~roadwatch.pipeline.stream.StreamDetector` per site, and every change
of an event is kept as a new version in the store together with its outbox rows; dispatchers
deliver the outbox to webhooks and MQTT, the API serves events, history and Server-Sent Events.

Modules: :mod:`.settings` (typed service settings, TOML sites), :mod:`.frames` (frame parsing
and validation), :mod:`.book` (detector updates -> stable events with versions), :mod:`.store`
and :mod:`.schema` (SQLite / PostgreSQL, versioned migrations), :mod:`.site` (per-site worker,
checkpoints, restart), :mod:`.dispatch` (outbox dispatchers), :mod:`.security` (tokens),
:mod:`.app` (routes), :mod:`.metrics`, :mod:`.replay`.
"""
