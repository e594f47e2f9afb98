"""Vectorised serialisation of roadwatch's two object layouts (ROS1 and little-endian CDR).

The bag writer needs one serialised message per frame; building rosbags message objects for
every detection costs seconds per 15-minute recording. Here all messages of a chunk of frames
are laid out at once: per-object sizes follow from the string lengths and the alignment at the
object's start (every object after the first of a message starts 8-aligned, because both
layouts end with float64 fields), positions are cumulative sums, and every field is scattered
into one byte buffer with numpy. The output is byte-identical to rosbags' serialisers (tested).

Layouts (see ``roadwatch/msg``): ``roadwatch`` = ``TrackedObjectArray`` (``id``,
``classification`` strings, then 11 float64), ``fused`` = ``FusedObjectList`` (``uint32``,
``uint8``, 9 float64).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

#: CDR encapsulation header, little endian.
CDR_LE_HEADER = b"\x00\x01\x00\x00"
_F64 = 8
_U32 = 4
#: float64 fields per object: roadwatch (position 3, velocity 3, yaw, size 3, score), fused (9).
ROADWATCH_FLOATS = 11
FUSED_FLOATS = 9


@dataclass(frozen=True)
class ObjectColumns:
    """Per-object values of a chunk, grouped by message: ``counts[m]`` objects in message m.

    ``floats``: (n, ROADWATCH_FLOATS or FUSED_FLOATS) float64 in layout order. ``ids`` /
    ``classes``: for ``roadwatch``, indices into ``id_pool`` / ``class_pool`` (UTF-8 strings);
    for ``fused``, the uint32 id and uint8 class id values.
    """

    counts: np.ndarray
    floats: np.ndarray
    ids: np.ndarray
    classes: np.ndarray


def _align(x: np.ndarray | int, a: int) -> np.ndarray | int:
    return (x + (a - 1)) & -a


def _put(buf: np.ndarray, pos: np.ndarray, values: np.ndarray) -> None:
    """Write the rows of ``values`` (n, k) uint8 at byte positions ``pos`` (n,)."""
    if len(pos):
        buf[pos[:, None] + np.arange(values.shape[1])] = values


def _put_strings(
    buf: np.ndarray, pos: np.ndarray, which: np.ndarray, pool: Sequence[bytes]
) -> np.ndarray:
    """Write ``pool[which[i]]`` at ``pos[i]``; returns the byte lengths."""
    lens_pool = np.fromiter((len(p) for p in pool), dtype=np.int64, count=len(pool))
    starts_pool = np.zeros(len(pool), dtype=np.int64)
    np.cumsum(lens_pool[:-1], out=starts_pool[1:])
    data = np.frombuffer(b"".join(pool), dtype=np.uint8)
    lens = lens_pool[which]
    total = int(lens.sum())
    if total:
        first = np.zeros(len(lens), dtype=np.int64)
        np.cumsum(lens[:-1], out=first[1:])
        step = np.arange(total, dtype=np.int64)
        buf[np.repeat(pos - first, lens) + step] = data[
            np.repeat(starts_pool[which] - first, lens) + step
        ]
    return lens


def encode(
    layout: str,
    *,
    cdr: bool,
    seq: np.ndarray,
    sec: np.ndarray,
    nanosec: np.ndarray,
    frame_id: str,
    objects: ObjectColumns,
    id_pool: Sequence[bytes] = (),
    class_pool: Sequence[bytes] = (),
) -> list[bytes]:
    """Serialised messages, one per entry of ``sec`` (ROS1 when ``cdr`` is false)."""
    m = len(sec)
    counts = np.asarray(objects.counts, dtype=np.int64)
    fid = frame_id.encode()
    # header: ROS1 seq, sec, nsec, string; CDR sec, nanosec, string with NUL
    head = (4 * _U32 + len(fid)) if not cdr else (3 * _U32 + len(fid) + 1)
    count_at = head if not cdr else int(_align(head, _U32))
    first_obj = count_at + _U32
    n = len(objects.floats)
    msg_of = np.repeat(np.arange(m), counts)
    first_in_msg = np.zeros(m, dtype=np.int64)
    np.cumsum(counts[:-1], out=first_in_msg[1:])
    is_first = np.zeros(n, dtype=bool)
    is_first[first_in_msg[counts > 0]] = True
    residue = np.where(is_first, first_obj % _F64, 0) if cdr else np.zeros(n, dtype=np.int64)
    nul = 1 if cdr else 0

    if layout == "roadwatch":
        id_lens = np.fromiter((len(p) for p in id_pool), np.int64, len(id_pool))[objects.ids]
        cls_lens = np.fromiter((len(p) for p in class_pool), np.int64, len(class_pool))[
            objects.classes
        ]
        # offsets inside an object starting at ``residue`` (mod 8)
        a = residue + _U32 + id_lens + nul
        b = _align(a, _U32) if cdr else a
        c = b + _U32 + cls_lens + nul
        d = _align(c, _F64) if cdr else c
        size = d + ROADWATCH_FLOATS * _F64 - residue
    elif layout == "fused":
        d0 = residue + _U32 + 1
        d = _align(d0, _F64) if cdr else d0
        size = d + FUSED_FLOATS * _F64 - residue
    else:
        raise ValueError(f"unknown layout {layout!r}")

    obj_rel = np.zeros(n, dtype=np.int64)  # object start relative to its message's data
    if n:
        csum = np.cumsum(size)
        obj_rel = (
            first_obj
            + csum
            - size
            - np.repeat(
                csum[first_in_msg[counts > 0]] - size[first_in_msg[counts > 0]], counts[counts > 0]
            )
        )
    payload = first_obj + np.bincount(msg_of, weights=size, minlength=m).astype(np.int64)
    enc = len(CDR_LE_HEADER) if cdr else 0
    total_len = payload + enc
    msg_start = np.zeros(m + 1, dtype=np.int64)
    np.cumsum(total_len, out=msg_start[1:])
    buf = np.zeros(int(msg_start[-1]), dtype=np.uint8)
    base = msg_start[:-1] + enc
    if cdr:
        _put(buf, msg_start[:-1], np.tile(np.frombuffer(CDR_LE_HEADER, np.uint8), (m, 1)))
        hdr = np.stack(
            [sec.astype("<i4").view("<u4"), nanosec.astype("<u4"), np.full(m, len(fid) + 1, "<u4")],
            axis=1,
        )
    else:
        hdr = np.stack(
            [
                seq.astype("<u4"),
                sec.astype("<u4"),
                nanosec.astype("<u4"),
                np.full(m, len(fid), "<u4"),
            ],
            axis=1,
        )
    _put(buf, base, np.ascontiguousarray(hdr).view(np.uint8).reshape(m, -1))
    if fid:
        _put(buf, base + hdr.shape[1] * _U32, np.tile(np.frombuffer(fid, np.uint8), (m, 1)))
    _put(buf, base + count_at, counts.astype("<u4").view(np.uint8).reshape(m, 4))

    at = base[msg_of] + obj_rel  # absolute object starts
    floats = np.ascontiguousarray(objects.floats, dtype="<f8").view(np.uint8).reshape(n, -1)
    if layout == "roadwatch":
        _put(buf, at, (id_lens + nul).astype("<u4").view(np.uint8).reshape(n, 4))
        _put_strings(buf, at + _U32, objects.ids, id_pool)
        cls_at = at + (b - residue)
        _put(buf, cls_at, (cls_lens + nul).astype("<u4").view(np.uint8).reshape(n, 4))
        _put_strings(buf, cls_at + _U32, objects.classes, class_pool)
    else:
        _put(buf, at, objects.ids.astype("<u4").view(np.uint8).reshape(n, 4))
        _put(buf, at + _U32, objects.classes.astype(np.uint8).reshape(n, 1))
    _put(buf, at + (d - residue), floats)
    raw = buf.tobytes()
    return [raw[msg_start[i] : msg_start[i + 1]] for i in range(m)]
