"""Frames as the service receives them: parse and validate one JSON object or JSON Lines.

A frame is ``{"timestamp": s, "objects": [{"track_id", "x", "y", optional "class", "yaw",
"length", "width", "height", "vx", "vy", "score"}]}`` (contract section 5, columns of section 1).
Validation names the frame (1-based line of the body) and the field of every error; a body is
accepted or refused whole. Parsed frames keep the columns :meth:`StreamDetector.push` takes,
filled the way :class:`~roadwatch.recording.Recording` fills a table (class sizes where a size
is missing), so the service's events equal ``roadwatch detect --stream`` on the same frames.
"""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import orjson

from roadwatch.classes import CLASS_CODE, CLASS_NAMES, DEFAULT_SIZE_TABLE, normalize_class
from roadwatch.errors import InputError

#: Optional numeric object fields (contract section 1) and their lower bounds (None: any).
NUMERIC_FIELDS: dict[str, float | None] = {
    "yaw": None,
    "length": 0.0,
    "width": 0.0,
    "height": 0.0,
    "vx": None,
    "vy": None,
    "score": 0.0,
    "z": None,
}
_NUMBER_TYPES = {int, float}
_FRAME_KEYS = {"timestamp", "objects"}
_OBJECT_KEYS = {"track_id", "x", "y", "class", *NUMERIC_FIELDS}
_CLASS_SET = set(CLASS_CODE)
_NUMERIC_ORDER = ["x", "y", *NUMERIC_FIELDS]
_LOWS = np.array(
    [-math.inf, -math.inf, *(-math.inf if v is None else v for v in NUMERIC_FIELDS.values())]
)
_SIZE_DIM = {"length": 0, "width": 1}  # columns of DEFAULT_SIZE_TABLE
_NAN_COLUMNS = ("yaw", "vx", "vy", "score")  # detector columns NaN where not given
NDJSON_TYPES = ("application/x-ndjson", "application/jsonl", "application/json-lines")
#: Default longest ``track_id`` (characters) a frame may carry (``ServiceSettings.max_id_chars``).
MAX_TRACK_ID_CHARS = 128
_TOO_DEEP = "JSON nested too deeply (over orjson's 1024 levels; a frame has 4)"


@dataclass(frozen=True)
class Frame:
    """One validated frame: ``timestamp`` (s, data clock), ``body`` (the JSON object as kept
    in the frame log) and ``cols``, the detector's columns, built once at validation."""

    timestamp: float
    body: dict[str, Any]
    cols: dict[str, Any] = field(compare=False, repr=False)

    @property
    def n(self) -> int:
        return len(self.body["objects"])

    def columns(self) -> dict[str, Any]:
        """Keyword arguments of :meth:`StreamDetector.push` (besides ``frame_time``); a fresh
        dict (the caller may pop from it), the arrays shared."""
        return dict(self.cols)


def _columns(t: float, objs: list[dict[str, Any]]) -> dict[str, Any]:
    """The detector's columns of validated, normalised objects (the slow path's)."""
    n = len(objs)
    codes = np.array([CLASS_CODE[o.get("class", "CAR")] for o in objs], dtype=np.int8)
    cols: dict[str, Any] = {
        "track_id": [o["track_id"] for o in objs],
        "x": np.array([o["x"] for o in objs], dtype=np.float64),
        "y": np.array([o["y"] for o in objs], dtype=np.float64),
        "cls": codes,
        "timestamp": np.full(n, t),
    }
    for key, dim in _SIZE_DIM.items():
        cols[key] = np.array(
            [o.get(key, DEFAULT_SIZE_TABLE[c, dim]) for o, c in zip(objs, codes, strict=True)],
            dtype=np.float64,
        )
    for key in _NAN_COLUMNS:
        if any(key in o for o in objs):
            cols[key] = np.array([o.get(key, math.nan) for o in objs], dtype=np.float64)
    return cols


