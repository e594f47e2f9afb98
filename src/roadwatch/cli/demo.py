"""``roadwatch demo``: run the detector on the bundled example recording and score it.

The example (``roadwatch/examples/demo/``, made by ``scripts/make_demo_example.py`` with the
simulator) is synthetic: a breakdown on the hard shoulder, a rear-end crash, ordinary traffic.
The command runs the same library calls as ``roadwatch detect`` (``default`` preset), writes
``OUT/events.jsonl``, prints the events, then the evaluation against the example's truth, one
line per true event type, and a one-line verdict.
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from importlib.resources import files
from importlib.resources.abc import Traversable
from pathlib import Path

import typer

from roadwatch.cli.common import console
from roadwatch.cli.output import print_event_summary
from roadwatch.evaluate.matching import match_events
from roadwatch.evaluate.metrics import EvaluationReport, evaluate
from roadwatch.events import Event
from roadwatch.io.scenario_dir import LANES_FILE, META_FILE, TRACKS_FILE, TRUTH_FILE

#: Where the example lives inside the installed package.
EXAMPLE_PARTS: tuple[str, ...] = ("examples", "demo")
EXAMPLE_FILES: tuple[str, ...] = (TRACKS_FILE, LANES_FILE, TRUTH_FILE, META_FILE)
#: Default output folder (relative to the working directory).
DEFAULT_OUT = Path("roadwatch-demo")
#: The preset the demo runs.
PRESET = "default"
#: False alarms of these types are named in the verdict (the incidents the demo is about).
ALARM_TYPES: tuple[str, ...] = ("accident", "breakdown")
#: How the verdict names an event type (default: the type with spaces).
TYPE_WORDS: dict[str, str] = {"standing_shoulder": "vehicle standing on the shoulder"}
#: How the verdict names what a true event's start is, by type.
START_WORDS: dict[str, str] = {
    "accident": "the impact",
    "breakdown": "the vehicle stopped",
    "standing_shoulder": "it stopped",
    "standing_vehicle": "it stopped",
}


def example_resource() -> Traversable:
    """The packaged example folder (a ``Traversable``; a real folder in a normal install)."""
    res: Traversable = files("roadwatch")
    for part in EXAMPLE_PARTS:
        res = res / part
    return res


@contextmanager
def example_folder() -> Iterator[Path]:
    """A filesystem folder holding the example's files (extracted to a temporary folder when
    the package is not installed as plain files, e.g. imported from a zip)."""
    res = example_resource()
    if isinstance(res, Path):
        yield res
        return
    tmp = Path(tempfile.mkdtemp(prefix="roadwatch-demo-"))
    try:
        for name in EXAMPLE_FILES:
            (tmp / name).write_bytes((res / name).read_bytes())
        yield tmp
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _type_order(event_type: str) -> tuple[int, str]:
    """Accidents first, then breakdowns, then the rest by name."""
    first = {"accident": 0, "breakdown": 1}
    return first.get(event_type, 2), event_type


def _ago(delay: float) -> str:
    return f"{delay:.1f} s after" if delay >= 0 else f"{-delay:.1f} s before"


def verdict(events: list[Event], truth: list[Event], report: EvaluationReport) -> str:
    """One line: for each true event when it was found (or that it was missed), then the false
    alarms of :data:`ALARM_TYPES`."""
    truth = sorted(truth, key=lambda t: (_type_order(t.type), t.start_time))
    match = match_events(events, truth, report.config)
    parts: list[str] = []
    for j, t in enumerate(truth):
        if match.truth_dont_care[j]:
            continue
        i = int(match.truth_match[j])
        what = TYPE_WORDS.get(t.type, t.type.replace("_", " "))
        if i < 0:
            parts.append(f"missed the {what}")
            continue
        p = events[i]
        found = p.detected_time if p.detected_time is not None else p.start_time
        start = START_WORDS.get(t.type, "it began")
        parts.append(f"the {what} {_ago(found - t.start_time)} {start} (at {t.start_time:.1f} s)")
    false = [
        f"{m.fp} false {m.type.replace('_', ' ')}" for m in report.per_type if m.type in ALARM_TYPES
    ]
    false = [f for f in false if not f.startswith("0 ")]
    tail = "; " + ", ".join(false) + " alarm(s)" if false else "; no false accident or breakdown"
    text = "; ".join(parts)
    if text.startswith("the "):
        text = "found " + text
    return text + tail + "."


def demo(
    out: Path = typer.Option(DEFAULT_OUT, "--out", help="Output folder for events.jsonl."),
    stream: bool = typer.Option(
        False, "--stream", help="Use the live (frame-by-frame) driver instead of the batch one."
    ),
) -> None:
    """Run the detector on the bundled example and score it against its truth.

    The example is synthetic: a breakdown on the shoulder and a rear-end crash in ordinary
    traffic. Writes OUT/events.jsonl.
    """
    from roadwatch.config import load_config
    from roadwatch.io.events import read_events, write_events
    from roadwatch.io.inputs import read_recording
    from roadwatch.io.lanes import read_lanes
    from roadwatch.io.meta import read_meta
    from roadwatch.pipeline.detect import detect as run_detect
    from roadwatch.pipeline.stream import run_stream

    cfg = load_config(PRESET)
    with example_folder() as folder:
        rec = read_recording(folder / TRACKS_FILE)
        lane_map = read_lanes(folder / LANES_FILE)
        truth = read_events(folder / "truth.jsonl")
        meta = read_meta(folder / "meta.json")
    console.print(
        f"roadwatch demo: synthetic recording ({meta.kind}, seed {meta.seed}, "
        f"{meta.duration_s:g} s at {meta.rate_hz:g} Hz, noise {meta.noise})\n"
        f"{rec.n_rows:,} detections, {rec.n_tracks} tracks",
        highlight=False,
    )
    events = run_stream(rec, lane_map, cfg) if stream else run_detect(rec, lane_map, cfg)
    out_path = write_events(out / "events.jsonl", events)
    print_event_summary(
        events, Path(*EXAMPLE_PARTS) / TRACKS_FILE, cfg.name, "stream" if stream else "batch"
    )
    console.print(f"wrote {out_path}", highlight=False, soft_wrap=True)
    truth_types = sorted({t.type for t in truth}, key=_type_order)
    report = evaluate(
        events,
        truth,
        duration_s=meta.duration_s,
        absent_types=meta.absent_types,
        types=truth_types,
    )
    console.print("evaluation against the example's truth.jsonl:", highlight=False)
    for typ in truth_types:
        m = report.row(typ)
        delay = "—" if m.mean_delay_s is None else f"{m.mean_delay_s:+.1f} s"
        console.print(
            f"  {typ:<18} TP {m.tp}  FP {m.fp}  FN {m.fn}  delay {delay}", highlight=False
        )
    unscored = sorted(
        {e.type for e in events if e.counts} - set(truth_types) - set(meta.absent_types)
    )
    if unscored:
        console.print(
            f"  not scored (the truth makes no claim about them): {', '.join(unscored)}",
            highlight=False,
        )
    full = evaluate(events, truth, duration_s=meta.duration_s, absent_types=meta.absent_types)
    console.print(verdict(events, truth, full), highlight=False)
