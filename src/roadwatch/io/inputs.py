"""Open any supported recording, choosing the reader by content rather than by suffix alone."""

from __future__ import annotations

from pathlib import Path

from roadwatch.errors import InputError
from roadwatch.recording import Recording

ROS1_MAGIC = b"#ROSBAG V2.0"
MCAP_MAGIC = b"\x89MCAP"


def sniff_format(path: str | Path) -> str:
    """One of ``table``, ``openlabel``, ``ros1``, ``ros2``, ``mcap`` for the file or folder at ``path``."""
    path = Path(path)
    if path.is_dir():
        if (path / "metadata.yaml").is_file():
            return "ros2"
        if any(path.glob("*.json")):
            return "openlabel"
        raise InputError(
            "folder holds no OpenLABEL .json files and no ROS2 bag metadata.yaml", source=path
        )
    try:
        with path.open("rb") as fh:
            head = fh.read(16)
    except OSError as err:
        raise InputError(f"cannot read input ({err.strerror})", source=path) from None
    if not head:
        raise InputError("empty file", source=path)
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
