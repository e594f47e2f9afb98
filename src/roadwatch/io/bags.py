"""ROS bags as recordings: ROS1 ``.bag``, ROS2 bag folders (sqlite3 or MCAP storage), bare ``.mcap``.

Reading streams the topic's raw messages from rosbags' readers in chunks and decodes each chunk
with :mod:`roadwatch.io.rosdecode` into numpy columns (memory: one chunk of raw messages plus the
columns of the recording). Types are decoded with the definitions stored in the bag itself
(ROS1 connection ``message_definition``, ROS2 / MCAP schema), falling back to roadwatch's own
``.msg`` files and the standard ROS types. Which field is which column comes from a
:class:`~roadwatch.io.bag_mapping.BagMapping` (built in for roadwatch's and the fused layout).

Time: each message's ``header.stamp`` (or the mapping's ``stamp`` field), so the frame rate is
measured. A stamp of zero is a legitimate time (relative clocks start at 0); only a stamp field
that is zero in every message (never set) falls back to the bag's receive time, and
:class:`BagRead` says which clock was used. Each distinct message time is one frame, numbered from
0 in time order.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import shutil
import tempfile
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pyarrow as pa
from rosbags.interfaces import Connection

from roadwatch.classes import CLASS_CODE, CLASS_NAMES, normalize_class
from roadwatch.errors import InputError
from roadwatch.io import rosmsg
from roadwatch.io.bag_mapping import (
    BUILTIN_MAPPINGS,
    LAYOUTS,
    RECEIVE_TIME,
    BagMapping,
    load_mapping,
    parse_path,
)
from roadwatch.io.rosdecode import ChunkDecoder, CorruptMessage, DecodedChunk, UnsupportedType
from roadwatch.io.salvage import Ros1SalvageReader, Ros2SqliteReader, Salvage, SalvageReader
from roadwatch.io.sniff import sniff_format
from roadwatch.recording import Recording

#: Default topic the writer uses.
DEFAULT_TOPIC = "/roadwatch/objects"
#: Formats :func:`write_bag` writes.
BAG_FORMATS: tuple[str, ...] = ("ros1", "ros2-sqlite3", "ros2-mcap", "mcap")
#: A chunk is decoded once it holds this many messages …
CHUNK_MESSAGES = 4096
#: … or this many bytes of raw messages.
CHUNK_BYTES = 32 * 2**20
#: Frames serialised at once by the writer.
WRITE_CHUNK_FRAMES = 2048
#: rosbag2 metadata version the writer produces.
ROSBAG2_VERSION = 9
_NS = 1_000_000_000
#: Integers up to this are exact in float64 (nanosecond times below ~104 days).
_EXACT_INT = 2**53
_KIND_NAMES = {"ros1": "ROS1 bag", "ros2": "ROS2 bag", "mcap": "MCAP file"}
_SIZE_COLUMNS = ("length", "width", "height")


@dataclass(frozen=True)
class BagTopic:
    """One topic of a bag: ``layout`` names the built-in mapping that reads it, if any."""

    name: str
    msgtype: str
    count: int
    layout: str | None


@dataclass
class _Bag:
    path: Path
    kind: str
    ros_version: int
    reader: Any
    connections: list[Connection]
    salvage: Salvage | None = None

    @property
    def what(self) -> str:
        return _KIND_NAMES[self.kind]

    def topics(self) -> list[BagTopic]:
        counts: dict[tuple[str, str], int] = {}
        for c in self.connections:
            counts[(c.topic, c.msgtype)] = counts.get((c.topic, c.msgtype), 0) + max(c.msgcount, 0)
        return [
            BagTopic(t, m, n, BUILTIN_MAPPINGS[m].name if m in BUILTIN_MAPPINGS else None)
            for (t, m), n in sorted(counts.items())
        ]


@contextlib.contextmanager
def _open(path: str | Path, *, strict: bool = False) -> Iterator[_Bag]:
    """Open any bag; every failure of the underlying reader becomes an :class:`InputError`.
    A bag its reader refuses for damage (an MCAP file or ROS1 bag cut short, a ROS 2 sqlite3
    bag without a readable ``metadata.yaml``) is read up to the damage
    (:mod:`roadwatch.io.salvage`) unless ``strict``; ``_Bag.salvage`` then says what was
    read."""
    from rosbags.rosbag1 import Reader as Reader1
    from rosbags.rosbag2 import Reader as Reader2
    from rosbags.rosbag2.storage_mcap import McapReader

    path = Path(path)
    kind = sniff_format(path)
    if kind not in _KIND_NAMES:
        raise InputError(f"not a ROS bag or MCAP file (looks like {kind})", source=path)
    try:
        if kind == "ros1":
            reader: Any = Reader1(path)
        elif kind == "ros2":
            reader = Reader2(path)
        else:
            reader = McapReader(path)
        reader.open()
    except Exception as err:
        refused = InputError(f"not a readable {_KIND_NAMES[kind]} ({_reason(err)})", source=path)
        reader = None if strict else _salvaged(path, kind)
        if reader is None:
            raise refused from None
    salvage = getattr(reader, "salvage", None)
    try:
        yield _Bag(
            path, kind, 1 if kind == "ros1" else 2, reader, list(reader.connections), salvage
        )
    finally:
        with contextlib.suppress(Exception):
            reader.close()


def _salvaged(path: Path, kind: str) -> Any:
    """A reader of what a damaged MCAP file or ROS1 bag holds before the damage, or of a ROS 2
    sqlite3 bag without a readable ``metadata.yaml``; None when that is no message at all, or
    another kind of damage (the file is then refused as it is)."""
    if kind == "mcap":
        reader: SalvageReader | Ros2SqliteReader | Ros1SalvageReader = SalvageReader(path)
    elif kind == "ros2" and path.is_dir() and any(path.glob("*.db3")):
        reader = Ros2SqliteReader(path)
    elif kind == "ros1":
        reader = Ros1SalvageReader(path)
    else:
        return None
    try:
        reader.open()
    except Exception:
        return None
    return reader if reader.salvage is not None and reader.salvage.messages else None


def _reason(err: BaseException) -> str:
    text = " ".join(str(err).split())
    return f"{type(err).__name__}: {text}" if text else type(err).__name__


def list_topics(path: str | Path) -> list[BagTopic]:
    """Topics of a bag with their message type and count."""
    with _open(path) as bag:
        return bag.topics()


def _listing(topics: Sequence[BagTopic]) -> str:
    return ", ".join(f"{t.name} ({t.msgtype}, {t.count} messages)" for t in topics) or "none"


def _choose(
    bag: _Bag, topic: str | None, mapping: BagMapping | None
) -> tuple[BagTopic, BagMapping]:
    topics = bag.topics()
    want = topic or (mapping.topic if mapping else None)
    if want is not None:
        found = [t for t in topics if t.name == want]
        if not found:
            raise InputError(f"no topic {want!r} (topics: {_listing(topics)})", source=bag.path)
        if len(found) > 1:
            raise InputError(
                f"topic {want!r} carries several message types ({_listing(found)})", source=bag.path
            )
        chosen = found[0]
    else:
        if mapping is not None and mapping.msgtype:
            cands = [t for t in topics if t.msgtype == mapping.msgtype]
        elif mapping is not None:
            misfits = {t.name: _misfit(bag, t, mapping) for t in topics}
            cands = [t for t in topics if misfits[t.name] is None]
            if not cands and len(topics) == 1:
                raise misfits[topics[0].name]  # type: ignore[misc]
        else:
            cands = [t for t in topics if t.msgtype in BUILTIN_MAPPINGS]
        if not cands:
            what = (
                f"no topic fits mapping '{mapping.name}'"
                if mapping is not None
                else "no topic with a known object message type; choose one with a topic and a "
                "field mapping"
            )
            raise InputError(f"{what} (topics: {_listing(topics)})", source=bag.path)
        if len(cands) > 1:
            raise InputError(
                f"ambiguous: {len(cands)} topics could be the objects; choose one with a topic "
                f"(candidates: {_listing(cands)})",
                source=bag.path,
            )
        chosen = cands[0]
    if mapping is None:
        if chosen.msgtype not in BUILTIN_MAPPINGS:
            raise InputError(
                f"topic {chosen.name} has type {chosen.msgtype}, which roadwatch does not know; "
                "give a field mapping",
                source=bag.path,
            )
        mapping = BUILTIN_MAPPINGS[chosen.msgtype]
    elif mapping.msgtype and mapping.msgtype != chosen.msgtype:
        raise InputError(
            f"topic {chosen.name} has type {chosen.msgtype}, the mapping is for {mapping.msgtype}",
            source=bag.path,
        )
    return chosen, mapping


def _misfit(bag: _Bag, topic: BagTopic, mapping: BagMapping) -> InputError | None:
    """Why the mapping does not fit the topic's message type (``None``: it fits)."""
    conns = [c for c in bag.connections if c.topic == topic.name and c.msgtype == topic.msgtype]
    try:
        _decoder(bag, conns, topic.msgtype, mapping)
    except InputError as err:
        return err
    return None


