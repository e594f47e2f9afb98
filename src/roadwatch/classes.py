"""Road-user classes of the contract, their spellings, integer ids and default box sizes."""

from __future__ import annotations

import numpy as np

from roadwatch.errors import InputError

#: Contract class names; the position is the class code used in columnar arrays
#: (the same order as the TUMTraf development kit's ids 0-9).
CLASS_NAMES: tuple[str, ...] = (
    "CAR",
    "TRUCK",
    "TRAILER",
    "VAN",
    "MOTORCYCLE",
    "BUS",
    "PEDESTRIAN",
    "BICYCLE",
    "EMERGENCY_VEHICLE",
    "OTHER",
)
CLASS_CODE: dict[str, int] = {name: i for i, name in enumerate(CLASS_NAMES)}

#: Default (length, width, height) in metres where a source gives no size.
DEFAULT_SIZE: dict[str, tuple[float, float, float]] = {
    "CAR": (4.5, 1.8, 1.5),
    "TRUCK": (12.0, 2.5, 3.5),
    "TRAILER": (10.0, 2.5, 3.5),
    "VAN": (5.5, 2.0, 2.3),
    "MOTORCYCLE": (2.2, 0.8, 1.4),
    "BUS": (12.0, 2.55, 3.2),
    "PEDESTRIAN": (0.6, 0.6, 1.75),
    "BICYCLE": (1.8, 0.6, 1.6),
    "EMERGENCY_VEHICLE": (6.0, 2.2, 2.6),
    "OTHER": (4.5, 1.8, 1.5),
}
DEFAULT_SIZE_TABLE = np.array([DEFAULT_SIZE[n] for n in CLASS_NAMES], dtype=np.float64)

#: Classes that are vehicles (road rules about lanes, leaders and gaps apply to them).
VEHICLE_CODES = np.array(
    [CLASS_CODE[n] for n in CLASS_NAMES if n not in ("PEDESTRIAN", "BICYCLE")], dtype=np.int8
)


def normalize_class(name: str) -> str:
    """The contract spelling of a class name: case-insensitive, spaces and dashes as underscores.

    Raises ``ValueError`` for a name that is not a contract class.
    """
    key = "_".join(str(name).strip().upper().replace("-", " ").split())
    if key not in CLASS_CODE:
        raise ValueError(f"unknown class {name!r} (expected one of {', '.join(CLASS_NAMES)})")
    return key


def class_codes(names: np.ndarray | list[str], *, source: str | None = None) -> np.ndarray:
    """Vectorised :func:`normalize_class`: an ``int8`` code per name (only distinct names are parsed).

    Raises :class:`InputError` naming the ``class`` field and the first bad row (1-based).
    """
    arr = np.asarray(names, dtype=object)
    uniq, inverse = np.unique(arr.astype(str), return_inverse=True)
    codes = np.empty(len(uniq), dtype=np.int8)
    for i, u in enumerate(uniq):
        try:
            codes[i] = CLASS_CODE[normalize_class(u)]
        except ValueError as err:
            row = int(np.flatnonzero(inverse == i)[0]) + 1
            raise InputError(str(err), source=source, field="class", row=row) from None
    return codes[inverse.reshape(-1)]
