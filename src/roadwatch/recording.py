"""The in-memory recording: every detection of one recording as columns.

Rows are kept sorted by (track, timestamp), so a track is a contiguous slice; a second order
groups the rows by frame for the live path. Both views are index arrays: no copies of the data.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import pyarrow as pa

from roadwatch.classes import CLASS_NAMES, DEFAULT_SIZE_TABLE, class_codes
from roadwatch.errors import InputError

#: Float columns of the contract, in contract order (NaN marks "not given").
FLOAT_COLUMNS: tuple[str, ...] = (
    "x",
    "y",
    "z",
    "yaw",
    "length",
    "width",
    "height",
    "vx",
    "vy",
    "score",
)
#: All contract columns, in the order they are written.
CONTRACT_COLUMNS: tuple[str, ...] = ("timestamp", "frame", "track_id", "class", *FLOAT_COLUMNS)
REQUIRED_COLUMNS: tuple[str, ...] = ("timestamp", "track_id", "x", "y")


@dataclass(frozen=True, kw_only=True)
class FrameRate:
    """Frame timing measured from the distinct timestamps of a recording.

    ``rate_hz`` is 1 / median interval; ``jitter_s`` the standard deviation of the intervals;
    ``dropped`` the number of frames missing where an interval spans several median intervals.
    """

    rate_hz: float
    median_dt_s: float
    jitter_s: float
    min_dt_s: float
    max_dt_s: float
    dropped: int


@dataclass(frozen=True, eq=False, kw_only=True)
class Recording:
    """All detections of one recording as columns of equal length, sorted by (track, timestamp).

    Units: ``timestamp`` s; ``x, y, z, length, width, height`` m; ``yaw`` rad counter-clockwise
    from +x; ``vx, vy`` m/s in the map frame; ``score`` 0..1. NaN marks a value not given
    (sizes are filled with class defaults on construction). ``track`` and ``cls`` are integer codes
    into ``track_names`` and :data:`roadwatch.classes.CLASS_NAMES`. Build one with
    :meth:`from_columns`, which validates and sorts.
    """

    timestamp: np.ndarray
    frame: np.ndarray
    track: np.ndarray
    track_names: np.ndarray
    cls: np.ndarray
    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    yaw: np.ndarray
    length: np.ndarray
    width: np.ndarray
    height: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    score: np.ndarray
    extras: Mapping[str, np.ndarray] = field(default_factory=dict)
    source: str = "<memory>"

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_columns(
        cls,
        timestamp: np.ndarray,
        track_id: np.ndarray,
        x: np.ndarray,
        y: np.ndarray,
        *,
        classes: np.ndarray | None = None,
        frame: np.ndarray | None = None,
        extras: Mapping[str, np.ndarray] | None = None,
        source: str = "<memory>",
        **floats: np.ndarray | None,
    ) -> Recording:
        """Validate and sort columns into a recording.

        ``floats`` takes the optional float columns by contract name (``z``, ``yaw``, ``length``,
        …); a missing one is all NaN. ``frame`` defaults to the index of each distinct timestamp.
        Errors (:class:`InputError`) name ``source``, the column and the 1-based input row.
        """
        unknown = set(floats) - set(FLOAT_COLUMNS)
        if unknown:
            raise TypeError(f"unknown columns {sorted(unknown)}")
        n = len(timestamp)
        if n == 0:
            raise InputError("no detections (empty recording)", source=source)
        ts = _float_column(timestamp, "timestamp", source, required=True)
        cols = {"x": x, "y": y, **floats}
        values: dict[str, np.ndarray] = {}
        for name in FLOAT_COLUMNS:
            col = cols.get(name)
            if col is None:
                values[name] = np.full(n, np.nan)
            else:
                if len(col) != n:
                    raise InputError(
                        f"has {len(col)} values, expected {n}", source=source, field=name
                    )
                values[name] = _float_column(col, name, source, required=name in REQUIRED_COLUMNS)
        if len(track_id) != n:
            raise InputError(
                f"has {len(track_id)} values, expected {n}", source=source, field="track_id"
            )
        names, track = _factorize(track_id)
        if len(names) and names[0] == "":  # sorted: the empty name comes first
            raise InputError(
                "empty track id",
                source=source,
                field="track_id",
                row=int(np.flatnonzero(track == 0)[0]) + 1,
            )
        codes = np.zeros(n, dtype=np.int8) if classes is None else _class_codes(classes, source)
        if frame is not None:
            fr = np.asarray(frame)
            if fr.dtype.kind not in "iu":
                frf = _float_column(fr, "frame", source, required=True)
                bad = np.flatnonzero(frf != np.round(frf))
                if bad.size:
                    raise InputError(
                        "not an integer", source=source, field="frame", row=int(bad[0]) + 1
                    )
                fr = frf.astype(np.int64)
            fr = fr.astype(np.int64)
        else:
            fr = np.unique(ts, return_inverse=True)[1].reshape(-1).astype(np.int64)

        order = np.lexsort((ts, track))
        ts_s, tr_s = ts[order], track[order]
        dup = np.flatnonzero((tr_s[1:] == tr_s[:-1]) & (ts_s[1:] == ts_s[:-1]))
        if dup.size:
            rows = sorted((int(order[dup[0]]) + 1, int(order[dup[0] + 1]) + 1))
            raise InputError(
                f"duplicate (track_id, timestamp) = ({names[tr_s[dup[0]]]}, {float(ts_s[dup[0]])!r}), "
                f"also in row {rows[0]}",
                source=source,
                field="timestamp",
                row=rows[1],
            )
        codes = codes[order]
        for dim, name in enumerate(("length", "width", "height")):
            col = values[name][order]
            missing = np.isnan(col)
            col[missing] = DEFAULT_SIZE_TABLE[codes[missing], dim]
            bad = np.flatnonzero(col <= 0)
            if bad.size:
                raise InputError(
                    f"size must be positive, got {col[bad[0]]}",
                    source=source,
                    field=name,
                    row=int(order[bad[0]]) + 1,
                )
            values[name] = col
        for name in FLOAT_COLUMNS:
            if name not in ("length", "width", "height"):
                values[name] = values[name][order]
        ext = {k: np.asarray(v)[order] for k, v in (extras or {}).items()}
        return cls(
            timestamp=ts_s,
            frame=fr[order],
            track=tr_s,
            track_names=names.astype(object),
            cls=codes,
            extras=ext,
            source=str(source),
            **values,
        )

    # ------------------------------------------------------------------ sizes
    @property
    def n_rows(self) -> int:
        """Number of detections."""
        return len(self.timestamp)

    @property
    def n_tracks(self) -> int:
        return len(self.track_names)

    @cached_property
    def frame_ids(self) -> np.ndarray:
        """Distinct frame indices, ascending."""
        return np.unique(self.frame)

    @property
    def n_frames(self) -> int:
        return len(self.frame_ids)

    @property
    def duration_s(self) -> float:
        """Time from the first to the last detection, s."""
        return float(self.timestamp.max() - self.timestamp.min())

    # ------------------------------------------------------------------ per-track view
    @cached_property
    def track_offsets(self) -> np.ndarray:
        """``rows[track_offsets[i]:track_offsets[i + 1]]`` are track ``i``'s rows, in time order."""
        return np.searchsorted(self.track, np.arange(self.n_tracks + 1)).astype(np.int64)

    def track_slice(self, i: int) -> slice:
        return slice(int(self.track_offsets[i]), int(self.track_offsets[i + 1]))

    @cached_property
    def track_start(self) -> np.ndarray:
        """Per row: True where the row is the first of its track."""
        first = np.zeros(self.n_rows, dtype=bool)
        first[self.track_offsets[:-1][np.diff(self.track_offsets) > 0]] = True
        return first

    # ------------------------------------------------------------------ per-frame view
    @cached_property
    def frame_order(self) -> np.ndarray:
        """Row indices sorted by (frame, track): the rows of one frame are contiguous."""
        return np.lexsort((self.track, self.frame))

    @cached_property
    def frame_offsets(self) -> np.ndarray:
        """``frame_order[frame_offsets[k]:frame_offsets[k + 1]]`` are the rows of ``frame_ids[k]``."""
        return np.searchsorted(
            self.frame[self.frame_order], np.append(self.frame_ids, np.iinfo(np.int64).max)
        ).astype(np.int64)

    @cached_property
    def frame_times(self) -> np.ndarray:
        """Time of each frame in ``frame_ids`` (the earliest timestamp among its rows), s."""
        ts = self.timestamp[self.frame_order]
        return np.minimum.reduceat(ts, self.frame_offsets[:-1]) if self.n_rows else ts

    def frame_rows(self, k: int) -> np.ndarray:
        """Row indices of the ``k``-th frame (position in ``frame_ids``, not the frame number)."""
        return self.frame_order[self.frame_offsets[k] : self.frame_offsets[k + 1]]

    def iter_frames(self) -> Iterator[tuple[int, float, np.ndarray]]:
        """Yield ``(frame, time_s, rows)`` for each frame in time order."""
        for k, f in enumerate(self.frame_ids):
            yield int(f), float(self.frame_times[k]), self.frame_rows(k)

    def frame_rate(self) -> FrameRate:
        """Measured frame timing (needs at least two distinct frame times)."""
        t = np.unique(self.frame_times)
        if len(t) < 2:
            return FrameRate(
                rate_hz=float("nan"),
                median_dt_s=float("nan"),
                jitter_s=float("nan"),
                min_dt_s=float("nan"),
                max_dt_s=float("nan"),
                dropped=0,
            )
        dt = np.diff(t)
        med = float(np.median(dt))
        dropped = int(np.clip(np.round(dt / med) - 1, 0, None).sum())
        return FrameRate(
            rate_hz=1.0 / med,
            median_dt_s=med,
            jitter_s=float(dt.std()),
            min_dt_s=float(dt.min()),
            max_dt_s=float(dt.max()),
            dropped=dropped,
        )

    # ------------------------------------------------------------------ access
    @property
    def track_id(self) -> np.ndarray:
        """Track id (string) of every row."""
        return self.track_names[self.track]

    @property
    def class_name(self) -> np.ndarray:
        """Class name of every row."""
        return np.asarray(CLASS_NAMES, dtype=object)[self.cls]

    def column(self, name: str) -> np.ndarray:
        """A contract column (``track_id`` and ``class`` as strings) or an extra, by name."""
        if name == "track_id":
            return self.track_id
        if name == "class":
            return self.class_name
        if name in FLOAT_COLUMNS or name in ("timestamp", "frame"):
            return getattr(self, name)
        return self.extras[name]

    def has(self, name: str) -> bool:
        """True where the float column ``name`` holds at least one given (non-NaN) value."""
        return bool(np.isfinite(getattr(self, name)).any())

    def take(self, rows: np.ndarray) -> Recording:
        """A recording of the given rows (kept in (track, time) order when ``rows`` is sorted)."""
        rows = np.sort(np.asarray(rows, dtype=np.int64))
        used, track = np.unique(self.track[rows], return_inverse=True)
        cols = {name: getattr(self, name)[rows] for name in FLOAT_COLUMNS}
        return Recording(
            timestamp=self.timestamp[rows],
            frame=self.frame[rows],
            track=track.reshape(-1).astype(np.int32),
            track_names=self.track_names[used],
            cls=self.cls[rows],
            extras={k: v[rows] for k, v in self.extras.items()},
            source=self.source,
            **cols,
        )

    # ------------------------------------------------------------------ arrow
    def to_arrow(self) -> pa.Table:
        """The contract table: required columns, optional ones that hold any value, then extras."""
        data: dict[str, pa.Array] = {
            "timestamp": pa.array(self.timestamp, pa.float64()),
            "frame": pa.array(self.frame, pa.int64()),
            "track_id": pa.array(self.track_id.astype(str), pa.string()),
            "class": pa.array(self.class_name.astype(str), pa.string()),
        }
        for name in FLOAT_COLUMNS:
            col = getattr(self, name)
            if name in ("x", "y", "length", "width", "height") or np.isfinite(col).any():
                data[name] = pa.array(col, pa.float64(), from_pandas=True)
        for name, col in self.extras.items():
            if name not in data:
                data[name] = pa.array(col)
        return pa.table(data)

    @classmethod
    def from_arrow(cls, table: pa.Table, *, source: str = "<memory>") -> Recording:
        """Build from a table with contract column names; unknown columns become extras."""
        names = set(table.column_names)
        missing = [c for c in REQUIRED_COLUMNS if c not in names]
        if missing:
            raise InputError(
                f"missing required column (has: {', '.join(table.column_names)})",
                source=source,
                field=missing[0],
            )
        if table.num_rows == 0:
            raise InputError("no detections (empty table)", source=source)

        def col(name: str) -> np.ndarray:
            return table.column(name).to_numpy(zero_copy_only=False)

        floats = {c: _arrow_float(table, c, source) for c in FLOAT_COLUMNS if c in names}
        extras = {c: col(c) for c in table.column_names if c not in CONTRACT_COLUMNS}
        classes = None
        if "class" in names:
            cl = table.column("class")
            if cl.null_count:
                cl = pa.compute.fill_null(cl.cast(pa.string()), "CAR")
            classes = cl
        tid = table.column("track_id")
        if tid.null_count:
            row = int(np.flatnonzero(tid.is_null().to_numpy(zero_copy_only=False))[0]) + 1
            raise InputError("missing track id", source=source, field="track_id", row=row)
        return cls.from_columns(
            _arrow_float(table, "timestamp", source),
            tid,
            floats.pop("x"),
            floats.pop("y"),
            classes=classes,
            frame=_arrow_float(table, "frame", source) if "frame" in names else None,
            extras=extras,
            source=source,
            **floats,
        )