# ---------------------------------------------------------------------------- reading
#: The clock a bag's frame times are on: the messages' stamps or the bag's receive times.
Clock = Literal["stamp", "receive"]


@dataclass(frozen=True, eq=False)
class BagRead:
    """A bag's object topic read as a recording, with what was read and on which clock.

    ``stamp_field``: the mapping's stamp path (``None`` when the mapping reads the receive time
    or the type has no such field). ``clock``: ``stamp`` when the frame times are the messages'
    stamps, ``receive`` when they are the bag's receive times (no stamp field, or one that is
    zero in every message). ``salvage``: what a damaged file gave (None: the file is whole).
    """

    recording: Recording
    topic: str
    msgtype: str
    mapping: str
    stamp_field: str | None
    clock: Clock
    salvage: Salvage | None = None

    def clock_text(self) -> str:
        """One line for people: which clock the times are on and why."""
        if self.clock == "stamp":
            return f"message stamps ({self.stamp_field})"
        if self.stamp_field is None:
            return "the bag's receive time (the mapping reads no message stamp)"
        return f"the bag's receive time ({self.stamp_field} is zero in every message)"


def read_bag(
    path: str | Path,
    topic: str | None = None,
    mapping: BagMapping | str | Path | None = None,
    *,
    chunk_messages: int = CHUNK_MESSAGES,
) -> Recording:
    """Read the object topic of a bag into a :class:`Recording` (see :func:`read_bag_full`)."""
    return read_bag_full(path, topic, mapping, chunk_messages=chunk_messages).recording


