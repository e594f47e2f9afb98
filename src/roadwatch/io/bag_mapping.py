"""Which message field is which trajectory column: the field mapping for bag topics.

A :class:`BagMapping` tells the bag reader where the objects are in a message and where each
contract column (``track_id``, ``x``, ``y``, ``class``, …) is in one object. roadwatch knows its
own layout (``roadwatch_msgs/msg/TrackedObjectArray``) and the first implementation's fused
perception layout (``fusion_msgs/msg/FusedObjectList``); any other type is read through a mapping
given as a dataclass or a TOML file::

    topic = "/perception/objects"          # optional: which topic
    type = "my_msgs/msg/ObjectList"         # optional: which message type
    objects = "objects"                     # sequence of objects in the message ("" = one object per message)
    stamp = "header.stamp"                  # message time; "receive" = the bag's receive time
    unknown_class = "OTHER"                 # class for ids missing from [classes] (omit: error)

    [fields]                                # contract column = path inside one object
    track_id = "id"
    class = "label"
    x = "pose.position.x"
    y = "pose.position.y"
    vx = "velocity[0]"                      # [i]: element i of a fixed-size array

    [classes]                               # class id (or source name) = contract class
    0 = "CAR"
    1 = "TRUCK"

Paths are dot-separated field names, with ``[i]`` for an element of a fixed-size array.
``stamp`` may name a time struct (``sec``/``nanosec``, ROS1 ``time``), a float field (seconds)
or an integer field (nanoseconds).
"""

from __future__ import annotations

import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from roadwatch.classes import CLASS_NAMES, normalize_class
from roadwatch.errors import InputError
from roadwatch.io.rosmsg import FUSED_OBJECT_LIST, TRACKED_OBJECT_ARRAY
from roadwatch.recording import FLOAT_COLUMNS

#: Contract columns a mapping may fill. ``track_id``, ``x`` and ``y`` are required.
MAPPABLE_COLUMNS: tuple[str, ...] = ("track_id", "class", *FLOAT_COLUMNS)
REQUIRED_MAPPED: tuple[str, ...] = ("track_id", "x", "y")
#: ``stamp`` value that selects the bag's receive time instead of a message field.
RECEIVE_TIME = "receive"

_PATH_TOKEN = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)$")


def parse_path(path: str) -> tuple[str | int, ...]:
    """``"position[0]"`` → ``("position", 0)``; ``"pose.position.x"`` → ``("pose", "position", "x")``.

    Raises ``ValueError`` for a malformed path.
    """
    out: list[str | int] = []
    if not path:
        return ()
    for part in path.split("."):
        m = _PATH_TOKEN.match(part)
        if not m:
            raise ValueError(f"bad field path {path!r} (use names, dots and [index])")
        out.append(m.group(1))
        out.extend(int(i) for i in re.findall(r"\[(\d+)\]", m.group(2)))
    return tuple(out)


