"""ASAM OpenLABEL 1.0 as published by the TUM Traffic (TUMTraf / A9) datasets: reader and writer.

Read: one file with one or many frames, or a folder of per-frame files
``<sec>_<nsec>_<sensor>.json``. 3D cuboids become a :class:`~roadwatch.recording.Recording`
(object UUID = track id), 2D boxes a :class:`Boxes2D` table, calibrations
:class:`~roadwatch.vision.camera.Camera` objects. Write: a recording (and events) back to
OpenLABEL, one file per frame or one multi-frame file. Conventions: ``docs/openlabel.md``.

One module per concern: ``schema`` (format constants, time and quaternion conversions),
``records`` (what the reader returns), ``read`` (files, frames, frame times), ``calibration``
(coordinate systems and cameras), ``objects`` (cuboids, attributes, 2D boxes), ``events``
(actions and events, both ways), ``write``.
"""

from roadwatch.io.openlabel.read import read_openlabel
from roadwatch.io.openlabel.records import Boxes2D, CoordinateSystem, OpenLabelData
from roadwatch.io.openlabel.schema import (
    ATTR_PREFIX,
    BBOX_LEN,
    CUBOID_LEN,
    DEFAULT_SENSOR,
    FILE_TIME_RE,
    FRAME_TIME_TOL_S,
    NAME_EXTRA,
    NS_PER_S,
    PLACEHOLDER_CUBOID,
    SCHEMA_VERSION,
    TIMESTAMP_NS,
    TRACK_ID_ATTR,
    VELOCITY_ATTR,
    quaternion_to_yaw,
    yaw_to_quaternion,
)
from roadwatch.io.openlabel.write import write_openlabel

__all__ = [
    "ATTR_PREFIX",
    "BBOX_LEN",
    "CUBOID_LEN",
    "DEFAULT_SENSOR",
    "FILE_TIME_RE",
    "FRAME_TIME_TOL_S",
    "NAME_EXTRA",
    "NS_PER_S",
    "PLACEHOLDER_CUBOID",
    "SCHEMA_VERSION",
    "TIMESTAMP_NS",
    "TRACK_ID_ATTR",
    "VELOCITY_ATTR",
    "Boxes2D",
    "CoordinateSystem",
    "OpenLabelData",
    "quaternion_to_yaw",
    "read_openlabel",
    "write_openlabel",
    "yaw_to_quaternion",
]
