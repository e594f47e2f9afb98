"""Many recordings: one detector run per recording, in parallel, resumable, merged at the end.

The work unit is one recording (:func:`process_recording`: read → detect → counts). Each one
writes ``OUT/recordings/<key>/events.jsonl`` and, last, a ``done.json`` manifest holding the
input's size and mtime, a hash of the detector configuration, the lane map's fingerprint and
the counts; all writes are atomic. A rerun skips every recording whose manifest matches, so an
interrupted run (crash, Ctrl-C) resumes where it stopped. Runs locally on a process pool or on a
Dask distributed cluster; the results are the same. At the end all events are merged into one
Parquet dataset (``OUT/events.parquet``, partitioned by event type) and a field-run summary is
written to ``OUT/summary.json``.
"""

from __future__ import annotations

import glob
import hashlib
import multiprocessing
import os
import re
import signal
import time
from collections import Counter
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field, replace
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import orjson

import roadwatch
from roadwatch.classes import VEHICLE_CODES
from roadwatch.errors import InputError
from roadwatch.events import Event
from roadwatch.io.atomic import atomic_path
from roadwatch.io.events import read_events, write_events
from roadwatch.io.events_dataset import (
    UNIX_TIME_MIN_S,
    events_table,
    utc_date,
    write_events_dataset,
)
from roadwatch.io.scenario_dir import LANES_FILE
from roadwatch.recording import Recording

#: File suffixes that are recordings by themselves.
RECORDING_SUFFIXES: tuple[str, ...] = (".csv", ".parquet", ".pq", ".bag", ".mcap")
RECORDINGS_DIR = "recordings"
EVENTS_NAME = "events.jsonl"
DONE_NAME = "done.json"
DATASET_NAME = "events.parquet"
#: Per recording (``--stats``) and merged over the batch: ``roadwatch stats``' two tables.
TRAFFIC_NAME, CONFLICTS_NAME = "traffic.csv", "conflicts.csv"
#: The merged tables (with the recording's name and the UTC day of each row).
TRAFFIC_DATASET, CONFLICTS_DATASET = "traffic.parquet", "conflicts.parquet"
#: s: the interval of ``batch --stats``' traffic figures by default (15 min, as counting
#: studies bin them).
STATS_INTERVAL_S = 900.0
SUMMARY_NAME = "summary.json"
#: Bumped when the manifest layout changes (older manifests then count as not done).
MANIFEST_VERSION = 1
#: Bytes of a ``.json`` file read to recognise OpenLABEL.
_SNIFF_BYTES = 4096
_KEY_HASH_CHARS = 12
_KEY_MAX_CHARS = 80
_S_PER_HOUR = 3600.0
#: Modules imported once by the forkserver, so pool workers start with them loaded.
FORKSERVER_PRELOAD: list[str] = [
    "roadwatch.runners.batch",
    "roadwatch.io.inputs",
    "roadwatch.io.bags",
    "roadwatch.io.table",
    "roadwatch.io.lanes",
    "roadwatch.pipeline.detect",
]
#: s to wait for a Dask scheduler to answer.
DASK_CONNECT_TIMEOUT_S = 10.0
#: Dask config for clusters that run roadwatch: the nanny's default worker environment sets
#: ``MALLOC_TRIM_THRESHOLD_``, which fixes glibc's mmap threshold and makes every numpy
#: temporary a fresh mmap: detection then runs ~2x slower. Use with ``dask.config.set(...)``
#: around ``LocalCluster`` (or run ``dask worker --no-nanny``).
DASK_CONFIG: dict[str, Any] = {
    "distributed.nanny.pre-spawn-environ": {
        "OMP_NUM_THREADS": 1,
        "MKL_NUM_THREADS": 1,
        "OPENBLAS_NUM_THREADS": 1,
    }
}


# ---------------------------------------------------------------------------- inputs
def collect_inputs(specs: Sequence[str | Path], *, exclude: Path | None = None) -> list[Path]:
    """Expand files, folders (recursively), globs and ``@list.txt`` files into recordings.

    A folder with ``metadata.yaml`` is one ROS2 bag; a folder with several OpenLABEL ``.json``
    files is one per-frame OpenLABEL recording; ``.csv .parquet .pq .bag .mcap`` files and single
    OpenLABEL ``.json`` files are recordings. Paths under ``exclude`` (the output folder) and
    hidden entries are skipped. An explicit file is always taken. Sorted, without duplicates.
    """
    found: dict[Path, None] = {}
    for spec in specs:
        for p in _expand(str(spec), Path.cwd()):
            rp = p.resolve()
            if exclude is not None and _under(rp, exclude.resolve()):
                continue
            found.setdefault(rp, None)
    return sorted(found)