@dataclass(frozen=True)
class BagMapping:
    """Where the trajectory columns are in a message type.

    ``objects``: path of the sequence of objects in the message (``""``: each message is one
    object). ``fields``: contract column → path inside one object (units as in the contract:
    m, m/s, rad). ``stamp``: path of the message time, or ``"receive"``. ``classes``: class id
    (int) or source class name (str) → contract class name; without it a string class field is
    read as a contract class name. ``unknown_class``: used for ids not in ``classes`` (``None``:
    an unknown id is an error). ``topic`` / ``msgtype`` narrow down which topic is read.
    """

    fields: Mapping[str, str]
    objects: str = "objects"
    stamp: str = "header.stamp"
    classes: Mapping[int | str, str] = field(default_factory=dict)
    unknown_class: str | None = None
    topic: str | None = None
    msgtype: str | None = None
    name: str = "custom"

    def __post_init__(self) -> None:
        unknown = set(self.fields) - set(MAPPABLE_COLUMNS)
        if unknown:
            raise ValueError(
                f"unknown column(s) {sorted(unknown)} in mapping (expected {', '.join(MAPPABLE_COLUMNS)})"
            )
        missing = [c for c in REQUIRED_MAPPED if c not in self.fields]
        if missing:
            raise ValueError(f"mapping lacks required column(s) {missing}")
        for p in (*self.fields.values(), self.objects):
            parse_path(p)
        if self.stamp != RECEIVE_TIME:
            parse_path(self.stamp)
        for name in (*self.classes.values(), *([self.unknown_class] if self.unknown_class else [])):
            normalize_class(name)

    # ------------------------------------------------------------------ loading
    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str = "<mapping>") -> BagMapping:
        """Build from the TOML layout described in the module docstring."""
        known = {"topic", "type", "objects", "stamp", "unknown_class", "fields", "classes", "name"}
        extra = set(data) - known
        if extra:
            raise InputError(
                f"unknown key(s) {sorted(extra)}", source=source, field=sorted(extra)[0]
            )
        fields = data.get("fields")
        if not isinstance(fields, Mapping):
            raise InputError("missing [fields] table", source=source, field="fields")
        classes: dict[int | str, str] = {}
        for key, value in dict(data.get("classes", {})).items():
            k: int | str = int(key) if re.fullmatch(r"-?\d+", str(key)) else str(key)
            classes[k] = str(value)
        try:
            return cls(
                fields={str(k): str(v) for k, v in fields.items()},
                objects=str(data.get("objects", "objects")),
                stamp=str(data.get("stamp", "header.stamp")),
                classes=classes,
                unknown_class=data.get("unknown_class"),
                topic=data.get("topic"),
                msgtype=data.get("type"),
                name=str(data.get("name", Path(source).stem)),
            )
        except ValueError as err:
            raise InputError(str(err), source=source) from None

    @classmethod
    def from_toml(cls, path: str | Path) -> BagMapping:
        """Read a mapping file (TOML); errors name the file."""
        path = Path(path)
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except OSError as err:
            raise InputError(f"cannot read mapping ({err.strerror})", source=path) from None
        except tomllib.TOMLDecodeError as err:
            raise InputError(f"not valid TOML ({err})", source=path) from None
        return cls.from_dict(data, source=str(path))

    def class_table(self) -> dict[int | str, str]:
        """Class id / source name → contract class name (names normalised)."""
        return {
            (k.upper() if isinstance(k, str) else k): normalize_class(v)
            for k, v in self.classes.items()
        }


#: roadwatch's own layout (``roadwatch_msgs/msg/TrackedObjectArray``).
ROADWATCH_MAPPING = BagMapping(
    name="roadwatch",
    msgtype=TRACKED_OBJECT_ARRAY,
    objects="objects",
    stamp="header.stamp",
    fields={
        "track_id": "id",
        "class": "classification",
        "x": "position.x",
        "y": "position.y",
        "z": "position.z",
        "vx": "velocity.x",
        "vy": "velocity.y",
        "yaw": "yaw",
        "length": "size.x",
        "width": "size.y",
        "height": "size.z",
        "score": "score",
    },
)

#: The first implementation's fused-perception layout (``fusion_msgs/msg/FusedObjectList``):
#: integer ids, integer classes in TUMTraf order, ``speed[3]`` a velocity vector.
FUSED_MAPPING = BagMapping(
    name="fused",
    msgtype=FUSED_OBJECT_LIST,
    objects="object_list",
    stamp="header.stamp",
    fields={
        "track_id": "object_ID",
        "class": "object_class",
        "x": "position[0]",
        "y": "position[1]",
        "z": "position[2]",
        "vx": "speed[0]",
        "vy": "speed[1]",
        "length": "dimensions[0]",
        "width": "dimensions[1]",
        "height": "dimensions[2]",
    },
    classes=dict(enumerate(CLASS_NAMES)),
)

#: Built-in mappings by message type.
BUILTIN_MAPPINGS: dict[str, BagMapping] = {
    m.msgtype: m for m in (ROADWATCH_MAPPING, FUSED_MAPPING) if m.msgtype
}
#: Built-in mappings by layout name (``write_bag(layout=...)``).
LAYOUTS: dict[str, BagMapping] = {m.name: m for m in (ROADWATCH_MAPPING, FUSED_MAPPING)}


def load_mapping(mapping: BagMapping | str | Path | Mapping[str, Any] | None) -> BagMapping | None:
    """A mapping from a :class:`BagMapping`, a layout name (``roadwatch``, ``fused``), a TOML
    path or a dict in the TOML layout; ``None`` stays ``None`` (the reader picks by type)."""
    if mapping is None or isinstance(mapping, BagMapping):
        return mapping
    if isinstance(mapping, Mapping):
        return BagMapping.from_dict(mapping)
    if isinstance(mapping, str) and mapping in LAYOUTS:
        return LAYOUTS[mapping]
    return BagMapping.from_toml(mapping)