def read_bag_full(
    path: str | Path,
    topic: str | None = None,
    mapping: BagMapping | str | Path | None = None,
    *,
    chunk_messages: int = CHUNK_MESSAGES,
    strict: bool = False,
) -> BagRead:
    """Read the object topic of a bag: the recording, the topic, mapping and clock used.

    ``topic``: which topic (default: the one topic whose type has a built-in mapping or matches
    ``mapping``; several candidates are an error listing them). ``mapping``: a
    :class:`BagMapping`, a layout name (``roadwatch``, ``fused``) or a TOML mapping file.
    Sizes ≤ 0 are read as not given (class defaults). Errors are :class:`InputError` naming
    the file (and the message, as ``row``, for a message that does not decode). A damaged bag
    (see :func:`_open`) is read up to the damage (``BagRead.salvage`` says how far) unless
    ``strict``.
    """
    path = Path(path)
    with _open(path, strict=strict) as bag:
        chosen, mp = _choose(bag, topic, load_mapping(mapping))
        conns = [
            c for c in bag.connections if c.topic == chosen.name and c.msgtype == chosen.msgtype
        ]
        decoder = _decoder(bag, conns, chosen.msgtype, mp)
        acc = _Accumulator(path, chosen.name, mp, decoder.kinds)
        raws: list[bytes] = []
        recv: list[int] = []
        size = 0
        try:
            for _, ts, raw in bag.reader.messages(conns):
                raws.append(raw)
                recv.append(ts)
                size += len(raw)
                if len(raws) >= chunk_messages or size >= CHUNK_BYTES:
                    acc.add(decoder, raws, recv)
                    raws, recv, size = [], [], 0
            if raws:
                acc.add(decoder, raws, recv)
        except InputError:
            raise
        except Exception as err:
            raise InputError(
                f"not a readable {bag.what} (message {acc.n_messages + len(raws) + 1} on "
                f"{chosen.name}: {_reason(err)})",
                source=path,
            ) from None
        return dataclasses.replace(acc.result(chosen.msgtype), salvage=bag.salvage)


