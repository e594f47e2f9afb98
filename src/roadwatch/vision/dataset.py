"""Image detection datasets: labelled images, the split by sequence, and its composition table.

A :class:`LabelledImage` is one frame with its accident boxes (pixels). The split keeps every
sequence (one recording, one camera run) whole, so neighbouring frames never land in both train and
test, and stratifies by accident / non-accident frames: each split gets close to its share of the
frames *and* of the accident frames. Readers and writers of the file formats (CVAT, YOLO,
OpenLABEL) live in :mod:`roadwatch.io.yolo`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from roadwatch.errors import InputError

#: Split names in order, and the paper's fractions (80 / 10 / 10).
SPLITS: tuple[str, ...] = ("train", "val", "test")
DEFAULT_FRACTIONS: tuple[float, float, float] = (0.8, 0.1, 0.1)
#: Class names of an accident dataset (YOLO class index = position).
ACCIDENT_NAMES: tuple[str, ...] = ("accident",)


@dataclass(frozen=True, eq=False)
class LabelledImage:
    """One image and its boxes: ``boxes`` ``(k, 4)`` x1, y1, x2, y2 in pixels, ``classes`` ``(k,)``
    class index into the dataset's names; ``width`` x ``height`` pixels; ``sequence`` the
    recording / run it belongs to; ``name`` a unique stem for the written files; ``path`` the
    image file (``None`` when ``data`` holds the encoded bytes)."""

    name: str
    sequence: str
    width: int
    height: int
    boxes: np.ndarray
    classes: np.ndarray
    path: Path | None = None
    data: bytes | None = None

    @property
    def has_accident(self) -> bool:
        return bool(len(self.classes) > 0)

    def yolo_lines(self) -> list[str]:
        """``class cx cy w h`` lines, normalised to 0..1."""
        lines = []
        for c, (x1, y1, x2, y2) in zip(self.classes, self.boxes, strict=True):
            cx, cy = (x1 + x2) / 2 / self.width, (y1 + y2) / 2 / self.height
            w, h = (x2 - x1) / self.width, (y2 - y1) / self.height
            lines.append(f"{int(c)} {cx:.6f} {cy:.6f} {w:.6f} {h:.6f}")
        return lines


def split_by_sequence(
    sequences: Sequence[str] | np.ndarray,
    has_accident: Sequence[bool] | np.ndarray,
    *,
    fractions: Sequence[float] = DEFAULT_FRACTIONS,
    seed: int = 0,
) -> np.ndarray:
    """Assign every frame to a split (index into :data:`SPLITS`), whole sequences at a time.

    Greedy: sequences in random order, largest first, each goes to the split where it lowers the
    squared relative shortfall of frames and of accident frames the most. Returns ``(n,)`` int8.
    """
    seqs = np.asarray(sequences).astype(str)
    acc = np.asarray(has_accident, dtype=bool)
    if seqs.shape != acc.shape:
        raise InputError(f"{seqs.size} sequences but {acc.size} labels", field="has_accident")
    frac = np.asarray(fractions, dtype=np.float64)
    if frac.shape != (len(SPLITS),) or (frac < 0).any() or not np.isclose(frac.sum(), 1.0):
        raise InputError(
            f"fractions must be three shares summing to 1, got {list(fractions)}", field="fractions"
        )
    if seqs.size == 0:
        return np.zeros(0, dtype=np.int8)
    names, inverse = np.unique(seqs, return_inverse=True)
    n_frames = np.bincount(inverse, minlength=names.size).astype(np.float64)
    n_acc = np.bincount(inverse, weights=acc, minlength=names.size)
    rng = np.random.default_rng(seed)
    perm = rng.permutation(names.size)
    order = perm[np.argsort(-n_frames[perm], kind="stable")]
    target = np.stack([frac * n_frames.sum(), frac * n_acc.sum()], axis=1)  # (3, 2)
    scale = np.where(target > 0, target, 1.0)
    have = np.zeros((len(SPLITS), 2))
    assign = np.empty(names.size, dtype=np.int8)
    for g in order:
        add = np.array([n_frames[g], n_acc[g]])
        # cost of each choice: sum over splits of the squared relative shortfall / overshoot
        base = ((have - target) / scale) ** 2
        cost = base.sum() - base.sum(axis=1) + ((((have + add) - target) / scale) ** 2).sum(axis=1)
        cost = np.where(frac > 0, cost, np.inf)
        k = int(np.argmin(cost))
        assign[g] = k
        have[k] += add
    return assign[inverse]


@dataclass(frozen=True)
class CompositionRow:
    """One row of the composition table: frame counts, the share with an accident (0..1), the
    accident boxes and the sequences (clips) in the split."""

    split: str
    accident: int
    no_accident: int
    boxes: int = 0
    sequences: int = 0

    @property
    def total(self) -> int:
        return self.accident + self.no_accident

    @property
    def accident_share(self) -> float:
        return self.accident / self.total if self.total else 0.0


def composition(
    splits: np.ndarray,
    has_accident: np.ndarray,
    boxes: np.ndarray | None = None,
    sequences: Sequence[str] | np.ndarray | None = None,
) -> list[CompositionRow]:
    """The paper's table: accident / non-accident frames per split, then a ``total`` row; with
    ``boxes`` (boxes per frame) and ``sequences`` (sequence per frame) also their counts."""
    splits = np.asarray(splits)
    acc = np.asarray(has_accident, dtype=bool)
    n_box = np.zeros(len(acc), dtype=np.int64) if boxes is None else np.asarray(boxes)
    seqs = np.asarray(sequences).astype(str) if sequences is not None else None

    def row(name: str, m: np.ndarray) -> CompositionRow:
        n_seq = len(np.unique(seqs[m])) if seqs is not None else 0
        return CompositionRow(
            name, int((m & acc).sum()), int((m & ~acc).sum()), int(n_box[m].sum()), n_seq
        )

    rows = [row(name, splits == k) for k, name in enumerate(SPLITS)]
    rows.append(row("total", np.ones(len(acc), dtype=bool)))
    return rows