def _strings(values: np.ndarray | pa.Array | pa.ChunkedArray) -> pa.Array:
    """Values as one Arrow string array; non-strings by ``str()`` (numpy's ``astype(str)``)."""
    if isinstance(values, pa.ChunkedArray):
        values = values.combine_chunks()
    if isinstance(values, pa.Array):
        return values if pa.types.is_string(values.type) else values.cast(pa.string())
    arr = np.asarray(values)
    if arr.dtype.kind in "OU":
        try:
            out = pa.array(arr, pa.string())
        except (pa.ArrowTypeError, pa.ArrowInvalid):
            out = None
        if out is not None and not out.null_count:
            return out
    return pa.array(arr.astype(str), pa.string())


def _factorize(
    values: np.ndarray | pa.Array | pa.ChunkedArray,
) -> tuple[np.ndarray, np.ndarray]:
    """Distinct strings in sorted order and the int32 code of every value (hashing, O(n))."""
    enc = _strings(values).dictionary_encode()
    names = enc.dictionary.to_numpy(zero_copy_only=False).astype(str)
    order = np.argsort(names, kind="stable")
    rank = np.empty(len(order), dtype=np.int32)
    rank[order] = np.arange(len(order), dtype=np.int32)
    return names[order], rank[enc.indices.to_numpy(zero_copy_only=False)]