def _under(p: Path, root: Path) -> bool:
    return p == root or root in p.parents


def _expand(spec: str, base: Path) -> Iterator[Path]:
    if spec.startswith("@"):
        listing = Path(spec[1:])
        listing = listing if listing.is_absolute() else base / listing
        try:
            lines = listing.read_text(encoding="utf-8").splitlines()
        except OSError as err:
            raise InputError(f"cannot read input list ({err.strerror})", source=listing) from None
        for line in lines:
            line = line.strip()
            if line and not line.startswith("#"):
                yield from _expand(line, listing.parent)
        return
    path = Path(spec)
    path = path if path.is_absolute() else base / path
    if any(ch in spec for ch in "*?["):
        matches = sorted(glob.glob(str(path), recursive=True))
        if not matches:
            raise InputError("pattern matches nothing", source=spec)
        for m in matches:
            yield from _expand_path(Path(m), explicit=True)
        return
    if not path.exists():
        raise InputError("no such file or folder", source=path)
    yield from _expand_path(path, explicit=True)


def _is_openlabel(path: Path) -> bool:
    try:
        with path.open("rb") as fh:
            head = fh.read(_SNIFF_BYTES)
    except OSError:
        return False
    return head.lstrip()[:1] == b"{" and b'"openlabel"' in head


def _expand_path(path: Path, *, explicit: bool) -> Iterator[Path]:
    if path.is_file():
        if explicit or path.suffix.lower() in RECORDING_SUFFIXES:
            yield path
        return
    if not path.is_dir():
        return
    if (path / "metadata.yaml").is_file():
        yield path
        return
    entries = sorted(p for p in path.iterdir() if not p.name.startswith("."))
    labels = [
        p for p in entries if p.is_file() and p.suffix.lower() == ".json" and _is_openlabel(p)
    ]
    if len(labels) > 1:
        yield path
        return
    yield from labels
    for p in entries:
        if p.is_dir() or p.suffix.lower() in RECORDING_SUFFIXES:
            yield from _expand_path(p, explicit=False)


def recording_key(path: Path) -> str:
    """Stable output folder name of a recording: readable stem plus a hash of its full path."""
    stem = f"{path.parent.name}_{path.stem}" if path.parent.name else path.stem
    stem = re.sub(r"[^A-Za-z0-9._-]+", "_", stem).strip("._")[:_KEY_MAX_CHARS] or "recording"
    digest = hashlib.sha1(str(path.resolve()).encode()).hexdigest()[:_KEY_HASH_CHARS]
    return f"{stem}-{digest}"


def lanes_for(path: Path, lanes: str | Path | None) -> Path | None:
    """The lane map for a recording: ``lanes`` if given, else ``lanes.geojson`` beside it (or,
    for a folder recording, inside it)."""
    if lanes is not None:
        return Path(lanes).resolve()
    for folder in ((path,) if path.is_dir() else ()) + (path.parent,):
        cand = folder / LANES_FILE
        if cand.is_file():
            return cand.resolve()
    return None


def _stat(path: Path) -> dict[str, Any]:
    """Size (bytes, summed over a folder) and latest mtime (ns) of a file or folder."""
    if path.is_dir():
        size, mtime = 0, path.stat().st_mtime_ns
        for p in path.rglob("*"):
            if p.is_file():
                st = p.stat()
                size += st.st_size
                mtime = max(mtime, st.st_mtime_ns)
        return {"size": size, "mtime_ns": mtime}
    st = path.stat()
    return {"size": st.st_size, "mtime_ns": st.st_mtime_ns}


def config_hash(config: str | Path) -> str:
    """SHA-256 of the detector configuration's values (not of its file text)."""
    from roadwatch.config import load_config

    data = load_config(config).as_dict()
    return hashlib.sha256(orjson.dumps(data, option=orjson.OPT_SORT_KEYS)).hexdigest()


