"""Vectorised decoding of serialised ROS messages (ROS1 and CDR) into numpy columns.

rosbags deserialises one message at a time into Python objects; a 15-minute bag of 40 objects
per message is ~900,000 objects. This module decodes a *chunk* of raw messages of one type at
once: a program compiled from the type's field definitions walks all messages of the chunk in
parallel (one offset per message, numpy arithmetic), and the sequence of objects in parallel over
messages, one object index at a time. Only the fields a :class:`~roadwatch.io.bag_mapping.BagMapping`
asks for are gathered; the rest is skipped by its serialised size.

Serialisation rules: ROS1 is little endian, unaligned, strings and sequences prefixed with a
``uint32`` length. CDR (ROS2) has a 4-byte encapsulation header, then every primitive aligned to
its own size relative to the end of that header; strings and sequences prefixed with a 4-aligned
``uint32`` (string lengths count the terminating NUL).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
from rosbags.interfaces import Nodetype

#: numpy dtypes of the ROS primitive types (little endian; big-endian CDR swaps them).
PRIMITIVES: dict[str, str] = {
    "bool": "u1",
    "byte": "u1",
    "char": "u1",
    "octet": "u1",
    "int8": "i1",
    "uint8": "u1",
    "int16": "<i2",
    "uint16": "<u2",
    "int32": "<i4",
    "uint32": "<u4",
    "int64": "<i8",
    "uint64": "<u8",
    "float32": "<f4",
    "float64": "<f8",
}
#: Bytes of the CDR encapsulation header.
CDR_HEADER = 4
#: Trailing padding CDR writers may add after the last field, bytes.
CDR_MAX_TRAILING = 3
_U4 = np.dtype("<u4")

# instruction codes
_PRIM, _STR, _ARR, _SEQP, _SEQ, _OBJ = range(6)


class UnsupportedType(Exception):
    """The type holds something the vectorised decoder does not handle (e.g. ``wstring``)."""


class CorruptMessage(Exception):
    """A message does not match its definition; ``index`` is its position in the chunk."""

    def __init__(self, index: int, what: str) -> None:
        super().__init__(what)
        self.index = index
        self.what = what


@dataclass(frozen=True)
class Capture:
    """A resolved field: its kind is ``int``, ``float``, ``string`` or ``time`` (sec + nanosec)."""

    key: str
    kind: str


# ---------------------------------------------------------------------------- compilation
def _prim_dtype(name: str) -> np.dtype:
    if name not in PRIMITIVES:
        raise UnsupportedType(f"primitive type {name!r}")
    return np.dtype(PRIMITIVES[name])


def _kind_of(dtype: np.dtype) -> str:
    return "float" if dtype.kind == "f" else "int"


class _Compiler:
    """Turns a type's field definitions into a nested instruction list with capture keys."""

    def __init__(self, defs: Mapping[str, Any]) -> None:
        self.defs = defs

    def fields(self, typename: str) -> list[tuple[str, Any]]:
        if typename not in self.defs:
            raise KeyError(typename)
        return list(self.defs[typename][1])

    def resolve(self, typename: str, path: Sequence[str | int]) -> Any:
        """The field description at ``path`` (names and array indices) inside ``typename``."""
        desc: Any = (Nodetype.NAME, typename)
        for tok in path:
            if isinstance(tok, int):
                if desc[0] != Nodetype.ARRAY:
                    raise ValueError(f"[{tok}] on a field that is not a fixed-size array")
                if tok >= desc[1][1]:
                    raise ValueError(f"index {tok} out of range (array of {desc[1][1]})")
                desc = desc[1][0]
            else:
                if desc[0] != Nodetype.NAME:
                    raise ValueError(f"{tok!r} is not a field of a message")
                names = dict(self.fields(desc[1]))
                if tok not in names:
                    raise ValueError(
                        f"type {desc[1]} has no field {tok!r} (fields: {', '.join(names)})"
                    )
                desc = names[tok]
        return desc

    def program(
        self,
        desc: Any,
        path: tuple[str | int, ...],
        caps: Mapping[tuple[str | int, ...], str],
        objects: tuple[str | int, ...] | None,
        obj_caps: Mapping[tuple[str | int, ...], str],
    ) -> list[tuple[Any, ...]]:
        """Instructions for the value ``desc`` found at ``path``."""
        node = desc[0]
        if objects is not None and path == objects:
            if node != Nodetype.SEQUENCE or desc[1][0][0] != Nodetype.NAME:
                raise ValueError("the objects path must name a sequence of messages")
            sub = self.program(desc[1][0], (), obj_caps, None, {})
            return [(_OBJ, sub, self.min_size(desc[1][0]))]
        if node == Nodetype.NAME:
            out: list[tuple[Any, ...]] = []
            for name, fdesc in self.fields(desc[1]):
                out.extend(self.program(fdesc, (*path, name), caps, objects, obj_caps))
            return out
        if node == Nodetype.BASE:
            base = desc[1][0]
            if base == "string":
                return [(_STR, caps.get(path))]
            return [(_PRIM, _prim_dtype(base), caps.get(path))]
        if node == Nodetype.ARRAY:
            elem, n = desc[1]
            if elem[0] == Nodetype.BASE and elem[1][0] != "string":
                dt = _prim_dtype(elem[1][0])
                picks = {i: caps[(*path, i)] for i in range(n) if (*path, i) in caps}
                return [(_ARR, dt, n, picks)]
            out = []
            for i in range(n):
                out.extend(self.program(elem, (*path, i), caps, objects, obj_caps))
            return out
        assert node == Nodetype.SEQUENCE
        elem = desc[1][0]
        if any(p[: len(path)] == path for p in caps) or (
            objects is not None and objects[: len(path)] == path
        ):
            raise ValueError(f"cannot read a field inside the variable-length sequence {path}")
        if elem[0] == Nodetype.BASE and elem[1][0] != "string":
            return [(_SEQP, _prim_dtype(elem[1][0]))]
        sub = self.program(elem, (), {}, None, {})
        return [(_SEQ, sub, self.min_size(elem))]

    def min_size(self, desc: Any) -> int:
        """Smallest serialised size of a value (bytes, without padding): bounds sequence counts."""
        node = desc[0]
        if node == Nodetype.BASE:
            return 4 if desc[1][0] == "string" else _prim_dtype(desc[1][0]).itemsize
        if node == Nodetype.NAME:
            return sum(self.min_size(f) for _, f in self.fields(desc[1]))
        if node == Nodetype.ARRAY:
            return desc[1][1] * self.min_size(desc[1][0])
        return 4