def _decoder(bag: _Bag, conns: list[Connection], msgtype: str, mp: BagMapping) -> Any:
    try:
        defs = rosmsg.fielddefs_for(conns, bag.ros_version)
    except Exception as err:
        raise InputError(
            f"cannot parse the message definition stored for {msgtype} ({_reason(err)})",
            source=bag.path,
        ) from None
    if msgtype not in defs:
        raise InputError(
            f"the bag stores no definition of {msgtype} and roadwatch does not know it",
            source=bag.path,
        )
    object_fields = {col: parse_path(p) for col, p in mp.fields.items()}
    message_fields = {} if mp.stamp == RECEIVE_TIME else {"stamp": parse_path(mp.stamp)}
    args = dict(
        cdr=bag.ros_version == 2,
        objects=parse_path(mp.objects),
        object_fields=object_fields,
        message_fields=message_fields,
    )
    try:
        try:
            return _Decoding(ChunkDecoder(defs, msgtype, **args), defs, msgtype, args)
        except UnsupportedType:
            return _RosbagsDecoder(defs, msgtype, **args)
    except (ValueError, KeyError) as err:
        raise InputError(
            f"mapping '{mp.name}' does not fit {msgtype}: {err}", source=bag.path
        ) from None


class _Decoding:
    """The vectorised decoder; a chunk it cannot take (big-endian CDR) goes to rosbags."""

    def __init__(self, fast: ChunkDecoder, defs: Any, msgtype: str, args: dict[str, Any]) -> None:
        self.fast = fast
        self.kinds = fast.kinds
        self._slow_args = (defs, msgtype, args)
        self._slow: _RosbagsDecoder | None = None

    def decode(self, raws: Sequence[bytes]) -> DecodedChunk:
        try:
            return self.fast.decode(raws)
        except UnsupportedType:
            if self._slow is None:
                defs, msgtype, args = self._slow_args
                self._slow = _RosbagsDecoder(defs, msgtype, **args)
            return self._slow.decode(raws)


class _RosbagsDecoder:
    """Decodes with rosbags, one message at a time (for types the vectorised decoder lacks)."""

    def __init__(self, defs: Any, msgtype: str, **args: Any) -> None:
        from rosbags.typesys.base import normalize_fieldname

        self.kinds = _kinds(defs, msgtype, args)
        self.store = rosmsg.store_from_fielddefs(defs, msgtype)
        self.msgtype = msgtype
        self.cdr = args["cdr"]
        self.objects = args["objects"]
        self.object_fields = args["object_fields"]
        self.message_fields = args["message_fields"]
        self._norm = normalize_fieldname

    def _get(self, obj: Any, path: Sequence[str | int]) -> Any:
        for tok in path:
            obj = obj[tok] if isinstance(tok, int) else getattr(obj, self._norm(tok))
        return obj

    def decode(self, raws: Sequence[bytes]) -> DecodedChunk:
        counts = np.zeros(len(raws), dtype=np.int64)
        msg_vals: dict[str, list[Any]] = {}
        obj_vals: dict[str, list[Any]] = {k: [] for k in self.object_fields}
        for i, raw in enumerate(raws):
            try:
                msg = (
                    self.store.deserialize_cdr(raw, self.msgtype)
                    if self.cdr
                    else self.store.deserialize_ros1(raw, self.msgtype)
                )
            except Exception as err:
                raise CorruptMessage(i, _reason(err)) from None
            for key, path in self.message_fields.items():
                _put(msg_vals, key, self.kinds[key], self._get(msg, path))
            objs = [msg] if not self.objects else self._get(msg, self.objects)
            counts[i] = len(objs)
            for o in objs:
                for key, path in self.object_fields.items():
                    obj_vals[key].append(self._get(o, path))
        message = {k: np.asarray(v) for k, v in msg_vals.items()}
        objects: dict[str, Any] = {}
        for key, vals in obj_vals.items():
            objects[key] = (
                pa.array(vals, pa.large_string())
                if self.kinds[key] == "string"
                else np.asarray(vals)
            )
        return DecodedChunk(counts=counts, message=message, objects=objects)


