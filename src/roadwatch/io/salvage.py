"""What damaged recordings still hold: an MCAP file cut short, a ROS 2 sqlite3 bag whose
``metadata.yaml`` is missing or unreadable.

**MCAP** (:class:`SalvageReader`): every complete message before the damage.

A recorder that loses power or fills its disk leaves an MCAP file without its summary and
footer, which indexed readers refuse whole ("File end magic is invalid"). This reader goes
through the records in file order with the ``mcap`` library's streaming reader (chunk CRCs
checked, so a damaged chunk is never read as other data) and stops at the first record that is
incomplete or damaged: the schemas, channels and messages before it are the salvage. It offers
the interface of the rosbags readers that :mod:`roadwatch.io.bags` uses (``connections``,
``messages(connections)``, ``close()``), so a salvaged file decodes exactly as an intact one.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rosbags.interfaces import (
    Connection,
    ConnectionExtRosbag2,
    MessageDefinition,
    MessageDefinitionFormat,
)

#: MCAP schema encodings of ROS 2 message definitions.
_SCHEMA_FORMATS = {
    "ros2msg": MessageDefinitionFormat.MSG,
    "ros2idl": MessageDefinitionFormat.IDL,
    "omgidl": MessageDefinitionFormat.IDL,
}


@dataclass(frozen=True)
class Salvage:
    """What a damaged file gave: ``messages`` read (all topics), their span ``seconds`` (log
    times, first to last), ``stopped_at`` (byte offset of the first record not read) of
    ``size`` bytes, and ``reason`` (why reading stopped, one line)."""

    messages: int
    seconds: float
    stopped_at: int
    size: int
    reason: str

    def line(self) -> str:
        """One line for people (stderr, ``info``)."""
        return (
            f"damaged file salvaged: {self.messages} messages ({self.seconds:.1f} s) read; "
            f"reading stopped at byte {self.stopped_at} of {self.size} ({self.reason})"
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "messages": self.messages,
            "seconds": self.seconds,
            "stopped_at": self.stopped_at,
            "size": self.size,
            "reason": self.reason,
        }


class SalvageReader:
    """Sequential reader of a damaged MCAP file (see the module docstring). :meth:`open` reads
    the file once for its schemas, channels and message counts; :meth:`messages` reads it again,
    so memory holds one record at a time."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.connections: list[Connection] = []
        self.salvage: Salvage | None = None

    def _records(self) -> Iterator[tuple[Any, int]]:
        """``(record, offset after it)`` up to the first incomplete or damaged one; sets
        :attr:`salvage`'s stop point and reason."""
        from mcap.stream_reader import StreamReader

        size = self.path.stat().st_size
        with self.path.open("rb") as f:
            reader = StreamReader(f, validate_crcs=True)
            try:
                for record in reader.records:
                    yield record, f.tell()
            except Exception as err:  # the damage: the mcap library's own error types
                self._stop = f"{type(err).__name__}: {' '.join(str(err).split())}"[:200]
            else:
                self._stop = "end of file without a summary"
            self._size = size

    def open(self) -> None:
        from mcap.records import Channel, Message, Schema

        schemas: dict[int, Any] = {}
        channels: dict[int, Any] = {}
        counts: dict[int, int] = {}
        first = last = None
        stopped_at = 0
        for record, offset in self._records():
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                counts[record.channel_id] = counts.get(record.channel_id, 0) + 1
                first = record.log_time if first is None else min(first, record.log_time)
                last = record.log_time if last is None else max(last, record.log_time)
            stopped_at = offset
        self.connections = [
            self._connection(ch, schemas.get(ch.schema_id), counts.get(ch.id, 0))
            for ch in channels.values()
        ]
        seconds = 0.0 if first is None else (last - first) / 1e9
        self.salvage = Salvage(sum(counts.values()), seconds, stopped_at, self._size, self._stop)

    def _connection(self, channel: Any, schema: Any, count: int) -> Connection:
        if schema is not None and schema.encoding in _SCHEMA_FORMATS:
            data = schema.data.decode("utf-8", errors="replace")
            msgdef = MessageDefinition(_SCHEMA_FORMATS[schema.encoding], data)
        else:
            msgdef = MessageDefinition(MessageDefinitionFormat.NONE, "")
        msgtype = schema.name if schema is not None else ""
        ext = ConnectionExtRosbag2(channel.message_encoding, [])
        return Connection(channel.id, channel.topic, msgtype, msgdef, "", count, ext, self)

    def messages(
        self, connections: Sequence[Connection] = ()
    ) -> Iterator[tuple[Connection, int, bytes]]:
        """``(connection, log time ns, raw message)`` of ``connections`` (default: all), in
        file order, up to the damage."""
        from mcap.records import Message

        wanted = {c.id: c for c in (connections or self.connections)}
        for record, _ in self._records():
            if isinstance(record, Message) and record.channel_id in wanted:
                yield wanted[record.channel_id], record.log_time, record.data

    def close(self) -> None:
        """Nothing held open between reads."""


