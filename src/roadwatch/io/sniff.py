"""Which format a recording file or folder holds, told by its content rather than by suffix alone.

Below every reader: :mod:`roadwatch.io.inputs` and :mod:`roadwatch.io.bags` both ask it, and it
imports neither.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from roadwatch.errors import InputError

ROS1_MAGIC = b"#ROSBAG V2.0"
MCAP_MAGIC = b"\x89MCAP"

#: What :func:`sniff_format` answers.
Format = Literal["table", "openlabel", "ros1", "ros2", "mcap"]


def sniff_format(path: str | Path) -> Format:
    """One of ``table``, ``openlabel``, ``ros1``, ``ros2``, ``mcap`` for the file or folder at ``path``."""
    path = Path(path)
    if path.is_dir():
        if (path / "metadata.yaml").is_file():
            return "ros2"
        if any(path.glob("*.json")):
            return "openlabel"
        if any(path.glob("*.db3")):
            return "ros2"  # a sqlite3 bag that lost its metadata.yaml (read from the database)
        raise InputError(
            "folder holds no OpenLABEL .json files and no ROS2 bag metadata.yaml", source=path
        )
    head = read_head(path, 16, "input")
    if head.startswith(ROS1_MAGIC):
        return "ros1"
    if head.startswith(MCAP_MAGIC):
        return "mcap"
    if head.lstrip()[:1] in (b"{", b"["):
        return "openlabel"
    if path.suffix.lower() == ".bag":
        raise InputError("not a ROS1 bag (bad magic: truncated or corrupt)", source=path)
    if path.suffix.lower() == ".mcap":
        raise InputError("not an MCAP file (bad magic: truncated or corrupt)", source=path)
    return "table"


def read_head(path: Path, n: int, what: str = "file") -> bytes:
    """The first ``n`` bytes of a file; unreadable or empty is an :class:`InputError`.

    ``what`` names the file in the error (``cannot read input (...)``).
    """
    try:
        with path.open("rb") as fh:
            head = fh.read(n)
    except OSError as err:
        raise InputError(f"cannot read {what} ({err.strerror})", source=path) from None
    if not head:
        raise InputError("empty file", source=path)
    return head