def _kinds(defs: Any, msgtype: str, args: dict[str, Any]) -> dict[str, str]:
    from roadwatch.io.rosdecode import _Compiler, capture_kind

    comp = _Compiler(defs)
    obj_type = msgtype
    if args["objects"]:
        obj_type = comp.resolve(msgtype, args["objects"])[1][0][1]
    kinds = {k: capture_kind(defs, msgtype, p) for k, p in args["message_fields"].items()}
    kinds.update({k: capture_kind(defs, obj_type, p) for k, p in args["object_fields"].items()})
    return kinds


def _put(vals: dict[str, list[Any]], key: str, kind: str, value: Any) -> None:
    if kind == "time":
        vals.setdefault(f"{key}.sec", []).append(value.sec)
        vals.setdefault(f"{key}.nanosec", []).append(value.nanosec)
    else:
        vals.setdefault(key, []).append(value)


class _Accumulator:
    """Collects decoded chunks as compact columns (codes and floats, no per-object objects)."""

    def __init__(self, path: Path, topic: str, mapping: BagMapping, kinds: dict[str, str]) -> None:
        self.path = path
        self.topic = topic
        self.mapping = mapping
        self.kinds = kinds
        self.n_messages = 0
        self.counts: list[np.ndarray] = []
        self.recv: list[np.ndarray] = []
        self.stamp: dict[str, list[np.ndarray]] = {}
        self.cols: dict[str, list[np.ndarray]] = {}
        self.track_codes: dict[str | int, int] = {}
        self.class_table = mapping.class_table()
        self.unknown = normalize_class(mapping.unknown_class) if mapping.unknown_class else None

    def add(self, decoder: Any, raws: list[bytes], recv: list[int]) -> None:
        try:
            chunk = decoder.decode(raws)
        except CorruptMessage as err:
            raise InputError(
                f"message on {self.topic} is corrupt ({err.what})",
                source=self.path,
                row=self.n_messages + err.index + 1,
            ) from None
        except pa.ArrowInvalid as err:
            raise InputError(
                f"message on {self.topic} holds a string that is not UTF-8 ({err})",
                source=self.path,
            ) from None
        self.counts.append(chunk.counts)
        self.recv.append(np.asarray(recv, dtype=np.int64))
        for key, val in chunk.message.items():
            self.stamp.setdefault(key, []).append(np.asarray(val))
        for key, val in chunk.objects.items():
            if key == "track_id":
                col = self._track_codes(val)
            elif key == "class":
                col = self._class_codes(val, chunk.counts)
            else:
                col = np.asarray(val, dtype=np.float64)
            self.cols.setdefault(key, []).append(col)
        self.n_messages += len(raws)

    def _track_codes(self, val: Any) -> np.ndarray:
        if isinstance(val, pa.Array | pa.ChunkedArray):
            from roadwatch.io.rosdecode import dictionary

            idx, names = dictionary(val)
        else:
            uniq, idx = np.unique(np.asarray(val), return_inverse=True)
            names = [str(int(u)) if np.issubdtype(uniq.dtype, np.integer) else str(u) for u in uniq]
        lut = np.array(
            [self.track_codes.setdefault(n, len(self.track_codes)) for n in names], np.int64
        )
        return lut[idx.reshape(-1)] if len(lut) else np.zeros(0, np.int64)

    def _class_codes(self, val: Any, counts: np.ndarray) -> np.ndarray:
        if isinstance(val, pa.Array | pa.ChunkedArray):
            from roadwatch.io.rosdecode import dictionary

            idx, keys = dictionary(val)
            lookup: list[str | int] = [str(k).upper() for k in keys]
        else:
            uniq, idx = np.unique(np.asarray(val), return_inverse=True)
            lookup = [int(u) for u in uniq]
        codes = np.empty(len(lookup), dtype=np.int8)
        for i, key in enumerate(lookup):
            name = self.class_table.get(key)
            if name is None and isinstance(key, str) and not self.class_table:
                try:
                    name = normalize_class(key)
                except ValueError:
                    name = None
            if name is None:
                name = self.unknown
            if name is None:
                obj = int(np.flatnonzero(idx.reshape(-1) == i)[0])
                msg = int(np.searchsorted(np.cumsum(counts), obj, side="right"))
                raise InputError(
                    f"unknown class {key!r} on {self.topic} (mapping '{self.mapping.name}' knows "
                    f"{sorted(map(str, self.class_table)) or 'the contract names'}; set unknown_class)",
                    source=self.path,
                    field=self.mapping.fields.get("class"),
                    row=self.n_messages + msg + 1,
                )
            codes[i] = CLASS_CODE[name]
        return codes[idx.reshape(-1)] if len(codes) else np.zeros(0, np.int8)

    def _message_times(self) -> tuple[np.ndarray, Clock]:
        """Per-message times, s, and the clock they are on (see the module docstring)."""
        recv = np.concatenate(self.recv)
        kind = self.kinds.get("stamp")
        if kind is None:
            return _ns_to_s(recv), "receive"
        if kind == "time":
            sec = np.concatenate(self.stamp["stamp.sec"]).astype(np.int64)
            nsec = np.concatenate(self.stamp["stamp.nanosec"]).astype(np.int64)
            stamps = _ns_to_s(sec * _NS + nsec)
        elif kind == "int":
            stamps = _ns_to_s(np.concatenate(self.stamp["stamp"]).astype(np.int64))
        else:
            stamps = np.concatenate(self.stamp["stamp"]).astype(np.float64)
            bad = np.flatnonzero(~np.isfinite(stamps))
            if len(bad):
                raise InputError(
                    f"stamp on {self.topic} is not a finite number ({stamps[bad[0]]})",
                    source=self.path,
                    field=self.mapping.stamp,
                    row=int(bad[0]) + 1,
                )
        if not np.any(stamps):
            return _ns_to_s(recv), "receive"
        return stamps, "stamp"

    def result(self, msgtype: str) -> BagRead:
        """The recording of every chunk added, with the topic, mapping and clock it was read on."""
        if not self.n_messages:
            raise InputError(f"no messages on topic {self.topic}", source=self.path)
        counts = np.concatenate(self.counts)
        t_msg, clock = self._message_times()
        frame_msg = np.unique(t_msg, return_inverse=True)[1].reshape(-1)
        cols = {k: np.concatenate(v) for k, v in self.cols.items()}
        if not counts.sum():
            raise InputError(
                f"no detections ({self.n_messages} messages on {self.topic}, all empty)",
                source=self.path,
            )
        names = np.empty(len(self.track_codes), dtype=object)
        for name, code in self.track_codes.items():
            names[code] = str(name)
        for s in _SIZE_COLUMNS:
            if s in cols:
                cols[s] = np.where(cols[s] > 0, cols[s], np.nan)
        classes = cols.pop("class", None)
        track = cols.pop("track_id")
        recording = Recording.from_columns(
            np.repeat(t_msg, counts),
            names[track],
            cols.pop("x"),
            cols.pop("y"),
            classes=None if classes is None else np.asarray(CLASS_NAMES, dtype=object)[classes],
            frame=np.repeat(frame_msg, counts),
            source=str(self.path),
            **cols,
        )
        stamp = None if self.kinds.get("stamp") is None else self.mapping.stamp
        return BagRead(recording, self.topic, msgtype, self.mapping.name, stamp, clock)