# ---------------------------------------------------------------------------- one recording
@dataclass(frozen=True)
class RecordingResult:
    """What one recording gave: its events and the counts the summary needs.

    ``duration_s`` s from first to last detection; ``start_time`` s (the recording's clock);
    ``n_vehicles`` tracks of vehicle classes; ``salvaged``: what a damaged file gave (the
    line of :class:`~roadwatch.io.salvage.Salvage`; None when the file was whole).
    """

    events: tuple[Event, ...]
    duration_s: float
    start_time: float
    n_frames: int
    n_detections: int
    n_tracks: int
    n_vehicles: int
    salvaged: str | None = None
    #: With ``stats``: the rows of ``roadwatch stats``' tables (:mod:`roadwatch.traffic.tables`).
    traffic: tuple[dict[str, Any], ...] = ()
    conflicts: tuple[dict[str, Any], ...] = ()

    @classmethod
    def of(
        cls, rec: Recording, events: Sequence[Event], salvaged: str | None = None
    ) -> RecordingResult:
        """The events of ``rec`` and its counts."""
        first = rec.track_offsets[:-1][np.diff(rec.track_offsets) > 0]
        return cls(
            events=tuple(events),
            duration_s=rec.duration_s,
            start_time=float(rec.timestamp.min()),
            n_frames=rec.n_frames,
            n_detections=rec.n_rows,
            n_tracks=rec.n_tracks,
            n_vehicles=int(np.isin(rec.cls[first], VEHICLE_CODES).sum()),
            salvaged=salvaged,
        )


@lru_cache(maxsize=4)
def _config(config: str) -> Any:
    from roadwatch.config import load_config

    return load_config(config)


@lru_cache(maxsize=8)
def _lanes(path: str, _mtime_ns: int) -> Any:
    from roadwatch.io.lanes import read_lanes

    return read_lanes(path)


def process_recording(
    path: str | Path,
    lanes_path: str | Path | None = None,
    config_name: str = "default",
    read_options: Mapping[str, Any] | None = None,
    stats_interval_s: float = 0.0,
) -> RecordingResult:
    """Read one recording, run the detector on it, count what the summary needs; with
    ``stats_interval_s`` (s) also its traffic statistics (mid-view cross-section, that
    interval) and conflicts."""
    from roadwatch.io.inputs import open_recording
    from roadwatch.pipeline.batch import run_stages
    from roadwatch.pipeline.stages import final_events

    if lanes_path is None:
        raise InputError(
            f"no lane map (give one, or put {LANES_FILE} beside the recording)", source=path
        )
    opened = open_recording(path, **dict(read_options or {}))
    rec = opened.recording
    salvage = None if opened.bag is None else opened.bag.salvage
    lp = Path(lanes_path)
    lanes = _lanes(str(lp), lp.stat().st_mtime_ns if lp.exists() else 0)
    cfg = _config(str(config_name))
    rows, stage_events = run_stages(rec, lanes, cfg)  # its features serve the stats too
    events = final_events(stage_events, cfg)
    res = RecordingResult.of(rec, events, None if salvage is None else salvage.line())
    if stats_interval_s <= 0:
        return res
    from roadwatch.traffic.detectors import default_detector
    from roadwatch.traffic.tables import conflict_rows, traffic_rows

    traffic = traffic_rows(rec, lanes, [default_detector(lanes)], stats_interval_s, cfg)
    conflicts = conflict_rows(rec, lanes, cfg, features=rows.feat)
    return replace(res, traffic=tuple(traffic), conflicts=tuple(conflicts))


Process = Callable[[str, "str | None", str, Mapping[str, Any]], RecordingResult]


@dataclass(frozen=True)
class Task:
    """One unit of work (picklable): the recording, where its outputs go, how to process it."""

    input: str
    key: str
    out_dir: str
    lanes: str | None
    config: str
    read_options: tuple[tuple[str, Any], ...]
    fingerprint: Mapping[str, Any]
    process: Process = process_recording
    #: s: write the recording's traffic statistics (this interval) and conflicts; 0: no.
    stats_interval_s: float = 0.0

    @property
    def folder(self) -> Path:
        return Path(self.out_dir) / RECORDINGS_DIR / self.key


@dataclass(frozen=True)
class Outcome:
    """The result of one task as the runner reports it. ``status``: ``done`` (processed now),
    ``skipped`` (done in an earlier run) or ``failed`` (``error`` says why, one line)."""

    input: str
    key: str
    status: str
    error: str | None = None
    duration_s: float = 0.0
    start_time: float | None = None
    n_frames: int = 0
    n_detections: int = 0
    n_tracks: int = 0
    n_vehicles: int = 0
    events_by_type: Mapping[str, int] = field(default_factory=dict)
    wall_s: float = 0.0
    salvaged: str | None = None

    @property
    def ok(self) -> bool:
        return self.status != "failed"