def capture_kind(defs: Mapping[str, Any], typename: str, path: Sequence[str | int]) -> str:
    """``int``, ``float``, ``string`` or ``time`` for the field at ``path``; ``ValueError`` if
    it is none of these (e.g. a nested message that is not a time)."""
    desc = _Compiler(defs).resolve(typename, path)
    if desc[0] == Nodetype.BASE:
        base = desc[1][0]
        if base == "string":
            return "string"
        return _kind_of(_prim_dtype(base))
    if desc[0] == Nodetype.NAME:
        names = [n for n, _ in _Compiler(defs).fields(desc[1])]
        if names[:2] in (["sec", "nanosec"], ["secs", "nsecs"]):
            return "time"
    raise ValueError(f"field {'.'.join(map(str, path))} is not a number, string or time")


# ---------------------------------------------------------------------------- decoder
@dataclass
class DecodedChunk:
    """Columns of one chunk. ``counts``: objects per message; ``message``: message-level values
    (e.g. the stamp) per message; ``objects``: object-level values, one per object (strings as
    pyarrow string arrays)."""

    counts: np.ndarray
    message: dict[str, np.ndarray]
    objects: dict[str, np.ndarray | pa.Array]


class ChunkDecoder:
    """Decodes chunks of serialised messages of one type into numpy columns.

    ``message_fields`` maps keys to paths in the message (e.g. the stamp); ``object_fields``
    keys to paths inside one element of the ``objects`` sequence (``()``: the message is the
    object). A time field is captured as two keys, ``<key>.sec`` and ``<key>.nanosec``.
    """

    def __init__(
        self,
        defs: Mapping[str, Any],
        msgtype: str,
        *,
        cdr: bool,
        objects: tuple[str | int, ...],
        object_fields: Mapping[str, tuple[str | int, ...]],
        message_fields: Mapping[str, tuple[str | int, ...]],
    ) -> None:
        comp = _Compiler(defs)
        self.cdr = cdr
        self.per_message = objects == ()
        self.kinds: dict[str, str] = {}
        caps: dict[tuple[str | int, ...], str] = {}
        obj_caps: dict[tuple[str | int, ...], str] = {}
        obj_type = msgtype
        if not self.per_message:
            odesc = comp.resolve(msgtype, objects)
            if odesc[0] != Nodetype.SEQUENCE or odesc[1][0][0] != Nodetype.NAME:
                raise ValueError(f"{'.'.join(map(str, objects))} is not a sequence of messages")
            obj_type = odesc[1][0][1]
        for target, fields, typename in (
            (caps, message_fields, msgtype),
            (caps if self.per_message else obj_caps, object_fields, obj_type),
        ):
            for key, path in fields.items():
                kind = capture_kind(defs, typename, path)
                self.kinds[key] = kind
                if kind == "time":
                    sub = [n for n, _ in comp.fields(comp.resolve(typename, path)[1])]
                    target[(*path, sub[0])] = f"{key}.sec"
                    target[(*path, sub[1])] = f"{key}.nanosec"
                else:
                    target[tuple(path)] = key
        self.object_keys = set(object_fields)
        self.program = comp.program(
            (Nodetype.NAME, msgtype), (), caps, None if self.per_message else objects, obj_caps
        )

    def decode(self, raws: Sequence[bytes | memoryview]) -> DecodedChunk:
        """Decode a chunk of raw messages; raises :class:`CorruptMessage` naming the first bad one."""
        m = len(raws)
        lengths = np.fromiter((len(r) for r in raws), dtype=np.int64, count=m)
        starts = np.zeros(m, dtype=np.int64)
        np.cumsum(lengths[:-1], out=starts[1:])
        buf = np.frombuffer(b"".join(raws), dtype=np.uint8)
        base = starts.copy()
        if self.cdr:
            short = np.flatnonzero(lengths < CDR_HEADER)
            if short.size:
                raise CorruptMessage(int(short[0]), "shorter than the CDR header")
            kind = buf[starts + 1]
            if not np.all((buf[starts] == 0) & (kind <= 1)):
                bad = int(np.flatnonzero((buf[starts] != 0) | (kind > 1))[0])
                raise CorruptMessage(bad, "unknown CDR encapsulation")
            if not np.all(kind == 1):
                raise UnsupportedType("big-endian CDR")
            base += CDR_HEADER
        run = _Run(buf, base, starts + lengths, self.cdr)
        sel = np.arange(m, dtype=np.int64)
        if self.per_message:
            run.obj_total = m
            run.execute(self.program, sel, sel, in_objects=True)
            counts = np.ones(m, dtype=np.int64)
        else:
            run.execute(self.program, sel, sel, in_objects=False)
            counts = run.counts
        end = run.base + run.r
        over = end > run.end
        slack = run.end - end
        bad = over | (slack > (CDR_MAX_TRAILING if self.cdr else 0))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            what = "truncated" if over[i] else f"{int(slack[i])} bytes left over"
            raise CorruptMessage(i, f"does not match its definition ({what})")
        message: dict[str, np.ndarray] = {}
        objects: dict[str, np.ndarray | pa.Array] = {}
        for key, value in run.out.items():
            owner = key.split(".")[0]
            target = objects if owner in self.object_keys else message
            if isinstance(value, tuple):
                target[key] = _strings(buf, *value)
            else:
                target[key] = value
        return DecodedChunk(counts=counts, message=message, objects=objects)