def _fast_frame(doc: Any, max_id: int = MAX_TRACK_ID_CHARS) -> Frame | None:
    """The frame of ``doc`` validated column-wise over all its objects, when it is already in
    normal form (string track ids, contract class spellings, numbers, only known keys, no
    nulls); None otherwise — :func:`parse_frame` then checks it object by object, normalises
    it, or names what is wrong. Never accepts what that check refuses."""
    if type(doc) is not dict or not doc.keys() <= _FRAME_KEYS:
        return None
    t: Any = doc.get("timestamp")  # a JSON value: its type is checked next
    objs = doc.get("objects")
    if type(t) not in _NUMBER_TYPES or type(objs) is not list or not math.isfinite(t):
        return None
    if objs and set(map(type, objs)) != {dict}:
        return None
    keys: set[str] = set().union(*objs)
    if not keys <= _OBJECT_KEYS:
        return None
    n = len(objs)
    ids = [o.get("track_id") for o in objs]
    if n and (set(map(type, ids)) != {str} or "" in ids or len(set(ids)) != n):
        return None
    if n and max(map(len, ids)) > max_id:
        return None
    names = [o.get("class", "CAR") for o in objs] if "class" in keys else []
    if not set(names) <= _CLASS_SET:
        return None
    codes = (
        np.array([CLASS_CODE[c] for c in names], dtype=np.int8)
        if names
        else np.full(n, CLASS_CODE["CAR"], dtype=np.int8)
    )
    num = ["x", "y", *(k for k in NUMERIC_FIELDS if k in keys)]
    nan = math.nan
    table = [[o.get(k, nan) for k in num] for o in objs]
    if not set(map(type, itertools.chain.from_iterable(table))) <= _NUMBER_TYPES:
        return None
    try:
        arr = np.array(table, dtype=np.float64).reshape(n, len(num))
    except OverflowError:
        return None
    # numbers given: every key but the track id and the class
    given = sum(map(len, objs)) - n - (sum("class" in o for o in objs) if names else 0)
    missing = np.isnan(arr)
    if int(missing.sum()) != n * len(num) - given or np.isinf(arr).any():
        return None  # an explicit NaN / Infinity (the standard parser's), or x / y missing
    if missing[:, :2].any() or (arr < _LOWS[[_NUMERIC_ORDER.index(k) for k in num]]).any():
        return None
    cols: dict[str, Any] = {"track_id": ids, "x": arr[:, 0].copy(), "y": arr[:, 1].copy()}
    cols["cls"] = codes
    cols["timestamp"] = np.full(n, float(t))
    for key, dim in _SIZE_DIM.items():
        col = arr[:, num.index(key)] if key in keys else np.full(n, nan)
        cols[key] = np.where(np.isnan(col), DEFAULT_SIZE_TABLE[codes, dim], col)
    for key in _NAN_COLUMNS:
        if key in keys:
            cols[key] = arr[:, num.index(key)].copy()
    if "score" in keys and (cols["score"] > 1.0).any():
        return None
    return Frame(float(t), doc, cols)


def _show(value: Any, chars: int = 40) -> str:
    """``repr(value)`` cut to ``chars`` characters: an error line never echoes a huge input."""
    text = repr(value)
    return text if len(text) <= chars else text[: chars - 1] + "…"


def _loads(line: bytes, row: int) -> Any:
    try:
        return orjson.loads(line)
    except orjson.JSONDecodeError as err:
        if "recursion" in str(err).lower():
            raise InputError(_TOO_DEEP, field="body", row=row) from None
    try:  # the standard parser reads NaN / Infinity: the error can then name the field
        return json.loads(line)
    except RecursionError:
        raise InputError(_TOO_DEEP, field="body", row=row) from None
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise InputError(f"not valid JSON ({err})", field="body", row=row) from None


def _number(obj: dict, key: str, where: str, row: int, low: float | None = None) -> float:
    v = obj[key]
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise InputError(f"expected a number, got {_show(v)}", field=f"{where}{key}", row=row)
    v = float(v)
    if not math.isfinite(v):
        raise InputError(
            f"expected a finite number, got {_show(v)}", field=f"{where}{key}", row=row
        )
    if low is not None and v < low:
        raise InputError(f"must be >= {low:g}, got {_show(v)}", field=f"{where}{key}", row=row)
    return v


