"""Run the accuracy suite: generate (or load) every scenario of a :class:`SuiteSpec`, detect with
each configuration, score with :func:`roadwatch.evaluate.suite.summarize`.

Data flow, one way: spec → scenario keys → (cache folder | SUMO via :func:`roadwatch.sim.simulate
.simulate`, then stored in the cache) → detector per configuration → :class:`ScenarioOutcome` s →
one :class:`SuiteReport` per configuration.

The cache holds one scenario folder per key (``tracks.parquet``, ``lanes.geojson``,
``truth.jsonl``, ``meta.json``), named ``<key name>-<digest>``; the digest covers the key and a
fingerprint of everything that shapes a generated scenario — the source of ``roadwatch.sim`` and
of the modules that build and write what is stored, the roadwatch and SUMO versions and
:data:`CACHE_FORMAT` — so an edit to the simulator makes new entries instead of reusing stale
ones. Folders are written atomically (a half-written entry is never seen; two processes making
the same entry both succeed). Scenarios are processed in parallel on a process pool; a scenario
the simulator cannot make is reported as a failure and left out of the scores.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import multiprocessing
import os
import signal
import time
import traceback
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import orjson

import roadwatch
from roadwatch.config import Config, load_config
from roadwatch.errors import InputError
from roadwatch.evaluate.matching import MatchConfig
from roadwatch.evaluate.suite import (
    ScenarioKey,
    ScenarioOutcome,
    SuiteReport,
    SuiteSpec,
    events_diff,
    summarize,
)
from roadwatch.io.atomic import atomic_dir
from roadwatch.io.scenario_dir import ScenarioFiles, is_scenario_dir, read_scenario_dir
from roadwatch.pipeline.detect import detect, run_stream

#: Bumped when the layout of a cache entry changes.
CACHE_FORMAT = 1
#: Cache folder under the user's cache home (``$XDG_CACHE_HOME`` or ``~/.cache``).
CACHE_SUBDIR = ("roadwatch", "suite")
#: Hex digits of the digest in an entry's folder name.
DIGEST_CHARS = 12
#: Modules (relative to the ``roadwatch`` package) besides ``sim/`` whose source shapes a stored
#: scenario: the lane map, the recording and event records, and the writers.
FINGERPRINT_MODULES: tuple[str, ...] = (
    "road/lanes.py",
    "recording.py",
    "events.py",
    "classes.py",
    "scenario.py",
    "io/table.py",
    "io/lanes.py",
    "io/events.py",
    "io/meta.py",
)
#: Distributions whose versions enter the fingerprint (missing ones count as ``"-"``).
FINGERPRINT_DISTS: tuple[str, ...] = ("eclipse-sumo", "libsumo")


def default_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/roadwatch/suite``, or ``~/.cache/roadwatch/suite``."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base).joinpath(*CACHE_SUBDIR)


@lru_cache(maxsize=1)
def sim_fingerprint() -> str:
    """sha256 (hex) of the simulator's source, the modules in :data:`FINGERPRINT_MODULES`, the
    roadwatch and SUMO versions and :data:`CACHE_FORMAT`."""
    pkg = Path(roadwatch.__file__).parent
    files = sorted((pkg / "sim").glob("*.py")) + [pkg / m for m in FINGERPRINT_MODULES]
    h = hashlib.sha256()
    h.update(f"format={CACHE_FORMAT};roadwatch={roadwatch.__version__}".encode())
    for dist in FINGERPRINT_DISTS:
        try:
            version = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            version = "-"
        h.update(f";{dist}={version}".encode())
    for f in files:
        h.update(f"\0{f.relative_to(pkg).as_posix()}\0".encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def cache_digest(key: ScenarioKey, fingerprint: str) -> str:
    """sha256 (hex) of a scenario key and the simulator fingerprint."""
    payload = orjson.dumps(
        {"key": key.to_dict(), "fingerprint": fingerprint}, option=orjson.OPT_SORT_KEYS
    )
    return hashlib.sha256(payload).hexdigest()


def cache_entry(cache_dir: str | Path, key: ScenarioKey, fingerprint: str) -> Path:
    """The folder of ``key``'s scenario in ``cache_dir``."""
    return Path(cache_dir) / f"{key.name}-{cache_digest(key, fingerprint)[:DIGEST_CHARS]}"