class Ros2SqliteReader:
    """A ROS 2 bag folder read from its sqlite3 databases (``*.db3``, in name order) alone,
    for a bag whose ``metadata.yaml`` is missing or unreadable (a recorder stopped before
    writing it): topics, their stored message definitions (rosbag2 Iron and newer) and every
    message, in time order. Same interface as :class:`SalvageReader`."""

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        self.dbs = sorted(self.folder.glob("*.db3"))
        self.connections: list[Connection] = []
        self.salvage: Salvage | None = None

    def _connect(self, db: Path) -> Any:
        import sqlite3

        return sqlite3.connect(f"file:{db}?mode=ro", uri=True)

    def open(self) -> None:
        if not self.dbs:
            raise ValueError("no *.db3 database in the bag folder")
        conns: dict[tuple[str, str], Connection] = {}
        counts: dict[tuple[str, str], int] = {}
        first = last = None
        for db in self.dbs:
            with contextlib.closing(self._connect(db)) as c:
                tables = {r[0] for r in c.execute("SELECT name FROM sqlite_master")}
                defs = {}
                if "message_definitions" in tables:
                    rows = c.execute(
                        "SELECT topic_type, encoding, encoded_message_definition "
                        "FROM message_definitions"
                    )
                    defs = {t: (e, d) for t, e, d in rows}
                for _id, name, msgtype, fmt, n in c.execute(
                    "SELECT t.id, t.name, t.type, t.serialization_format, COUNT(m.id) "
                    "FROM topics t LEFT JOIN messages m ON m.topic_id = t.id GROUP BY t.id"
                ):
                    key = (name, msgtype)
                    counts[key] = counts.get(key, 0) + int(n)
                    if key not in conns:
                        enc, text = defs.get(msgtype, ("", ""))
                        kind = _SCHEMA_FORMATS.get(enc, MessageDefinitionFormat.NONE)
                        msgdef = MessageDefinition(kind, text if kind else "")
                        ext = ConnectionExtRosbag2(fmt, [])
                        conns[key] = Connection(
                            len(conns) + 1, name, msgtype, msgdef, "", 0, ext, self
                        )
                lo, hi = c.execute("SELECT MIN(timestamp), MAX(timestamp) FROM messages").fetchone()
                if lo is not None:
                    first = lo if first is None else min(first, lo)
                    last = hi if last is None else max(last, hi)
        self.connections = [c._replace(msgcount=counts[k]) for k, c in conns.items()]
        total = sum(counts.values())
        seconds = 0.0 if first is None else (last - first) / 1e9
        size = sum(db.stat().st_size for db in self.dbs)
        self.salvage = Salvage(total, seconds, size, size, "metadata.yaml missing or unreadable")

    def messages(
        self, connections: Sequence[Connection] = ()
    ) -> Iterator[tuple[Connection, int, bytes]]:
        """``(connection, receive time ns, raw message)`` of ``connections`` (default: all), in
        time order within each database, the databases in name order."""
        wanted = {(c.topic, c.msgtype): c for c in (connections or self.connections)}
        for db in self.dbs:
            with contextlib.closing(self._connect(db)) as c:
                rows = c.execute(
                    "SELECT t.name, t.type, m.timestamp, m.data FROM messages m "
                    "JOIN topics t ON t.id = m.topic_id ORDER BY m.timestamp, m.id"
                )
                for name, msgtype, ts, data in rows:
                    conn = wanted.get((name, msgtype))
                    if conn is not None:
                        yield conn, int(ts), bytes(data)

    def close(self) -> None:
        """Nothing held open between reads."""