def parse_frame(doc: Any, row: int = 1, *, max_id_chars: int = MAX_TRACK_ID_CHARS) -> Frame:
    """Validate one parsed frame object; ``row`` is its 1-based line in the body; track ids
    are at most ``max_id_chars`` characters."""
    fast = _fast_frame(doc, max_id_chars)
    if fast is not None:
        return fast
    if not isinstance(doc, dict):
        raise InputError(f"a frame is a JSON object, got {type(doc).__name__}", row=row)
    if "timestamp" not in doc:
        raise InputError("missing required key", field="timestamp", row=row)
    t = _number(doc, "timestamp", "", row)
    objs = doc.get("objects", None)
    if not isinstance(objs, list):
        raise InputError(f"expected a list, got {_show(objs)}", field="objects", row=row)
    out: list[dict[str, Any]] = []
    seen: set[str] = set()
    for i, obj in enumerate(objs):
        where = f"objects[{i}]."
        if not isinstance(obj, dict):
            raise InputError(f"expected an object, got {_show(obj)}", field=where[:-1], row=row)
        tid = obj.get("track_id")
        if isinstance(tid, bool) or not isinstance(tid, str | int) or str(tid) == "":
            raise InputError(
                f"expected a non-empty string, got {_show(tid)}", field=f"{where}track_id", row=row
            )
        tid = str(tid)
        if len(tid) > max_id_chars:
            raise InputError(
                f"track id of {len(tid)} characters (at most {max_id_chars})",
                field=f"{where}track_id",
                row=row,
            )
        if tid in seen:
            raise InputError(
                f"track id {_show(tid)} twice in one frame", field=f"{where}track_id", row=row
            )
        seen.add(tid)
        clean: dict[str, Any] = {"track_id": tid}
        for key in ("x", "y"):
            if key not in obj:
                raise InputError("missing required key", field=f"{where}{key}", row=row)
            clean[key] = _number(obj, key, where, row)
        cls = obj.get("class")
        if cls is not None:
            if not isinstance(cls, str):
                raise InputError(
                    f"expected a string, got {_show(cls)}", field=f"{where}class", row=row
                )
            try:
                clean["class"] = normalize_class(cls)
            except ValueError:
                raise InputError(
                    f"unknown class {_show(cls)} (expected one of {', '.join(CLASS_NAMES)})",
                    field=f"{where}class",
                    row=row,
                ) from None
        for key, low in NUMERIC_FIELDS.items():
            if obj.get(key) is not None:
                clean[key] = _number(obj, key, where, row, low)
        if clean.get("score", 0.0) > 1.0:
            raise InputError(
                f"must be within 0..1, got {clean['score']!r}", field=f"{where}score", row=row
            )
        out.append(clean)
    return Frame(t, {"timestamp": t, "objects": out}, _columns(t, out))


def parse_body(
    body: bytes, content_type: str | None, *, max_id_chars: int = MAX_TRACK_ID_CHARS
) -> list[Frame]:
    """All frames of a request body (at least one): one JSON object, a JSON array of them, or
    JSON Lines (blank lines skipped; also when sent without an NDJSON content type). Raises
    :class:`InputError` for an empty body or array, JSON nested deeper than orjson's limit, and
    the first bad frame or field; :func:`first_disorder` checks the order of timestamps."""
    ctype = (content_type or "").split(";")[0].strip().lower()
    if not body.strip():
        raise InputError("empty body: expected a frame (JSON object) or JSON Lines", field="body")
    if ctype not in NDJSON_TYPES:
        try:
            doc = orjson.loads(body)
        except orjson.JSONDecodeError as err:
            if "recursion" in str(err).lower():
                raise InputError(_TOO_DEEP, field="body") from None
            doc = None  # JSON Lines sent as JSON, or an error the line parser names
        else:
            docs = doc if isinstance(doc, list) else [doc]  # an array of frames is a body too
            if not docs:
                raise InputError("empty array: expected at least one frame", field="body")
            return [parse_frame(d, row, max_id_chars=max_id_chars) for row, d in enumerate(docs, 1)]
    lines = [(k + 1, ln) for k, ln in enumerate(body.split(b"\n")) if ln.strip()]
    return [parse_frame(_loads(ln, row), row, max_id_chars=max_id_chars) for row, ln in lines]


def first_disorder(frames: list[Frame], after: float | None) -> int | None:
    """Index of the first frame whose timestamp is not after its predecessor's (the first
    frame's predecessor is ``after``, the site's last accepted time, or None); None if all are
    in order."""
    last = -math.inf if after is None else after
    for k, fr in enumerate(frames):
        if not fr.timestamp > last:
            return k
        last = fr.timestamp
    return None