def load_or_generate(
    key: ScenarioKey,
    cache_dir: str | Path | None,
    fingerprint: str | None = None,
    sibling_noises: Sequence[str] = (),
) -> tuple[ScenarioFiles, bool]:
    """The scenario of ``key`` and whether it came from the cache.

    Without a cache (``cache_dir=None``) it is simulated in memory; otherwise a cached entry is
    read, or the scenario is simulated and stored — together with the entries of the same traffic
    under each of ``sibling_noises`` that the cache lacks (one SUMO run serves every noise level:
    the noise is drawn from the seed alone, so each entry is what its own run would store). Needs
    SUMO (the ``sim`` extra) to simulate.
    """
    from dataclasses import replace

    from roadwatch.sim.export import write_scenario
    from roadwatch.sim.noise import noise_params
    from roadwatch.sim.scenarios import road_for
    from roadwatch.sim.simulate import stage, with_noise

    fingerprint = fingerprint or sim_fingerprint()
    entry = None
    if cache_dir is not None:
        entry = cache_entry(cache_dir, key, fingerprint)
        if is_scenario_dir(entry):
            return read_scenario_dir(entry), True
    road = road_for(key.road, key.kind, key.seed)
    staged = stage(key.kind, key.seed, key.duration_s, key.rate_hz, road=road)
    sc = with_noise(staged, key.noise, noise_params(key.noise))
    if entry is not None:
        with atomic_dir(entry) as tmp:
            write_scenario(sc, tmp)
        for noise in dict.fromkeys(sibling_noises):
            sibling = cache_entry(cache_dir, replace(key, noise=noise), fingerprint)
            if noise != key.noise and not is_scenario_dir(sibling):
                with atomic_dir(sibling) as tmp:
                    write_scenario(with_noise(staged, noise, noise_params(noise)), tmp)
    files = ScenarioFiles(recording=sc.recording, lanes=sc.lanes, truth=sc.events, meta=sc.meta)
    return files, False


@dataclass(frozen=True)
class ScenarioRun:
    """What happened to one scenario: loaded from the cache or generated (``gen_s`` wall-clock s
    for either), and its outcome per configuration (in the order given) — or the ``error`` that
    stopped it."""

    key: ScenarioKey
    cached: bool = False
    gen_s: float = 0.0
    outcomes: tuple[ScenarioOutcome, ...] = ()
    error: str | None = None


@dataclass(frozen=True)
class SuiteRun:
    """A whole suite run: one report per configuration label, the per-scenario runs (in the
    spec's order) and the wall-clock s of the run."""

    spec: SuiteSpec
    reports: dict[str, SuiteReport]
    runs: tuple[ScenarioRun, ...]
    wall_s: float
    workers: int
    cache_dir: Path | None = None
    fingerprint: str = ""
    configs: dict[str, Config] = field(default_factory=dict, repr=False)

    @property
    def n_cached(self) -> int:
        return sum(r.cached for r in self.runs if r.error is None)

    @property
    def n_generated(self) -> int:
        return sum(not r.cached for r in self.runs if r.error is None)

    @property
    def gen_s(self) -> float:
        """Wall-clock s spent generating or loading scenarios, summed over scenarios."""
        return float(sum(r.gen_s for r in self.runs))

    @property
    def failures(self) -> tuple[ScenarioRun, ...]:
        return tuple(r for r in self.runs if r.error is not None)


def process_scenario(
    key: ScenarioKey,
    configs: Sequence[Config],
    cache_dir: str | Path | None,
    fingerprint: str | None,
    check_live: bool = False,
    sibling_noises: Sequence[str] = (),
) -> ScenarioRun:
    """Load or generate one scenario (caching its ``sibling_noises`` from the same SUMO run, see
    :func:`load_or_generate`) and run every configuration's detector on it (with ``check_live``
    also the stream driver, whose final events must equal the batch's: see
    :attr:`ScenarioOutcome.live_diff`). A scenario the simulator cannot make (``InputError``,
    ``RuntimeError``) comes back with ``error`` set."""
    t0 = time.perf_counter()
    try:
        files, cached = load_or_generate(key, cache_dir, fingerprint, sibling_noises)
    except (InputError, RuntimeError, OSError) as err:
        return ScenarioRun(
            key, gen_s=time.perf_counter() - t0, error=f"{type(err).__name__}: {err}"
        )
    gen_s = time.perf_counter() - t0
    outcomes = []
    for cfg in configs:
        t1 = time.perf_counter()
        pred = detect(files.recording, files.lanes, cfg)
        detect_s = time.perf_counter() - t1
        live = None
        if check_live:
            live = events_diff(pred, run_stream(files.recording, files.lanes, cfg))
        outcomes.append(
            ScenarioOutcome(
                key=key,
                pred=tuple(pred),
                truth=tuple(files.truth),
                absent_types=tuple(files.meta.absent_types),
                detect_s=detect_s,
                n_detections=int(files.recording.n_rows),
                live_diff=live,
            )
        )
    return ScenarioRun(key, cached=cached, gen_s=gen_s, outcomes=tuple(outcomes))