def _one_line(err: BaseException) -> str:
    text = " ".join(str(err).split())
    if isinstance(err, InputError):
        return text
    return f"{type(err).__name__}: {text}" if text else type(err).__name__


def run_task(task: Task) -> Outcome:
    """Process one recording and write its outputs; a failure is reported, never raised."""
    t0 = time.perf_counter()
    folder = task.folder
    (folder / DONE_NAME).unlink(missing_ok=True)
    try:
        extra = {"stats_interval_s": task.stats_interval_s} if task.stats_interval_s > 0 else {}
        res = task.process(task.input, task.lanes, task.config, dict(task.read_options), **extra)
        events = list(res.events)
        write_events(folder / EVENTS_NAME, events)
        if task.stats_interval_s > 0:
            from roadwatch.io.rows import write_rows
            from roadwatch.traffic.tables import CONFLICT_COLUMNS, TRAFFIC_COLUMNS

            write_rows(res.traffic, TRAFFIC_COLUMNS, folder / TRAFFIC_NAME)
            write_rows(res.conflicts, CONFLICT_COLUMNS, folder / CONFLICTS_NAME)
        counts = Counter(e.type for e in events if e.counts)
        outcome = Outcome(
            input=task.input,
            key=task.key,
            status="done",
            duration_s=float(res.duration_s),
            start_time=float(res.start_time),
            n_frames=int(res.n_frames),
            n_detections=int(res.n_detections),
            n_tracks=int(res.n_tracks),
            n_vehicles=int(res.n_vehicles),
            events_by_type=dict(sorted(counts.items())),
            wall_s=time.perf_counter() - t0,
            salvaged=res.salvaged,
        )
        manifest = {
            "manifest_version": MANIFEST_VERSION,
            "fingerprint": dict(task.fingerprint),
            "outcome": asdict(outcome),
        }
        with atomic_path(folder / DONE_NAME) as tmp:
            tmp.write_bytes(orjson.dumps(manifest, option=orjson.OPT_INDENT_2))
        return outcome
    except Exception as err:
        return Outcome(
            input=task.input,
            key=task.key,
            status="failed",
            error=_one_line(err),
            wall_s=time.perf_counter() - t0,
        )


def finished(task: Task) -> Outcome | None:
    """The earlier outcome if the task's outputs are complete and match its fingerprint."""
    done = task.folder / DONE_NAME
    if not done.is_file() or not (task.folder / EVENTS_NAME).is_file():
        return None
    try:
        manifest = orjson.loads(done.read_bytes())
        if manifest.get("manifest_version") != MANIFEST_VERSION:
            return None
        if manifest.get("fingerprint") != orjson.loads(orjson.dumps(dict(task.fingerprint))):
            return None
        data = dict(manifest["outcome"])
        data.update(status="skipped", input=task.input, key=task.key)
        return Outcome(**data)
    except (orjson.JSONDecodeError, KeyError, TypeError, OSError):
        return None


