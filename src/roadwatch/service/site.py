"""One site's live pipeline: accept frames durably, run its detector in a worker thread, keep
its events, checkpoint the detector, and continue exactly where it was after a restart.

Accepting (:meth:`SiteRunner.accept`) checks the order against the last accepted frame (409),
the room in the bounded queue (503), writes the frames to the store's frame log and only then
queues them. The worker pushes each frame into the
:class:`~roadwatch.pipeline.stream.StreamDetector`, turns the updates into versions
(:class:`~roadwatch.service.book.EventBook`) and commits them with the site's last processed
frame time in one transaction. Every ``checkpoint_every_s`` of data time the detector's state is
pickled into the same transaction. On start the runner loads the checkpoint and replays the
logged frames after it; the updates of frames that were processed before (up to the stored last
processed time) are already in the store and are dropped, so no change is recorded twice and an
incident in progress keeps its id.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import pickle
import queue
import threading
import time
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from functools import partial
from typing import Any

import cloudpickle
import numpy as np

from roadwatch.pipeline.detect import StreamDetector
from roadwatch.pipeline.stages import join_stops
from roadwatch.pipeline.stream import STATE_LAYOUT
from roadwatch.service.alert_rules import AlertGate, AlertRules, parse_rules
from roadwatch.service.book import Change, EventBook, Incident, iso_utc, raised_time
from roadwatch.service.cameras import SiteVision, verdict_of
from roadwatch.service.frames import Frame, first_disorder, parse_frame
from roadwatch.service.settings import ServiceSettings, SiteSpec
from roadwatch.service.store import DuplicateFrames, LeaseLost, Store, StoreFull

log = logging.getLogger("roadwatch.service")

#: Frames the worker takes from its queue per transaction at most.
BATCH_FRAMES = 256
#: Frames read from the log per query while catching up.
REPLAY_CHUNK = 2000
#: Frames pushed into a throwaway detector at start (loads the compiled kernels).
WARM_UP_FRAMES = 3
#: Wall time (s) over which the ingest rate is measured.
RATE_WINDOW_S = 10.0
#: Longest wait (s) of a shared site's worker between looks at the frame log (frames another
#: instance accepted; frames accepted here wake it at once).
LOG_POLL_S = 0.05
#: Arrival times kept for the latency metric of a shared site (frames accepted here).
ARRIVALS_KEPT = 10_000
#: Wall time (s) between looks for alert rules changed through another instance.
RULES_POLL_S = 2.0


#: The detectors of all sites of a process push one frame at a time: they hold the GIL anyway
#: (numpy on small arrays, numba kernels compiled without ``nogil``), and threads that contend
#: for it cost every push two to three times its CPU time (measured on 2 cores: 8 site threads
#: pushing at once 2.8 ms of CPU per frame at 40 vehicles, one at a time 1.25 ms).
DETECTOR_LOCK = threading.Lock()


_VERIFIERS: list[ThreadPoolExecutor] = []
_VERIFIERS_LOCK = threading.Lock()


def verifier_pool(workers: int) -> ThreadPoolExecutor:
    """The process's verifier threads (``verify_workers``), shared by all sites: the model runs
    beside the detectors (onnxruntime and the JPEG decoder release the GIL while they work)."""
    with _VERIFIERS_LOCK:
        if not _VERIFIERS:
            _VERIFIERS.append(ThreadPoolExecutor(int(workers), thread_name_prefix="verifier"))
        return _VERIFIERS[0]


class Refused(Exception):
    """Frames not accepted: ``status`` 409 (order) or 503 (queue full), ``message`` one line."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status
        self.message = message


@dataclass
class _End:
    """Queue item: close the site's stream (the detector's finish), then signal ``done``."""

    done: threading.Event
    changes: int = 0