class _Terminated(BaseException):
    """Raised in a pool worker by SIGTERM while it works on a scenario."""


#: Whether this (worker) process is working on a scenario right now.
_in_task = False


def _process_safe(
    key: ScenarioKey,
    configs: Sequence[Config],
    cache_dir: str | None,
    fingerprint: str | None,
    check_live: bool = False,
    sibling_noises: Sequence[str] = (),
) -> ScenarioRun:
    """:func:`process_scenario` in a pool worker: an unexpected error comes back as ``error``
    (with its traceback) instead of stopping the suite; SIGTERM ends the worker (after the
    unwinding has killed a running SUMO child)."""
    global _in_task
    _in_task = True
    try:
        return process_scenario(key, configs, cache_dir, fingerprint, check_live, sibling_noises)
    except _Terminated as stop:
        os._exit(int(stop.args[0]))
    except Exception:
        return ScenarioRun(key, error=traceback.format_exc(limit=6))
    finally:
        _in_task = False


def _init_worker() -> None:
    """Pool workers leave Ctrl-C to the parent, which ends them with SIGTERM."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _on_sigterm)


def _on_sigterm(signum: int, frame: object) -> None:
    """Idle: exit now. Busy: unwind first (``subprocess.run`` kills its child on the way)."""
    if _in_task:
        raise _Terminated(128 + signum)
    os._exit(128 + signum)


def resolve_configs(configs: Sequence[Config | str]) -> dict[str, Config]:
    """Label → configuration (presets or TOML paths are loaded; labels are the configs' names and
    must be distinct)."""
    out: dict[str, Config] = {}
    for c in configs:
        cfg = c if isinstance(c, Config) else load_config(c)
        if cfg.name in out:
            raise InputError(f"configuration {cfg.name!r} given twice", field="preset")
        out[cfg.name] = cfg
    if not out:
        raise InputError("no detector configuration given", field="preset")
    return out


def run_suite(
    spec: SuiteSpec,
    configs: Sequence[Config | str] = ("default",),
    *,
    cache_dir: str | Path | None = None,
    workers: int = 1,
    match: MatchConfig | None = None,
    progress: Callable[[ScenarioRun, int, int], None] | None = None,
    check_live: bool = False,
) -> SuiteRun:
    """Run every scenario of ``spec`` through every configuration and score them (with
    ``check_live`` also through the stream driver, compared with the batch's events).

    ``cache_dir``: scenario cache (``None``: generate in memory, store nothing);
    ``workers``: processes (1: in this process); ``match``: matching tolerances of the scoring;
    ``progress(run, done, total)`` is called in this process as each scenario finishes.
    """
    cfgs = resolve_configs(configs)
    keys = spec.keys()
    fingerprint = sim_fingerprint()
    cache = None if cache_dir is None else str(Path(cache_dir).expanduser())
    t0 = time.perf_counter()
    runs: dict[ScenarioKey, ScenarioRun] = {}
    cfg_list = tuple(cfgs.values())
    n_workers = max(1, min(int(workers), len(keys)))

    def done(run: ScenarioRun) -> None:
        runs[run.key] = run
        if progress is not None:
            progress(run, len(runs), len(keys))

    if n_workers == 1:
        for key in keys:
            done(_process_safe(key, cfg_list, cache, fingerprint, check_live, spec.noises))
    else:
        ctx = multiprocessing.get_context("forkserver")
        pool = ProcessPoolExecutor(max_workers=n_workers, mp_context=ctx, initializer=_init_worker)
        try:
            # noise level outermost: a scenario's first noise level caches the others' entries
            # (one SUMO run) before their turn comes
            order = sorted(keys, key=lambda k: spec.noises.index(k.noise))
            futures = [
                pool.submit(_process_safe, k, cfg_list, cache, fingerprint, check_live, spec.noises)
                for k in order
            ]
            for fut in as_completed(futures):
                done(fut.result())
        except BaseException:
            # Ctrl-C (or an error here): drop what has not started, stop what is running.
            procs = list((getattr(pool, "_processes", None) or {}).values())
            pool.shutdown(wait=False, cancel_futures=True)
            for proc in procs:
                proc.terminate()
            raise
        pool.shutdown()
    ordered = tuple(runs[k] for k in keys)
    reports = {
        label: summarize(
            (r.outcomes[i] for r in ordered if r.error is None), label=label, config=match
        )
        for i, label in enumerate(cfgs)
    }
    return SuiteRun(
        spec=spec,
        reports=reports,
        runs=ordered,
        wall_s=time.perf_counter() - t0,
        workers=n_workers,
        cache_dir=None if cache is None else Path(cache),
        fingerprint=fingerprint,
        configs=cfgs,
    )