# ---------------------------------------------------------------------------- executors
def _ignore_sigint() -> None:
    """Pool workers leave Ctrl-C to the parent, which stops handing out work."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _run_local(tasks: Sequence[Task], workers: int) -> Iterator[Outcome]:
    if workers <= 1 or len(tasks) <= 1:
        for t in tasks:
            yield run_task(t)
        return
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(FORKSERVER_PRELOAD)
    pool = ProcessPoolExecutor(
        max_workers=min(workers, len(tasks)), mp_context=ctx, initializer=_ignore_sigint
    )
    futures: dict[Any, Task] = {}
    try:
        for t in tasks:
            futures[pool.submit(run_task, t)] = t
        for fut in as_completed(futures):
            yield _result(fut, futures[fut])
    except BaseException:
        # cancel here: once this frame is gone the pool object may be collected before its
        # manager thread gets to cancel_futures, and it would then run every queued task
        for fut in futures:
            fut.cancel()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def _result(fut: Any, task: Task) -> Outcome:
    try:
        return fut.result()
    except Exception as err:  # the worker itself died (e.g. out of memory)
        return Outcome(input=task.input, key=task.key, status="failed", error=_one_line(err))


def _run_dask(tasks: Sequence[Task], address: str) -> Iterator[Outcome]:
    try:
        from dask.distributed import Client
        from dask.distributed import as_completed as dask_completed
    except ImportError:
        raise InputError(
            "--scheduler needs dask.distributed (pip install 'roadwatch[dask]')", source=address
        ) from None
    try:
        client = Client(address, timeout=f"{DASK_CONNECT_TIMEOUT_S}s")
    except (OSError, TimeoutError, ValueError) as err:
        raise InputError(
            f"cannot connect to the Dask scheduler ({_one_line(err)})", source=address
        ) from None
    futures: list[Any] = []
    try:
        futures = client.map(run_task, list(tasks), pure=False)
        index = {f.key: t for f, t in zip(futures, tasks, strict=True)}
        for fut in dask_completed(futures):
            yield _result(fut, index[fut.key])
    except BaseException:
        if futures:
            client.cancel(futures)
        raise
    finally:
        client.close()


# ---------------------------------------------------------------------------- the batch
@dataclass(frozen=True)
class BatchSummary:
    """The field-run summary: recordings, hours, unique vehicles, events by type, failures."""

    recordings: int
    processed: int
    skipped: int
    failed: int
    hours: float
    days: int | None
    unique_vehicles: int
    tracks: int
    detections: int
    events: int
    events_by_type: Mapping[str, int]
    failures: tuple[tuple[str, str], ...]
    wall_s: float
    out_dir: str
    salvaged: tuple[tuple[str, str], ...] = ()

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["failures"] = [{"input": i, "error": e} for i, e in self.failures]
        d["salvaged"] = [{"input": i, "salvaged": line} for i, line in self.salvaged]
        d["recording_hours_per_hour"] = (
            self.hours * _S_PER_HOUR / self.wall_s if self.wall_s else None
        )
        return d


def plan(
    inputs: Sequence[str | Path],
    out_dir: str | Path,
    *,
    lanes: str | Path | None = None,
    config: str | Path = "default",
    read_options: Mapping[str, Any] | None = None,
    process: Process = process_recording,
    stats_interval_s: float = 0.0,
) -> list[Task]:
    """The tasks of a batch (one per recording found), with their fingerprints."""
    out = Path(out_dir).resolve()
    paths = collect_inputs(inputs, exclude=out)
    if not paths:
        raise InputError("no recordings found", source=", ".join(map(str, inputs)) or "<none>")
    chash = config_hash(config)
    options = tuple(
        sorted((k, str(v) if isinstance(v, Path) else v) for k, v in (read_options or {}).items())
    )
    # files named by read options (a bag field mapping): their changes count too
    option_files = {
        k: _stat(Path(v)) for k, v in options if isinstance(v, str) and Path(v).is_file()
    }
    tasks = []
    keys: set[str] = set()
    for p in paths:
        lp = lanes_for(p, lanes)
        if lp is not None and not lp.is_file():
            raise InputError("no such lane map", source=lp)
        key = recording_key(p)
        if key in keys:
            raise InputError(f"two inputs share the output name {key}", source=p)
        keys.add(key)
        fingerprint = {
            "input": str(p),
            **_stat(p),
            "config": chash,
            "lanes": None if lp is None else {"path": str(lp), **_stat(lp)},
            "read_options": [list(o) for o in options],
            "option_files": option_files,
            "roadwatch": roadwatch.__version__,
            **({"stats_interval_s": stats_interval_s} if stats_interval_s > 0 else {}),
        }
        tasks.append(
            Task(
                input=str(p),
                key=key,
                out_dir=str(out),
                lanes=None if lp is None else str(lp),
                config=str(config),
                read_options=options,
                fingerprint=fingerprint,
                process=process,
                stats_interval_s=stats_interval_s,
            )
        )
    return tasks


def run_batch(
    inputs: Sequence[str | Path],
    out_dir: str | Path,
    *,
    lanes: str | Path | None = None,
    config: str | Path = "default",
    workers: int | None = None,
    scheduler: str | None = None,
    read_options: Mapping[str, Any] | None = None,
    process: Process = process_recording,
    on_plan: Callable[[Sequence[Task], Sequence[Outcome]], None] | None = None,
    on_result: Callable[[Outcome], None] | None = None,
    stats_interval_s: float = 0.0,
) -> BatchSummary:
    """Run the detector over many recordings and merge the results (see the module docstring).

    ``workers``: local processes (default: all cores); ``scheduler``: a Dask scheduler address
    (then ``workers`` is ignored). ``on_plan(tasks, skipped)`` is called once before work starts,
    ``on_result(outcome)`` after each recording (for progress display).
    """
    t0 = time.perf_counter()
    out = Path(out_dir).resolve()
    tasks = plan(
        inputs,
        out,
        lanes=lanes,
        config=config,
        read_options=read_options,
        process=process,
        stats_interval_s=stats_interval_s,
    )
    outcomes: dict[str, Outcome] = {}
    pending = []
    for t in tasks:
        prev = finished(t)
        if prev is None:
            pending.append(t)
        else:
            outcomes[t.key] = prev
    if on_plan is not None:
        on_plan(tasks, list(outcomes.values()))
    if pending:
        stream: Iterable[Outcome] = (
            _run_dask(pending, scheduler)
            if scheduler
            else _run_local(pending, workers or os.cpu_count() or 1)
        )
        for outcome in stream:
            outcomes[outcome.key] = outcome
            if on_result is not None:
                on_result(outcome)
    ordered = [outcomes[t.key] for t in tasks]
    merge_outputs(out, ordered)
    summary = summarize(ordered, out, time.perf_counter() - t0)
    with atomic_path(out / SUMMARY_NAME) as tmp:
        tmp.write_bytes(orjson.dumps(summary.to_dict(), option=orjson.OPT_INDENT_2))
    return summary


def merge_outputs(out: Path, outcomes: Sequence[Outcome]) -> Path:
    """Merge the events of every finished recording into ``OUT/events.parquet`` (and, where
    recordings have them, their traffic and conflict tables into ``OUT/traffic.parquet`` and
    ``OUT/conflicts.parquet``)."""
    groups = (
        (o.key, o.input, read_events(out / RECORDINGS_DIR / o.key / EVENTS_NAME))
        for o in outcomes
        if o.ok
    )
    path = write_events_dataset(events_table(groups), out / DATASET_NAME)
    keys = [o.key for o in outcomes if o.ok]
    merge_tables(out, keys, TRAFFIC_NAME, TRAFFIC_DATASET, "interval_start")
    merge_tables(out, keys, CONFLICTS_NAME, CONFLICTS_DATASET, "time")
    return path


def merge_tables(out: Path, keys: Sequence[str], name: str, dataset: str, time_col: str) -> None:
    """Concatenate the recordings' ``name`` tables into ``OUT/dataset`` with two more columns:
    ``recording`` (its output name) and ``day`` (the UTC date of ``time_col`` on a Unix clock,
    else null): the tables per site and day. Nothing is written when no recording has one."""
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    tables = []
    for key in keys:
        path = out / RECORDINGS_DIR / key / name
        if not path.is_file():
            continue
        t = pacsv.read_csv(path)
        times = t.column(time_col).to_pylist() if time_col in t.column_names else []
        days = [utc_date(v) for v in times]
        t = t.append_column("recording", pa.array([key] * t.num_rows, pa.string()))
        tables.append(t.append_column("day", pa.array(days, pa.string())))
    if not tables:
        return
    merged = pa.concat_tables(tables, promote_options="permissive")
    with atomic_path(out / dataset) as tmp:
        pq.write_table(merged, tmp)


def summarize(outcomes: Sequence[Outcome], out: Path, wall_s: float) -> BatchSummary:
    """Totals over the recordings that finished (now or earlier) and the failures."""
    ok = [o for o in outcomes if o.ok]
    by_type: Counter[str] = Counter()
    for o in ok:
        by_type.update(o.events_by_type)
    starts = [o.start_time for o in ok if o.start_time is not None]
    dates = {utc_date(s) for s in starts}
    unix = bool(starts) and all(s >= UNIX_TIME_MIN_S for s in starts)
    return BatchSummary(
        recordings=len(outcomes),
        processed=sum(o.status == "done" for o in outcomes),
        skipped=sum(o.status == "skipped" for o in outcomes),
        failed=len(outcomes) - len(ok),
        hours=sum(o.duration_s for o in ok) / _S_PER_HOUR,
        days=len(dates) if unix else None,
        unique_vehicles=sum(o.n_vehicles for o in ok),
        tracks=sum(o.n_tracks for o in ok),
        detections=sum(o.n_detections for o in ok),
        events=sum(by_type.values()),
        events_by_type=dict(sorted(by_type.items())),
        failures=tuple((o.input, o.error or "") for o in outcomes if not o.ok),
        salvaged=tuple((o.input, o.salvaged) for o in ok if o.salvaged),
        wall_s=wall_s,
        out_dir=str(out),
    )