def _ns_to_s(ns: np.ndarray) -> np.ndarray:
    """Nanoseconds → seconds, exact to the nearest float64 (below 2**53 ns: one rounding)."""
    ns = np.asarray(ns, dtype=np.int64)
    small = np.abs(ns) < _EXACT_INT
    out = ns / 1e9
    if not small.all():
        big = ~small
        out[big] = (ns[big] // _NS).astype(np.float64) + (ns[big] % _NS) / 1e9
    return out


def _s_to_sec_nsec(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Seconds → (sec, nanosec) rounded to the nearest nanosecond (inverse of :func:`_ns_to_s`)."""
    t = np.asarray(t, dtype=np.float64)
    sec = np.floor(t)
    nsec = np.rint((t - sec) * 1e9).astype(np.int64)
    carry = nsec >= _NS
    sec = sec.astype(np.int64) + carry
    nsec = np.where(carry, nsec - _NS, nsec)
    return sec, nsec


# ---------------------------------------------------------------------------- writing
def write_bag(
    recording: Recording,
    path: str | Path,
    format: Literal["ros1", "ros2-sqlite3", "ros2-mcap", "mcap"] = "ros1",
    topic: str = DEFAULT_TOPIC,
    layout: Literal["roadwatch", "fused"] = "roadwatch",
    *,
    frame_id: str = "map",
    serializer: Literal["numpy", "rosbags"] = "numpy",
) -> Path:
    """Write a recording as a bag: one message per frame, stamped with the frame's time.

    ``format``: ``ros1`` (``.bag`` file), ``ros2-sqlite3`` / ``ros2-mcap`` (ROS2 bag folder),
    ``mcap`` (one bare ``.mcap`` file). ``layout``: ``roadwatch``
    (``roadwatch_msgs/msg/TrackedObjectArray``) or ``fused`` (``fusion_msgs/msg/FusedObjectList``;
    track ids that are not integers are renumbered 0..n-1 in track order, yaw and score are not
    carried). The bag is written beside ``path`` and renamed into place, so a failure leaves
    no partial bag. Per-row times inside one frame become the frame's (earliest) time.
    ``serializer``: ``numpy`` (vectorised, :mod:`roadwatch.io.rosencode`) or ``rosbags``
    (message objects through rosbags' serialisers: the slow reference; same bytes).
    """
    if format not in BAG_FORMATS:
        raise ValueError(f"unknown bag format {format!r} (expected {', '.join(BAG_FORMATS)})")
    if layout not in LAYOUTS:
        raise ValueError(f"unknown layout {layout!r} (expected {', '.join(LAYOUTS)})")
    path = Path(path)
    ros_version = 1 if format == "ros1" else 2
    store = rosmsg.typestore(ros_version)
    msgtype = LAYOUTS[layout].msgtype
    assert msgtype
    if serializer not in ("numpy", "rosbags"):
        raise ValueError(f"unknown serializer {serializer!r}")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmpdir = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
    try:
        target = tmpdir / ("bag" if format == "mcap" else path.name)
        if format == "ros1":
            from rosbags.rosbag1 import Writer as Writer1

            writer: Any = Writer1(target)
        else:
            from rosbags.rosbag2 import StoragePlugin
            from rosbags.rosbag2 import Writer as Writer2

            plugin = StoragePlugin.SQLITE3 if format == "ros2-sqlite3" else StoragePlugin.MCAP
            writer = Writer2(target, version=ROSBAG2_VERSION, storage_plugin=plugin)
        with writer:
            conn = writer.add_connection(topic, msgtype, typestore=store)
            for stamp_ns, raw in _serialized(
                recording, layout, store, ros_version, frame_id, serializer
            ):
                writer.write(conn, stamp_ns, raw)
        produced = target / "bag.mcap" if format == "mcap" else target
        _replace(produced, path)
    finally:
        shutil.rmtree(tmpdir, ignore_errors=True)
    return path


def _serialized(
    rec: Recording, layout: str, store: Any, ros_version: int, frame_id: str, serializer: str
) -> Iterator[tuple[int, bytes | memoryview]]:
    """``(stamp ns, serialised message)`` per frame, in frame order."""
    msgtype = LAYOUTS[layout].msgtype
    if serializer == "rosbags":
        build = _build_roadwatch if layout == "roadwatch" else _build_fused
        serialize = store.serialize_ros1 if ros_version == 1 else store.serialize_cdr
        for _seq, stamp_ns, msg in build(rec, store, ros_version, frame_id):
            yield stamp_ns, serialize(msg, msgtype)
        return
    from roadwatch.io.rosencode import ObjectColumns, encode

    sec, nsec = _s_to_sec_nsec(rec.frame_times)
    offsets = rec.frame_offsets
    zeros = np.zeros(rec.n_rows)
    if layout == "roadwatch":
        cols = [rec.x, rec.y, rec.z, rec.vx, rec.vy, zeros, rec.yaw, rec.length, rec.width]
        cols += [rec.height, rec.score]
        ids, id_pool = rec.track, [str(n).encode() for n in rec.track_names]
    else:
        cols = [rec.x, rec.y, rec.z, rec.vx, rec.vy, zeros, rec.length, rec.width, rec.height]
        ids, id_pool = _fused_ids(rec)[rec.track], []
    floats = np.stack(cols, axis=1)
    class_pool = [c.encode() for c in CLASS_NAMES]
    for k0 in range(0, rec.n_frames, WRITE_CHUNK_FRAMES):
        k1 = min(k0 + WRITE_CHUNK_FRAMES, rec.n_frames)
        rows = rec.frame_order[offsets[k0] : offsets[k1]]
        raws = encode(
            layout,
            cdr=ros_version == 2,
            seq=np.arange(k0, k1),
            sec=sec[k0:k1],
            nanosec=nsec[k0:k1],
            frame_id=frame_id,
            objects=ObjectColumns(
                counts=np.diff(offsets[k0 : k1 + 1]),
                floats=floats[rows],
                ids=ids[rows],
                classes=rec.cls[rows],
            ),
            id_pool=id_pool,
            class_pool=class_pool,
        )
        for k, raw in zip(range(k0, k1), raws, strict=True):
            yield int(sec[k]) * _NS + int(nsec[k]), raw


def _replace(src: Path, dst: Path) -> None:
    """Move ``src`` onto ``dst``; an existing folder at ``dst`` is swapped out, then removed."""
    if dst.is_dir() and not dst.is_symlink():
        old = dst.with_name(f".{dst.name}.old-{os.getpid()}")
        os.replace(dst, old)
        os.replace(src, dst)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(src, dst)


def _headers(recording: Recording, store: Any, ros_version: int, frame_id: str) -> Iterator[Any]:
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    sec, nsec = _s_to_sec_nsec(recording.frame_times)
    for k in range(recording.n_frames):
        stamp = Time(sec=int(sec[k]), nanosec=int(nsec[k]))
        if ros_version == 1:
            yield k, int(sec[k]) * _NS + int(nsec[k]), Header(seq=k, stamp=stamp, frame_id=frame_id)
        else:
            yield k, int(sec[k]) * _NS + int(nsec[k]), Header(stamp=stamp, frame_id=frame_id)


def _build_roadwatch(
    rec: Recording, store: Any, ros_version: int, frame_id: str
) -> Iterator[tuple[int, int, Any]]:
    Obj = store.types[rosmsg.TRACKED_OBJECT]
    Arr = store.types[rosmsg.TRACKED_OBJECT_ARRAY]
    Point = store.types["geometry_msgs/msg/Point"]
    Vector3 = store.types["geometry_msgs/msg/Vector3"]
    ids = rec.track_id.astype(str)
    classes = rec.class_name.astype(str)
    cols = {
        c: getattr(rec, c).tolist()
        for c in ("x", "y", "z", "vx", "vy", "yaw", "length", "width", "height", "score")
    }
    for k, stamp_ns, header in _headers(rec, store, ros_version, frame_id):
        objs = []
        for i in rec.frame_rows(k).tolist():
            objs.append(
                Obj(
                    id=ids[i],
                    classification=classes[i],
                    position=Point(x=cols["x"][i], y=cols["y"][i], z=cols["z"][i]),
                    velocity=Vector3(x=cols["vx"][i], y=cols["vy"][i], z=0.0),
                    yaw=cols["yaw"][i],
                    size=Vector3(x=cols["length"][i], y=cols["width"][i], z=cols["height"][i]),
                    score=cols["score"][i],
                )
            )
        yield k, stamp_ns, Arr(header=header, objects=objs)


def _fused_ids(rec: Recording) -> np.ndarray:
    names = rec.track_names.astype(str)
    numeric = all(n.isdigit() and int(n) < 2**32 for n in names)
    return names.astype(np.int64) if numeric else np.arange(len(names), dtype=np.int64)


def _build_fused(
    rec: Recording, store: Any, ros_version: int, frame_id: str
) -> Iterator[tuple[int, int, Any]]:
    Obj = store.types[rosmsg.FUSED_OBJECT]
    Lst = store.types[rosmsg.FUSED_OBJECT_LIST]
    ids = _fused_ids(rec)[rec.track]
    pos = np.stack([rec.x, rec.y, rec.z], axis=1)
    vel = np.stack([rec.vx, rec.vy, np.zeros(rec.n_rows)], axis=1)
    dim = np.stack([rec.length, rec.width, rec.height], axis=1)
    for k, stamp_ns, header in _headers(rec, store, ros_version, frame_id):
        objs = [
            Obj(
                object_ID=int(ids[i]),
                object_class=int(rec.cls[i]),
                position=pos[i].copy(),
                speed=vel[i].copy(),
                dimensions=dim[i].copy(),
            )
            for i in rec.frame_rows(k).tolist()
        ]
        yield k, stamp_ns, Lst(header=header, object_list=objs)
