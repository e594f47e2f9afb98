"""Open any supported recording, choosing the reader by content (:mod:`roadwatch.io.sniff`).

Each reader is imported when a recording of its format is read, so reading a table loads neither
rosbags nor the OpenLABEL parser (start-up time of the commands).
"""

from __future__ import annotations

from pathlib import Path

from roadwatch.io.sniff import sniff_format
from roadwatch.recording import Recording


def read_recording(path: str | Path, **options: object) -> Recording:
    """Read a recording of any supported format; ``options`` go to the format's reader."""
    kind = sniff_format(path)
    if kind == "table":
        from roadwatch.io.table import read_table

        return read_table(path)
    if kind == "openlabel":
        from roadwatch.io.openlabel import read_openlabel

        return read_openlabel(path, **options).recording
    from roadwatch.io.bags import read_bag

    return read_bag(path, **options)