def _class_codes(classes: np.ndarray | pa.ChunkedArray, source: str) -> np.ndarray:
    """:func:`~roadwatch.classes.class_codes` of the distinct names only; errors name the row."""
    names, idx = _factorize(classes)
    try:
        return class_codes(names, source=source)[idx]
    except InputError as err:
        row = int(np.flatnonzero(idx == (err.row or 1) - 1)[0]) + 1
        raise InputError(err.reason, source=source, field="class", row=row) from None


def _arrow_float(table: pa.Table, name: str, source: str) -> np.ndarray:
    """A column as float64; nulls become NaN; text that is not a number is an error naming the row."""
    arr = table.column(name)
    if pa.types.is_string(arr.type) or pa.types.is_large_string(arr.type):
        text = arr.to_numpy(zero_copy_only=False)
        out = np.full(len(text), np.nan)
        for i, v in enumerate(text):
            if v is None or v == "":
                continue
            try:
                out[i] = float(v)
            except ValueError:
                raise InputError(
                    f"not a number: {v!r}", source=source, field=name, row=i + 1
                ) from None
        return out
    if not (
        pa.types.is_integer(arr.type)
        or pa.types.is_floating(arr.type)
        or pa.types.is_null(arr.type)
    ):
        raise InputError(f"expected numbers, got {arr.type}", source=source, field=name)
    # integers beyond 2**53 (nanosecond stamps, say) become the nearest float, as numpy would
    return arr.cast(pa.float64(), safe=False).to_numpy(zero_copy_only=False).astype(np.float64)


def _float_column(values: np.ndarray, name: str, source: str, *, required: bool) -> np.ndarray:
    """A float64 copy; a required column must be finite everywhere, an optional one may hold NaN."""
    try:
        arr = np.array(values, dtype=np.float64)
    except (TypeError, ValueError):
        arr = np.empty(len(values))
        for i, v in enumerate(values):
            try:
                arr[i] = float(v)
            except (TypeError, ValueError):
                raise InputError(
                    f"not a number: {v!r}", source=source, field=name, row=i + 1
                ) from None
    bad = np.flatnonzero(~np.isfinite(arr)) if required else np.flatnonzero(np.isinf(arr))
    if bad.size:
        what = "missing value" if np.isnan(arr[bad[0]]) else "infinite value"
        raise InputError(f"{what} ({arr[bad[0]]})", source=source, field=name, row=int(bad[0]) + 1)
    return arr
