"""Prometheus metrics of one service instance (its own registry; ``GET /metrics``).

Per site: frames accepted and refused (by HTTP status), detector lag (wall minus data clock at
the last processed frame, s), per-frame detector time and frame-in -> events-stored time
(histograms, s), the CPU time of the frame path by stage (parse, log, detect, book, commit).
Per sink: delivery latency (event stored -> delivered, s) and backlog. Events
by type and change; conflicts by site, type and severity. Backlogs are read from the store at
scrape time.
"""

from __future__ import annotations

from collections.abc import Callable

from prometheus_client import CollectorRegistry, Counter, Gauge, Histogram, generate_latest

#: Histogram buckets (s) for per-frame and delivery times.
BUCKETS_S = (0.0005, 0.001, 0.0025, 0.005, 0.01, 0.02, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 10.0)


class Metrics:
    """The instruments; :meth:`observe` is the one entry the pipeline calls."""

    def __init__(self) -> None:
        self.registry = reg = CollectorRegistry()
        self.frames_in = Counter(
            "roadwatch_frames_accepted", "Frames accepted", ["site"], registry=reg
        )
        self.frames_refused = Counter(
            "roadwatch_frames_refused", "Requests refused", ["site", "status"], registry=reg
        )
        self.lag = Gauge(
            "roadwatch_detector_lag_seconds", "Wall minus data clock at the last frame", ["site"],
            registry=reg,
        )  # fmt: skip
        self.detect_s = Histogram(
            "roadwatch_detect_seconds", "Detector CPU time per frame (its worker thread's)", ["site"], buckets=BUCKETS_S,
            registry=reg,
        )  # fmt: skip
        self.stored_s = Histogram(
            "roadwatch_frame_to_stored_seconds", "Frame accepted -> its events stored", ["site"],
            buckets=BUCKETS_S, registry=reg,
        )  # fmt: skip
        self.delivery_s = Histogram(
            "roadwatch_delivery_seconds", "Event version stored -> delivered", ["sink"],
            buckets=BUCKETS_S, registry=reg,
        )  # fmt: skip
        self.backlog = Gauge(
            "roadwatch_outbox_backlog", "Versions not yet delivered", ["sink"], registry=reg
        )
        self.verify_s = Histogram(
            "roadwatch_verify_seconds", "Image verifier time per candidate", ["site"],
            buckets=BUCKETS_S, registry=reg,
        )  # fmt: skip
        self.images_in = Counter(
            "roadwatch_images_accepted", "Camera images accepted", ["site", "camera"], registry=reg
        )
        self.events = Counter(
            "roadwatch_event_changes", "Event versions written", ["type", "change"], registry=reg
        )
        self.conflicts = Counter(
            "roadwatch_conflicts", "Conflicts found (surrogate safety measures)",
            ["site", "type", "severity"], registry=reg,
        )  # fmt: skip
        self.cpu_s = Counter(
            "roadwatch_cpu_seconds",
            "CPU seconds of the frame path by stage (parse, log, detect, book, commit; the "
            "thread's own time)",
            ["stage"],
            registry=reg,
        )

    def observe(self, name: str, key: str, value: float) -> None:
        """``name``: ``detect_seconds``, ``frame_to_stored_seconds``, ``verify_seconds`` (key: site),
        ``delivery_seconds`` (key: sink), ``cpu_seconds`` (key: the frame path's stage) or
        ``event`` (key ``type|change``) or ``conflict`` (key ``site|type|severity``)."""
        if name == "detect_seconds":
            self.detect_s.labels(key).observe(value)
        elif name == "frame_to_stored_seconds":
            self.stored_s.labels(key).observe(value)
        elif name == "verify_seconds":
            self.verify_s.labels(key).observe(value)
        elif name == "delivery_seconds":
            self.delivery_s.labels(key).observe(value)
        elif name == "cpu_seconds":
            self.cpu_s.labels(key).inc(value)
        elif name == "event":
            typ, change = key.split("|")
            self.events.labels(typ, change).inc(value)
        elif name == "conflict":
            site, typ, severity = key.split("|")
            self.conflicts.labels(site, typ, severity).inc(value)

    def render(self, backlog: Callable[[], dict[str, int]], lags: dict[str, float | None]) -> bytes:
        for sink, n in backlog().items():
            self.backlog.labels(sink).set(n)
        for site, lag in lags.items():
            if lag is not None:
                self.lag.labels(site).set(lag)
        return generate_latest(self.registry)
