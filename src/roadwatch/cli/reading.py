"""How the commands read a recording: the ``--topic`` / ``--mapping`` options and the clock note.

Every command that reads a recording takes both options (a bag of the user's own message type
needs them); they apply to bags only, and a command that reads one file says so when they are
given for another format. When a bag's frame times fall back to its receive clock (a stamp field
that is zero in every message), a one-line note on stderr says so.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import typer

from roadwatch.cli.common import err_console
from roadwatch.errors import InputError
from roadwatch.io.inputs import OpenedRecording, open_recording
from roadwatch.io.scenario_dir import LANES_FILE, TRACKS_FILE
from roadwatch.io.sniff import sniff_format

if TYPE_CHECKING:
    from roadwatch.traffic.detectors import VirtualDetector

#: Formats the bag options apply to.
BAG_KINDS = frozenset({"ros1", "ros2", "mcap"})


def topic_option() -> Any:
    """``--topic``: the bag topic holding the objects."""
    return typer.Option(
        None,
        "--topic",
        help="Bag input: the topic with the objects (default: the one topic of a known type "
        "or that fits --mapping).",
    )


def mapping_option() -> Any:
    """``--mapping``: a bag field mapping, TOML file or layout name."""
    return typer.Option(
        None,
        "--mapping",
        help="Bag input: field mapping for a message type roadwatch does not know: a TOML file "
        "(docs/bags.md) or a layout name (roadwatch, fused).",
    )


def strict_option() -> Any:
    return typer.Option(
        False,
        "--strict",
        help="Refuse a damaged recording (an MCAP file or ROS1 bag cut short, a ROS 2 bag without "
        "its metadata.yaml) instead of reading it up to the damage.",
    )


def bag_options(topic: str | None, mapping: str | None) -> dict[str, str]:
    """The reader options of ``--topic`` / ``--mapping``: an existing mapping file by its absolute
    path (batch workers may run elsewhere), anything else (a layout name) as given."""
    options = {}
    if topic is not None:
        options["topic"] = topic
    if mapping is not None:
        path = Path(mapping)
        options["mapping"] = str(path.resolve()) if path.exists() else mapping
    return options


def read_input(
    path: Path,
    topic: str | None,
    mapping: str | None,
    *,
    frame_rate_hz: float | None = None,
    z_is_bottom: bool = False,
    strict: bool = False,
) -> OpenedRecording:
    """Read one recording for a command; bag options on another format are an error. A damaged
    file read up to its damage is said once on stderr (``strict``: refused instead)."""
    kind = sniff_format(path)
    if kind not in BAG_KINDS and (topic is not None or mapping is not None):
        raise InputError(
            f"--topic and --mapping apply to bags; this input is {kind}",
            source=path,
            field="--topic" if topic is not None else "--mapping",
        )
    opened = open_recording(
        path,
        frame_rate_hz=frame_rate_hz,
        z_is_bottom=z_is_bottom,
        strict=strict,
        **bag_options(topic, mapping),
    )
    if opened.bag is not None and opened.bag.salvage is not None:
        err_console.print(f"warning: {path}: {opened.bag.salvage.line()}", markup=False)
    if opened.bag is not None and opened.bag.clock == "receive":
        err_console.print(f"note: {path}: times are {opened.clock}", markup=False)
    return opened


def scenario_inputs(input: Path, lanes: Path | None) -> tuple[Path, Path]:
    """The recording and lane map of a command's input: a scenario folder's
    ``tracks.parquet`` and (unless ``lanes`` is given) its ``lanes.geojson``, or the file given
    and ``lanes``; no lane map is bad usage."""
    if input.is_dir() and (input / TRACKS_FILE).is_file():
        rec_path = input / TRACKS_FILE
        if lanes is None and (input / LANES_FILE).is_file():
            lanes = input / LANES_FILE
    else:
        rec_path = input
    if not rec_path.exists():
        raise InputError("no such file or folder", source=rec_path)
    if lanes is None:
        raise InputError(
            "no lane map: the detector's rules need lanes; pass --lanes MAP.geojson",
            source=input,
            field="--lanes",
        )
    return rec_path, lanes


def parse_detector(
    text: str, half_length: float, *, option: str = "--at", named: bool = True
) -> VirtualDetector:
    """A detector from ``X,Y`` (named ``X,Y`` as given) or, with ``named``, ``X,Y,NAME``."""
    from roadwatch.traffic.detectors import VirtualDetector

    parts = text.split(",")
    try:
        x, y = (float(p) for p in parts[:2])
    except ValueError:
        x = y = math.nan
    sizes = (2, 3) if named else (2,)
    if len(parts) not in sizes or not (math.isfinite(x) and math.isfinite(y)):
        want = "X,Y[,NAME]" if named else "X,Y"
        raise InputError(f"expected {want} (m, map frame), got {text!r}", field=option)
    name = parts[2] if len(parts) == 3 else text.strip()
    return VirtualDetector(name, x, y, half_length)