class _Run:
    """State of one decode: offsets relative to each message's data start, and the outputs."""

    def __init__(self, buf: np.ndarray, base: np.ndarray, end: np.ndarray, cdr: bool) -> None:
        self.buf = buf
        self.base = base
        self.end = end
        self.cdr = cdr
        self.r = np.zeros(len(base), dtype=np.int64)
        self.out: dict[str, Any] = {}
        self.counts = np.zeros(len(base), dtype=np.int64)
        self.obj_total = 0

    def align(self, sel: np.ndarray, a: int) -> None:
        if self.cdr and a > 1:
            self.r[sel] = (self.r[sel] + (a - 1)) & -a

    def pos(self, sel: np.ndarray, size: int) -> np.ndarray:
        """Absolute positions of ``size`` bytes at the current offsets, checked against the end."""
        p = self.base[sel] + self.r[sel]
        over = p + size > self.end[sel]
        if over.any():
            raise CorruptMessage(int(sel[np.flatnonzero(over)[0]]), "truncated")
        return p

    def gather(self, p: np.ndarray, dt: np.dtype) -> np.ndarray:
        if dt.itemsize == 1:
            return self.buf[p].view(dt)
        idx = p[:, None] + np.arange(dt.itemsize)
        return np.ascontiguousarray(self.buf[idx]).view(dt)[:, 0]

    def store(self, key: str, rows: np.ndarray, values: np.ndarray, in_objects: bool) -> None:
        if key not in self.out:
            n = self.obj_total if in_objects else len(self.base)
            self.out[key] = np.zeros(n, dtype=values.dtype)
        self.out[key][rows] = values

    def store_str(
        self, key: str, rows: np.ndarray, p: np.ndarray, n: np.ndarray, objs: bool
    ) -> None:
        if key not in self.out:
            size = self.obj_total if objs else len(self.base)
            self.out[key] = (np.zeros(size, np.int64), np.zeros(size, np.int64))
        starts, lens = self.out[key]
        starts[rows] = p
        lens[rows] = n

    def execute(
        self, prog: list[tuple[Any, ...]], sel: np.ndarray, rows: np.ndarray, *, in_objects: bool
    ) -> None:
        r = self.r
        for ins in prog:
            op = ins[0]
            if op == _PRIM:
                dt, key = ins[1], ins[2]
                self.align(sel, dt.itemsize)
                if key is not None:
                    self.store(key, rows, self.gather(self.pos(sel, dt.itemsize), dt), in_objects)
                r[sel] += dt.itemsize
            elif op == _ARR:
                dt, n, picks = ins[1], ins[2], ins[3]
                self.align(sel, dt.itemsize)
                if picks:
                    p = self.pos(sel, n * dt.itemsize)
                    for i, key in picks.items():
                        self.store(key, rows, self.gather(p + i * dt.itemsize, dt), in_objects)
                r[sel] += n * dt.itemsize
            elif op == _STR:
                key = ins[1]
                self.align(sel, 4)
                n = self.gather(self.pos(sel, 4), _U4).astype(np.int64)
                if self.cdr and (n < 1).any():
                    raise CorruptMessage(int(sel[np.flatnonzero(n < 1)[0]]), "bad string length")
                r[sel] += 4
                p = self.pos(sel, 0)
                over = p + n > self.end[sel]
                if over.any():
                    raise CorruptMessage(int(sel[np.flatnonzero(over)[0]]), "string past the end")
                if key is not None:
                    self.store_str(key, rows, p, n - 1 if self.cdr else n, in_objects)
                r[sel] += n
            elif op == _SEQP:
                dt = ins[1]
                self.align(sel, 4)
                n = self.gather(self.pos(sel, 4), _U4).astype(np.int64)
                r[sel] += 4
                nz = sel[n > 0]
                self.align(nz, dt.itemsize)
                r[sel] += n * dt.itemsize
                self.pos(sel, 0)
            else:  # _SEQ or _OBJ: sequences of messages, walked one element index at a time
                sub, min_size = ins[1], max(ins[2], 1)
                self.align(sel, 4)
                n = self.gather(self.pos(sel, 4), _U4).astype(np.int64)
                r[sel] += 4
                room = self.end[sel] - self.base[sel] - r[sel]
                bad = n * min_size > room
                if bad.any():
                    raise CorruptMessage(int(sel[np.flatnonzero(bad)[0]]), "sequence too long")
                if op == _OBJ:
                    self.counts[sel] = n
                    first = np.zeros(len(sel), dtype=np.int64)
                    np.cumsum(n[:-1], out=first[1:])
                    self.obj_total = int(n.sum())
                    obj = True
                else:
                    first = np.zeros(len(sel), dtype=np.int64)
                    obj = in_objects
                act_sel, act_first, act_n = sel, first, n
                j = 0
                while True:
                    keep = act_n > j
                    if not keep.all():
                        act_sel, act_first, act_n = act_sel[keep], act_first[keep], act_n[keep]
                    if not len(act_sel):
                        break
                    self.execute(sub, act_sel, act_first + j, in_objects=obj)
                    j += 1


def _strings(buf: np.ndarray, starts: np.ndarray, lens: np.ndarray) -> pa.Array:
    """A pyarrow string array of ``buf[starts[i]:starts[i] + lens[i]]`` (UTF-8 checked)."""
    offsets = np.zeros(len(lens) + 1, dtype=np.int64)
    np.cumsum(lens, out=offsets[1:])
    total = int(offsets[-1])
    idx = np.repeat(starts - offsets[:-1], lens) + np.arange(total, dtype=np.int64)
    data = buf[idx]
    arr = pa.LargeStringArray.from_buffers(
        len(lens), pa.py_buffer(offsets), pa.py_buffer(data.tobytes())
    )
    arr.validate(full=True)
    return arr


def dictionary(values: pa.Array) -> tuple[np.ndarray, list[str]]:
    """``(indices, distinct values)`` of a string array."""
    enc = pc.dictionary_encode(values)
    return (
        enc.indices.to_numpy(zero_copy_only=False).astype(np.int64),
        enc.dictionary.to_pylist(),
    )
