"""Open any supported recording, choosing the reader by content (:mod:`roadwatch.io.sniff`).

Each reader is imported when a recording of its format is read, so reading a table loads neither
rosbags nor the OpenLABEL parser (start-up time of the commands).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from roadwatch.io.sniff import Format, sniff_format
from roadwatch.recording import Recording

if TYPE_CHECKING:
    from roadwatch.io.bag_mapping import BagMapping
    from roadwatch.io.bags import BagRead
    from roadwatch.io.openlabel import OpenLabelData

#: Where the frame times of a table and of OpenLABEL come from (bags: :meth:`BagRead.clock_text`).
TABLE_CLOCK = "the table's timestamp column"
OPENLABEL_CLOCK = "OpenLABEL frame times (file names, frame_properties or --frame-rate)"


@dataclass(frozen=True, eq=False)
class OpenedRecording:
    """A recording as read, with its format and where its times come from.

    ``bag``: the topic, type, mapping and clock of a bag; ``openlabel``: the whole OpenLABEL
    content (calibrations, 2D boxes, events); ``None`` for the other formats.
    """

    recording: Recording
    format: Format
    bag: BagRead | None = None
    openlabel: OpenLabelData | None = None

    @property
    def clock(self) -> str:
        """One line for people: which clock the frame times are on."""
        if self.bag is not None:
            return self.bag.clock_text()
        return OPENLABEL_CLOCK if self.format == "openlabel" else TABLE_CLOCK


def open_recording(
    path: str | Path,
    *,
    topic: str | None = None,
    mapping: BagMapping | str | Path | None = None,
    frame_rate_hz: float | None = None,
    z_is_bottom: bool = False,
    strict: bool = False,
) -> OpenedRecording:
    """Read a recording of any supported format.

    A damaged bag or MCAP file is read up to the damage (``OpenedRecording.bag.salvage`` says
    how far) unless ``strict``, which refuses it.

    ``topic`` and ``mapping`` choose a bag's object topic and field mapping (see
    :func:`~roadwatch.io.bags.read_bag_full`); ``frame_rate_hz`` and ``z_is_bottom`` are
    OpenLABEL's (see :func:`~roadwatch.io.openlabel.read_openlabel`). Options of another format
    than the file's are not used, so one set of options serves a folder of mixed recordings.
    """
    kind = sniff_format(path)
    if kind == "table":
        from roadwatch.io.table import read_table

        return OpenedRecording(read_table(path), kind)
    if kind == "openlabel":
        from roadwatch.io.openlabel import read_openlabel

        data = read_openlabel(path, frame_rate_hz=frame_rate_hz, z_is_bottom=z_is_bottom)
        return OpenedRecording(data.recording, kind, openlabel=data)
    from roadwatch.io.bags import read_bag_full

    bag = read_bag_full(path, topic, mapping, strict=strict)
    return OpenedRecording(bag.recording, kind, bag=bag)


def read_recording(
    path: str | Path,
    *,
    topic: str | None = None,
    mapping: BagMapping | str | Path | None = None,
    frame_rate_hz: float | None = None,
    z_is_bottom: bool = False,
) -> Recording:
    """Read a recording of any supported format (the options of :func:`open_recording`)."""
    return open_recording(
        path,
        topic=topic,
        mapping=mapping,
        frame_rate_hz=frame_rate_hz,
        z_is_bottom=z_is_bottom,
    ).recording
