"""What damaged recordings still hold: an MCAP file cut short (:class:`SalvageReader`), a ROS1
bag without its index (:class:`Ros1SalvageReader`), a ROS 2 sqlite3 bag whose ``metadata.yaml``
is missing or unreadable (:class:`Ros2SqliteReader`).

**MCAP**: every complete message before the damage.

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
from dataclasses import asdict, dataclass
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


class _Span:
    """First and last message time (ns) seen so far."""

    def __init__(self) -> None:
        self.first: int | None = None
        self.last: int | None = None

    def add(self, lo: int, hi: int | None = None) -> None:
        hi = lo if hi is None else hi
        self.first = lo if self.first is None else min(self.first, lo)
        self.last = hi if self.last is None else max(self.last, hi)

    @property
    def seconds(self) -> float:
        return 0.0 if self.first is None or self.last is None else (self.last - self.first) / 1e9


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
        return asdict(self)


class SalvageReader:
    """Sequential reader of a damaged MCAP file (see the module docstring). :meth:`open` reads
    the file once for its schemas, channels and message counts; :meth:`messages` reads it again,
    so memory holds one record at a time."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.connections: list[Connection] = []
        self.salvage: Salvage | None = None
        self._stop = ""  # why the last pass over the records stopped

    def _records(self) -> Iterator[tuple[Any, int]]:
        """``(record, offset after it)`` up to the first incomplete or damaged one; sets
        ``_stop``, the reason reading stopped."""
        from mcap.stream_reader import StreamReader

        with self.path.open("rb") as f:
            reader = StreamReader(f, validate_crcs=True)
            try:
                for record in reader.records:
                    yield record, f.tell()
            except Exception as err:  # the damage: the mcap library's own error types
                self._stop = f"{type(err).__name__}: {' '.join(str(err).split())}"[:200]
            else:
                self._stop = "end of file without a summary"

    def open(self) -> None:
        from mcap.records import Channel, Message, Schema

        schemas: dict[int, Any] = {}
        channels: dict[int, Any] = {}
        counts: dict[int, int] = {}
        span = _Span()
        stopped_at = 0
        for record, offset in self._records():
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                counts[record.channel_id] = counts.get(record.channel_id, 0) + 1
                span.add(record.log_time)
            stopped_at = offset
        self.connections = [
            self._connection(ch, schemas.get(ch.schema_id), counts.get(ch.id, 0))
            for ch in channels.values()
        ]
        size = self.path.stat().st_size
        self.salvage = Salvage(sum(counts.values()), span.seconds, stopped_at, size, self._stop)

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
        span = _Span()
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
                for name, msgtype, fmt, n in c.execute(
                    "SELECT t.name, t.type, t.serialization_format, COUNT(m.id) "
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
                    span.add(lo, hi)
        self.connections = [c._replace(msgcount=counts[k]) for k, c in conns.items()]
        total = sum(counts.values())
        size = sum(db.stat().st_size for db in self.dbs)
        self.salvage = Salvage(
            total, span.seconds, size, size, "metadata.yaml missing or unreadable"
        )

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


#: ROS1 bag record opcodes (``op`` header field) and the file's first line.
_ROS1_MAGIC = b"#ROSBAG V2.0\n"
_OP_MESSAGE, _OP_CHUNK, _OP_CONNECTION = 0x02, 0x05, 0x07


def _ros1_fields(header: bytes) -> dict[str, bytes]:
    """The ``name=value`` fields of a ROS1 record header (each prefixed by its uint32 length)."""
    fields, at = {}, 0
    while at + 4 <= len(header):
        n = int.from_bytes(header[at : at + 4], "little")
        name, _, value = header[at + 4 : at + 4 + n].partition(b"=")
        fields[name.decode("ascii", errors="replace")] = value
        at += 4 + n
    return fields


def _ros1_records(data: Any) -> Iterator[tuple[dict[str, bytes], bytes]]:
    """``(header fields, data)`` of each complete record of a stream; stops at a short one."""
    while True:
        raw = data.read(4)
        if len(raw) < 4:
            return
        header = data.read(int.from_bytes(raw, "little"))
        raw = data.read(4)
        if len(raw) < 4:
            return
        n = int.from_bytes(raw, "little")
        body = data.read(n)
        if len(body) < n:
            return
        yield _ros1_fields(header), body


class Ros1SalvageReader:
    """A ROS1 bag without its index (a recorder stopped before writing it; what ``rosbag
    reindex`` repairs) read chunk by chunk in file order: the connections and messages of every
    chunk that is complete and decompresses (bz2, lz4), up to the damage. ROS1 bags carry no
    checksums, so damage inside an uncompressed chunk cannot be told from data. Same interface
    as :class:`SalvageReader`."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.connections: list[Connection] = []
        self.salvage: Salvage | None = None
        self._stop = ""  # why the last pass over the chunks stopped

    def _chunks(self) -> Iterator[tuple[bytes, int]]:
        """``(decompressed chunk, offset after it)``; sets the stop reason."""
        import bz2

        import lz4.frame

        codecs = {b"none": bytes, b"bz2": bz2.decompress, b"lz4": lz4.frame.decompress}
        self._stop = "end of the chunks without an index"
        with self.path.open("rb") as f:
            if f.read(len(_ROS1_MAGIC)) != _ROS1_MAGIC:
                raise ValueError("not a ROS1 bag (no #ROSBAG V2.0 line)")
            for fields, body in _ros1_records(f):
                if fields.get("op", b"\0")[:1] != bytes([_OP_CHUNK]):
                    continue
                codec = codecs.get(fields.get("compression", b"none"))
                try:
                    if codec is None:
                        raise ValueError(f"unknown compression {fields.get('compression')!r}")
                    yield codec(body), f.tell()
                except Exception as err:  # a damaged chunk: bz2 / lz4 errors
                    self._stop = f"chunk at byte {f.tell() - len(body)}: {type(err).__name__}"
                    return
            else:
                if f.tell() < self.path.stat().st_size:
                    self._stop = f"incomplete record at byte {f.tell()}"

    def _inner(self) -> Iterator[tuple[int, dict[str, bytes], bytes, int]]:
        import io

        for chunk, offset in self._chunks():
            for fields, body in _ros1_records(io.BytesIO(chunk)):
                yield fields.get("op", b"\0")[0], fields, body, offset

    def open(self) -> None:
        conns: dict[int, Connection] = {}
        counts: dict[int, int] = {}
        span = _Span()
        stopped_at = len(_ROS1_MAGIC)
        for op, fields, body, offset in self._inner():
            if op == _OP_CONNECTION:
                cid = int.from_bytes(fields["conn"], "little")
                if cid not in conns:
                    conns[cid] = self._connection(cid, fields, _ros1_fields(body))
            elif op == _OP_MESSAGE:
                cid = int.from_bytes(fields["conn"], "little")
                counts[cid] = counts.get(cid, 0) + 1
                span.add(_ros1_time(fields["time"]))
            stopped_at = offset
        self.connections = [c._replace(msgcount=counts.get(i, 0)) for i, c in conns.items()]
        size = self.path.stat().st_size
        self.salvage = Salvage(sum(counts.values()), span.seconds, stopped_at, size, self._stop)

    def _connection(self, cid: int, fields: dict[str, bytes], conn: dict[str, bytes]) -> Connection:
        from rosbags.interfaces import ConnectionExtRosbag1
        from rosbags.typesys.msg import normalize_msgtype

        text = {k: v.decode("utf-8", errors="replace") for k, v in conn.items()}
        msgtype = normalize_msgtype(text.get("type", ""))  # ROS1 spells pkg/Type
        msgdef = MessageDefinition(MessageDefinitionFormat.MSG, text.get("message_definition", ""))
        latching = text.get("latching")
        ext = ConnectionExtRosbag1(text.get("callerid"), int(latching) if latching else None)
        topic = fields["topic"].decode("utf-8", errors="replace")
        return Connection(cid, topic, msgtype, msgdef, text.get("md5sum", ""), 0, ext, self)

    def messages(
        self, connections: Sequence[Connection] = ()
    ) -> Iterator[tuple[Connection, int, bytes]]:
        """``(connection, receive time ns, raw message)`` of ``connections`` (default: all), in
        file order, up to the damage."""
        wanted = {c.id: c for c in (connections or self.connections)}
        for op, fields, body, _ in self._inner():
            if op == _OP_MESSAGE:
                conn = wanted.get(int.from_bytes(fields["conn"], "little"))
                if conn is not None:
                    yield conn, _ros1_time(fields["time"]), body

    def close(self) -> None:
        """Nothing held open between reads."""


def _ros1_time(raw: bytes) -> int:
    """A ROS1 ``time`` field (uint32 seconds, uint32 nanoseconds) in ns."""
    return int.from_bytes(raw[:4], "little") * 1_000_000_000 + int.from_bytes(raw[4:8], "little")
