"""ROS message definitions: roadwatch's own ``.msg`` files and the definitions stored in bags.

roadwatch ships its message types as ``.msg`` text in ``roadwatch/msg/`` (file name
``<package>__<Name>.msg`` for the type ``<package>/msg/<Name>``). Bags carry their own
definitions (ROS1: the connection's ``message_definition``; ROS2 / MCAP: the schema text), which
are parsed with rosbags' :func:`~rosbags.typesys.get_types_from_msg` /
:func:`~rosbags.typesys.get_types_from_idl`; roadwatch's types and the standard ROS types fill in
what a bag does not define.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from functools import lru_cache
from importlib import resources
from typing import Any

from rosbags.interfaces import MessageDefinitionFormat
from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

#: roadwatch's own message types (shipped as ``.msg`` text).
TRACKED_OBJECT = "roadwatch_msgs/msg/TrackedObject"
TRACKED_OBJECT_ARRAY = "roadwatch_msgs/msg/TrackedObjectArray"
#: The first implementation's fused-perception layout (names made up by roadwatch).
FUSED_OBJECT = "fusion_msgs/msg/FusedObject"
FUSED_OBJECT_LIST = "fusion_msgs/msg/FusedObjectList"

#: Base type stores for the standard types (std_msgs, geometry_msgs, builtin_interfaces).
BASE_STORE: dict[int, Stores] = {1: Stores.ROS1_NOETIC, 2: Stores.ROS2_HUMBLE}
_IDL_SEPARATOR = "=" * 80 + "\n"

Typesdict = dict[str, Any]


def msg_type_name(file_name: str) -> str:
    """``roadwatch_msgs__TrackedObject.msg`` → ``roadwatch_msgs/msg/TrackedObject``."""
    stem = file_name.removesuffix(".msg")
    package, _, name = stem.partition("__")
    if not name:
        raise ValueError(f"message file {file_name!r} is not named <package>__<Name>.msg")
    return f"{package}/msg/{name}"


@lru_cache(maxsize=1)
def packaged_definitions() -> dict[str, str]:
    """The ``.msg`` text of every type shipped in ``roadwatch/msg``, by full type name."""
    folder = resources.files("roadwatch").joinpath("msg")
    out = {}
    for entry in sorted(folder.iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".msg"):
            out[msg_type_name(entry.name)] = entry.read_text(encoding="utf-8")
    return out


@lru_cache(maxsize=1)
def packaged_types() -> Typesdict:
    """roadwatch's message types as rosbags parse trees (``fielddefs`` entries)."""
    types: Typesdict = {}
    for name, text in packaged_definitions().items():
        types.update(get_types_from_msg(text, name))
    return types


@lru_cache(maxsize=2)
def typestore(ros_version: int) -> Typestore:
    """A rosbags type store for ROS ``ros_version`` (1 or 2) with roadwatch's types registered.

    The store is shared (cached): treat it as read-only.
    """
    store = get_typestore(BASE_STORE[ros_version])
    store.register(packaged_types())
    return store


def types_from_definition(msgtype: str, fmt: MessageDefinitionFormat, text: str) -> Typesdict:
    """Parse one stored definition (ROS1 msgdef, ROS2 ``ros2msg`` or ``ros2idl`` schema text)."""
    if fmt == MessageDefinitionFormat.MSG:
        return dict(get_types_from_msg(text, msgtype))
    if fmt == MessageDefinitionFormat.IDL:
        types: Typesdict = {}
        if text.startswith(f"{_IDL_SEPARATOR}IDL: "):
            for part in text.split(_IDL_SEPARATOR)[1:]:
                _, idl = part.split("\n", 1)
                types.update(get_types_from_idl(idl))
        else:
            types.update(get_types_from_idl(text))
        return types
    return {}


def fielddefs_for(
    connections: Iterable[Any], ros_version: int, extra: Mapping[str, Any] | None = None
) -> Typesdict:
    """Field definitions for decoding ``connections``: the bag's own definitions first, then
    ``extra`` (user types), then roadwatch's and the standard types of ``ros_version``."""
    defs: Typesdict = dict(typestore(ros_version).fielddefs)
    if extra:
        defs.update(extra)
    for conn in connections:
        if conn.msgdef.format != MessageDefinitionFormat.NONE and conn.msgdef.data:
            defs.update(types_from_definition(conn.msgtype, conn.msgdef.format, conn.msgdef.data))
    return defs


def store_from_fielddefs(defs: Typesdict, msgtype: str) -> Typestore:
    """A fresh type store holding ``msgtype`` and every type it refers to (for rosbags serde)."""
    needed: Typesdict = {}
    todo = [msgtype]
    while todo:
        name = todo.pop()
        if name in needed:
            continue
        if name not in defs:
            raise KeyError(name)
        needed[name] = defs[name]
        todo.extend(_referenced(defs[name]))
    store = get_typestore(Stores.EMPTY)
    store.register(needed)
    return store


def _referenced(entry: Any) -> list[str]:
    """Type names a parse tree refers to."""
    from rosbags.interfaces import Nodetype

    out = []
    for _, desc in entry[1]:
        node = desc
        while node[0] in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            node = node[1][0]
        if node[0] == Nodetype.NAME:
            out.append(node[1])
    return out