class SiteRunner:
    """The pipeline of one site (see the module docstring).

    ``sinks``: the outbox sinks every version is written for; ``notify()`` is called after each
    commit (wakes SSE streams and dispatchers); ``observe(name, value)`` feeds metrics."""

    def __init__(
        self,
        spec: SiteSpec,
        store: Store,
        settings: ServiceSettings,
        sinks: list[str],
        notify: Callable[[], None],
        observe: Callable[[str, str, float], None] | None = None,
        *,
        owner: str | None = None,
    ) -> None:
        self.spec = spec
        #: The token of this instance when the store is shared with other instances
        #: (:mod:`.leases`): frames then come from the shared log, commits are fenced.
        self.owner = owner
        self.shared = owner is not None
        #: Set when another instance took the site over: the worker stops, writing nothing.
        self.lost = False
        self._wake = threading.Event()
        self._arrived: dict[float, float] = {}
        self.id = spec.id
        self.store = store
        self.settings = settings
        self.sinks = sinks
        self.notify = notify
        self.observe = observe or (lambda *_: None)
        self.queue: queue.Queue = queue.Queue()
        self.accept_lock = threading.Lock()
        self.write_lock = threading.Lock()
        st = store.site_state(self.id)
        self.last_accepted: float | None = st.last_accepted_t
        self.frames = st.frames
        self.last_frame_at: float | None = None  # wall clock (Unix s) of the last accepted frame
        self.lag_s: float | None = None
        self.latest: dict[str, Any] | None = None  # the last processed frame (for live views)
        self._arrivals: deque[tuple[float, int]] = deque()
        self._stop = threading.Event()
        self._detector, self._checkpoint_t = self._load_detector(st.checkpoint, st.checkpoint_t)
        self._pushed_t = -math.inf if st.checkpoint_t is None else st.checkpoint_t
        self._recorded_t = -math.inf if st.last_processed_t is None else st.last_processed_t
        since = self._recorded_t - settings.keep_ended_s
        incidents = [Incident.restore(r) for r in store.incidents_of(self.id, since)]
        self.book = EventBook(
            self.id, settings.keep_ended_s, self._decorate, incidents,
            partial(join_stops, cfg=spec.config),
        )  # fmt: skip
        self.vision = (
            SiteVision(spec.cameras, spec.model, spec.config.vision, settings.image_buffer_bytes)
            if spec.cameras and spec.model is not None
            else None
        )
        stored = store.latest_alert_rules(self.id)
        self.alerts = AlertGate(spec.alerts if stored is None else parse_rules(stored["rules"]))
        self._rules_version = 0 if stored is None else stored["version"]
        self._rules_checked = time.monotonic()
        #: Incidents waiting for the verifier: id -> data time (s) their window is complete.
        self._pending: dict[str, float] = {}
        #: Incidents being verified: id -> (the verifier's work, data time (s) of its verdict).
        self._verifying: dict[str, tuple[Future, float]] = {}
        #: Conflicts found since the last commit (dicts of :class:`~roadwatch.rules.ssm.Conflict`).
        self._conflicts: list[dict[str, Any]] = []
        self._watch(incidents)
        self.error: str | None = None
        self._thread = threading.Thread(target=self._run, name=f"site-{self.id}", daemon=True)

    # ------------------------------------------------------------------ set-up
    def _new_detector(self) -> StreamDetector:
        return StreamDetector(self.spec.lanes, self.spec.config)

    def _load_detector(
        self, blob: bytes | None, t: float | None
    ) -> tuple[StreamDetector, float | None]:
        if blob is None:
            return self._new_detector(), t
        try:
            det = pickle.loads(blob)
        except Exception as err:  # a checkpoint of another roadwatch version
            log.warning(
                "site %s: checkpoint unreadable (%s); detector restarts empty", self.id, err
            )
            return self._new_detector(), t
        if getattr(det, "state_layout", None) != STATE_LAYOUT:
            log.warning(
                "site %s: checkpoint of another detector layout; it restarts empty", self.id
            )
            return self._new_detector(), t
        return det, t

    def _decorate(self, ev: dict[str, Any]) -> None:
        ref = self.spec.georef
        if ref is not None:
            lat, lon = ref.to_wgs84(ev["x"], ev["y"])
            ev["position"] = {"lat": round(float(lat), 7), "lon": round(float(lon), 7)}
            det = ev.get("details") or {}
            if det.get("tail_x") is not None and det.get("tail_y") is not None:
                # a queue's tail, the dangerous end of the queue (DENM / DATEX II locate it)
                lat, lon = ref.to_wgs84(det["tail_x"], det["tail_y"])
                ev["tail_position"] = {"lat": round(float(lat), 7), "lon": round(float(lon), 7)}

    def start(self) -> None:
        self._thread.start()

    def stop(self, timeout: float = 30.0) -> None:
        """Process what is queued, checkpoint, and end the worker."""
        self._stop.set()
        self._wake.set()
        if self._thread.is_alive():
            self._thread.join(timeout)

    # ------------------------------------------------------------------ ingest
    def accept(self, frames: list[Frame]) -> int:
        """Accept a whole body of frames durably or refuse it (:class:`Refused`). With a store
        shared by several instances the shared log's order check is the one that counts (other
        instances accept frames of this site too) and the owner's worker reads the frames from
        there; else they are queued for this instance's worker."""
        with self.accept_lock:
            # shared: the order against the last accepted frame is the store's to check
            k = first_disorder(frames, None if self.shared else self.last_accepted)
            if k is not None:
                prev = self.last_accepted if k == 0 else frames[k - 1].timestamp
                raise Refused(
                    409,
                    f"frame {k + 1}: field 'timestamp': {frames[k].timestamp!r} is not after "
                    f"{'the last accepted' if k == 0 else 'the previous'} {prev!r}",
                )
            if not self.shared and self.queue.qsize() + len(frames) > self.settings.queue_frames:
                raise Refused(503, f"site {self.id} is overloaded: its queue is full, retry later")
            c0 = time.thread_time()
            try:
                self.store.accept(self.id, frames)
            except DuplicateFrames as err:
                raise Refused(
                    409,
                    "field 'timestamp': the frame log holds it already"
                    if err.last is None
                    else f"frame 1: field 'timestamp': {frames[0].timestamp!r} is not after the "
                    f"last accepted {err.last!r}",
                ) from None
            except StoreFull as err:
                raise Refused(
                    507,
                    f"the store is full ({err}): nothing of this body was accepted; retry later",
                ) from None
            finally:
                self.observe("cpu_seconds", "log", time.thread_time() - c0)
            now = time.time()
            self.last_accepted = frames[-1].timestamp
            self.frames += len(frames)
            self.last_frame_at = now
            self._arrivals.append((now, len(frames)))
            t_in = time.perf_counter()
            if not self.shared:
                for fr in frames:
                    self.queue.put((fr, t_in))
                return len(frames)
            if len(self._arrived) < ARRIVALS_KEPT:
                for fr in frames:
                    self._arrived[fr.timestamp] = t_in
            self._wake.set()
        return len(frames)

    def fps(self) -> float:
        """Frames accepted per second over the last :data:`RATE_WINDOW_S` of wall time."""
        now = time.time()
        while self._arrivals and now - self._arrivals[0][0] > RATE_WINDOW_S:
            self._arrivals.popleft()
        return sum(n for _, n in self._arrivals) / RATE_WINDOW_S

    def end_stream(self, timeout: float = 60.0) -> int:
        """Close the site's stream as ``detect`` does at the end of a recording (every open
        event ends); returns the number of changes. The next frames start a fresh detector."""
        item = _End(threading.Event())
        self.queue.put((item, time.perf_counter()))
        if not item.done.wait(timeout):
            raise TimeoutError(f"site {self.id}: the stream did not end within {timeout} s")
        return item.changes

    # ------------------------------------------------------------------ worker
    def _warm_up(self) -> None:
        """Load the detector's compiled kernels on a throwaway detector (the first frames of a
        process would otherwise wait for them)."""
        det = self._new_detector()
        lane = self.spec.lanes.lanes[0]
        x0, y0 = (float(v) for v in lane.xy[0])
        for k in range(WARM_UP_FRAMES):
            det.push(k * 0.1, ["a", "b"], np.array([x0, x0 + 30.0]), np.array([y0, y0]))
        if self.vision is not None:  # the verifier's model, before the first candidate
            self.vision.warm_up()

    def _run(self) -> None:
        try:
            self._warm_up()
            self._catch_up()
            if self.shared:
                self._tail_log()
                return
            while True:
                try:
                    first = self.queue.get(timeout=0.1)
                except queue.Empty:
                    if self._stop.is_set():
                        break
                    continue
                items = [first]
                while len(items) < BATCH_FRAMES:
                    try:
                        items.append(self.queue.get_nowait())
                    except queue.Empty:
                        break
                self._process(items)
            self._commit([], force_checkpoint=True)
        except Exception as err:  # the worker must say why it stopped, once
            self.error = f"{type(err).__name__}: {err}"
            log.exception("site %s: worker stopped", self.id)

    def _tail_log(self) -> None:
        """The worker of a shared site: process the frames of the shared log as they come (and
        the stream ends in the order they were asked for, after the frames before them)."""
        drain_to: float | None = None  # on stop: the last frame accepted by then (s)
        while not self.lost:
            self._wake.wait(LOG_POLL_S)
            self._wake.clear()
            if self._stop.is_set() and drain_to is None:
                last = self.store.site_summaries().get(self.id, (None, 0, None))[0]
                drain_to = -math.inf if last is None else float(last)
            rows = self.store.frames_after(self.id, self._pushed_t, BATCH_FRAMES)
            if drain_to is not None:  # frames accepted after the stop: the next owner's
                rows = [r for r in rows if r[0] <= drain_to]
            if rows:
                items = [(parse_frame(b), self._arrived.pop(t, None)) for t, b in rows]
                self._process(items)
                continue
            ends = []
            while True:
                try:
                    ends.append(self.queue.get_nowait())
                except queue.Empty:
                    break
            if ends:
                self._process(ends)
            elif self._stop.is_set():
                break
        if not self.lost:
            self._commit([], force_checkpoint=True)

    def _catch_up(self) -> None:
        """Replay the logged frames after the checkpoint (see the module docstring)."""
        n = 0
        while True:
            rows = self.store.frames_after(self.id, self._pushed_t, REPLAY_CHUNK)
            if not rows:
                break
            self._process([(parse_frame(body), None) for _, body in rows])
            n += len(rows)
        if n:
            log.info("site %s: replayed %d logged frames after the checkpoint", self.id, n)

    def _process(self, items: list[tuple[Any, float | None]]) -> None:
        changes: list[Change] = []
        done: list[tuple[float, Frame]] = []
        with self.write_lock:
            for item, t_in in items:
                if isinstance(item, _End):
                    changes += self._finish()
                    self._commit(changes, force_checkpoint=True)
                    item.changes, changes = len(changes), []
                    item.done.set()
                    continue
                t = item.timestamp
                if t <= self._pushed_t:
                    continue  # replayed from the log already
                cols = item.columns()
                ids = cols.pop("track_id")
                with DETECTOR_LOCK:
                    t0 = time.thread_time()  # CPU time of this worker thread, not wall time
                    updates = self._detector.push(t, ids, cols.pop("x"), cols.pop("y"), **cols)
                    self._take_conflicts()
                    dt_cpu = time.thread_time() - t0
                self.observe("detect_seconds", self.id, dt_cpu)
                self.observe("cpu_seconds", "detect", dt_cpu)
                self._pushed_t = t
                self.latest = item.body
                if t_in is not None:
                    done.append((t_in, item))
                if t > self._recorded_t:
                    c0 = time.thread_time()
                    new = self.book.apply(updates, t)
                    self._watch([ch.incident for ch in new])
                    # routed now, so a stop held for its lane's standing time is timed from
                    # this frame on, not from the commit after the batch
                    changes += self._routed(new + self._verify_due() + self._standing_due(t))
                    self.observe("cpu_seconds", "book", time.thread_time() - c0)
            if self._pushed_t > self._recorded_t or changes or self._conflicts:
                c0 = time.thread_time()
                self._commit(changes)
                self.observe("cpu_seconds", "commit", time.thread_time() - c0)
        now = time.perf_counter()
        for t_in, _ in done:
            self.observe("frame_to_stored_seconds", self.id, now - t_in)
        if self.latest is not None and self.last_frame_at is not None:
            self.lag_s = time.time() - float(self.latest["timestamp"])

    def _standing_due(self, t: float) -> list[Change]:
        """Versions of the open stops that the alert rules held for their lane's standing time
        and that have stood long enough at ``t`` (s): those versions alert."""
        due = self.alerts.due
        if not due:
            return []
        out = []
        for iid in [i for i, at in due.items() if t >= at]:
            del due[iid]
            inc = self.book.incidents.get(iid)
            ch = None if inc is None else self.book.extend(inc, t)
            if ch is not None:
                out.append(ch)
        return out

    # ------------------------------------------------------------------ live hybrid
    def _watch(self, incidents: list[Incident]) -> None:
        """Queue the incidents the verifier checks (a candidate type, counting or an accident
        to re-check, no verdict yet) until their window is complete."""
        if self.vision is None:
            return
        cfg = self.vision.config
        for inc in incidents:
            if inc.verdict is not None or inc.id in self._pending:
                continue
            ev = inc.raw()
            recheck = ev.type == "accident" and cfg.check_withdrawn
            if ev.type in self.vision.types and (ev.counts or recheck):
                self._pending[inc.id] = raised_time(ev) + cfg.window_after_s

    def _verify_due(self) -> list[Change]:
        """Hand the queued incidents whose window the data clock has passed to the verifier
        threads; the verdicts due (``verdict_after_s`` later) as changes."""
        vis = self.vision
        if vis is None:
            return []
        for iid, due in list(self._pending.items()):
            if self._pushed_t < due:
                continue
            del self._pending[iid]
            inc = self.book.incidents.get(iid)
            if inc is None:
                continue
            raw = inc.raw()
            bodies = self.store.frames_between(self.id, *vis.window(raised_time(raw)))
            work = verifier_pool(self.settings.verify_workers).submit(self._verify, raw, bodies)
            self._verifying[iid] = (work, due + self.settings.verdict_after_s)
        return self._verdicts(self._pushed_t)

    def _verify(self, raw: Any, bodies: list[dict[str, Any]]) -> tuple[list[Any], int]:
        """A verifier thread's work: the verdict on one candidate."""
        assert self.vision is not None
        t0 = time.perf_counter()
        try:
            return self.vision.verify(raw, bodies)
        finally:
            self.observe("verify_seconds", self.id, time.perf_counter() - t0)

    def _verdicts(self, t: float) -> list[Change]:
        """The verdicts due at data time ``t`` (s) as new versions; waits for a verdict still
        being worked out (its error, if any, is raised here)."""
        out = []
        for iid, (work, at) in list(self._verifying.items()):
            if t < at:
                continue
            del self._verifying[iid]
            events, n_images = work.result()
            inc = self.book.incidents.get(iid)
            ch = (
                None
                if inc is None
                else self.book.apply_verdict(inc, verdict_of(events, n_images), self._pushed_t)
            )
            if ch is not None:
                out.append(ch)
        return out

    def add_image(self, camera: str, t: float, data: bytes) -> int:
        """Buffer a camera image (see :mod:`.cameras`); returns the camera's buffered count."""
        if self.vision is None or camera not in self.vision.rings:
            raise KeyError(camera)
        ring = self.vision.rings[camera]
        ring.add(t, data)
        return len(ring)

    def _take_conflicts(self) -> None:
        """The detector's new conflicts, stored with the next commit (replayed frames give
        them again; the store keeps one of each)."""
        for c in self._detector.take_conflicts():
            self._conflicts.append(dataclasses.asdict(c))
            self.observe("conflict", f"{self.id}|{c.type}|{c.severity}", 1.0)

    def _finish(self) -> list[Change]:
        final = self._detector.finish()
        self._take_conflicts()
        verdicts = self._routed(self._verdicts(math.inf))  # those still being worked out
        changes = verdicts + self.book.finish(final, self._pushed_t)
        self._detector = self._new_detector()
        return changes

    def _commit(self, changes: list[Change], force_checkpoint: bool = False) -> None:
        """Store the changes, the last processed time and (when due) a checkpoint in one
        transaction. Frames without changes need no transaction of their own until a
        checkpoint is due: all that a restart relies on is that the changes of every frame up
        to the stored last processed time are stored, and the frames after it are replayed from
        the checkpoint (the detector is deterministic, so they make no changes again)."""
        t = self._pushed_t
        if not math.isfinite(t):
            return
        changes = self._routed(changes)
        blob = None
        every = self.settings.checkpoint_every_s
        due = force_checkpoint or self._checkpoint_t is None or t - self._checkpoint_t >= every
        if due:
            try:
                blob = cloudpickle.dumps(self._detector)
            except Exception as err:  # state the pickler cannot take: the log is then kept whole
                log.warning(
                    "site %s: no checkpoint (%s); a restart replays the frame log", self.id, err
                )
                self._checkpoint_t = t  # tried again after checkpoint_every_s
        if changes or due or self._conflicts:
            try:
                self.store.commit_processed(
                    self.id, t, changes, self.sinks, blob, self.owner, self._conflicts
                )
                self._conflicts = []
            except LeaseLost as err:
                self.lost = True
                log.warning("site %s: %s; this instance stops processing it", self.id, err)
                return
        self._recorded_t = max(self._recorded_t, t)
        if blob is not None:
            old = self._checkpoint_t
            self._checkpoint_t = t
            keep = t - self.settings.frame_log_keep_s
            if old is not None and keep > -math.inf:
                self.store.prune_frames(self.id, min(keep, t))
            if self.settings.frame_log_max_bytes > 0:
                self.store.prune_frames_to_bytes(self.id, self.settings.frame_log_max_bytes, t)
            if self.settings.keep_history_days > 0:
                cutoff = time.time() - self.settings.keep_history_days * 86400.0
                self.store.prune_history(self.id, iso_utc(cutoff), cutoff)
        for ch in changes:
            self.observe("event", f"{ch.event['type']}|{ch.change}", 1.0)
        if changes:
            self.notify()

    # ------------------------------------------------------------------ operator
    def operator_action(self, incident_id: str, state: str, note: str | None) -> dict[str, Any]:
        """A new version with the operator's state (see :meth:`EventBook.operator_action`)."""
        with self.write_lock:
            inc = self.book.incidents.get(incident_id)
            if inc is None:
                row = self.store.incident(incident_id)
                if row is None:
                    raise KeyError(incident_id)
                inc = Incident.restore(row)
            ch = self._routed([self.book.operator_action(inc, state, note)])[0]
            self.store.commit_changes([ch], self.sinks, self.id, self.owner)
        self.notify()
        return ch.event

    # ------------------------------------------------------------------ alert rules
    def _routed(self, changes: list[Change]) -> list[Change]:
        """The changes with the sinks the site's alert rules send them to, each event marked
        (``alert``: sent, or why not); changes marked already pass as they are."""
        if not changes:
            return changes
        if self.shared and time.monotonic() - self._rules_checked >= RULES_POLL_S:
            self._rules_checked = time.monotonic()
            stored = self.store.latest_alert_rules(self.id)
            if stored is not None and stored["version"] != self._rules_version:
                self.set_alert_rules(parse_rules(stored["rules"]), stored["version"])
        now = time.time()
        out = []
        for ch in changes:
            if "alert" in ch.event:  # routed already (when it was made)
                out.append(ch)
                continue
            sinks, mark = self.alerts.route(ch.incident.id, ch.event, self.sinks, now)
            ch.event["alert"] = mark
            out.append(dataclasses.replace(ch, sinks=tuple(sinks)))
        return out

    def set_alert_rules(self, rules: AlertRules, version: int) -> None:
        """Apply new alert rules from the next change on (decisions already taken for an
        incident are taken again under the new rules)."""
        self.alerts = AlertGate(rules)
        self._rules_version = version

    @property
    def alive(self) -> bool:
        return self._thread.is_alive()
