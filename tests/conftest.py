"""Shared fixtures: paths to the real data in ../shared/data (tests skip only when it is absent)."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"


@pytest.fixture
def shared_data() -> Path:
    """The folder of real recordings beside the checkout; skips the test when it is absent."""
    if not SHARED.is_dir():
        pytest.skip("../shared/data is absent")
    return SHARED


@pytest.fixture
def cli():
    """Run ``roadwatch ARGS…`` in-process; returns the click result (exit_code, stdout, stderr)."""
    from typer.testing import CliRunner

    from roadwatch.cli.main import app

    runner = CliRunner()

    def run(*args: object):
        return runner.invoke(app, [str(a) for a in args])

    return run


#: An object-list message type roadwatch has never seen: float stamps (s), a string class name.
CUSTOM_MSGS = {
    "sim_msgs/msg/Car": (
        "string id\nstring kind\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 heading\n"
        "float64 vx\nfloat64 vy\nfloat64 length\nfloat64 width\nfloat64 height\nfloat64 conf\n"
    ),
    "sim_msgs/msg/Frame": "float64 t\nsim_msgs/Car[] cars\n",
}
CUSTOM_TYPE = "sim_msgs/msg/Frame"
#: Field mapping for :data:`CUSTOM_MSGS` (the TOML layout of docs/bags.md).
CUSTOM_MAPPING = {
    "objects": "cars",
    "stamp": "t",
    "fields": {
        "track_id": "id",
        "class": "kind",
        "x": "x",
        "y": "y",
        "z": "z",
        "yaw": "heading",
        "vx": "vx",
        "vy": "vy",
        "length": "length",
        "width": "width",
        "height": "height",
        "score": "conf",
    },
}
#: Receive times of the custom bags start here, ns (a Unix clock, far from the message stamps).
CUSTOM_RECEIVE_NS = 1_700_000_000 * 10**9


class CustomBag:
    """Writes ROS2 bags of :data:`CUSTOM_TYPE` with rosbags itself (not roadwatch's writer)."""

    mapping = CUSTOM_MAPPING
    topic = "/sim/frames"

    def mapping_toml(self, path: Path) -> Path:
        """:data:`CUSTOM_MAPPING` as a TOML file."""
        lines = [f'{k} = "{v}"' for k, v in CUSTOM_MAPPING.items() if isinstance(v, str)]
        lines += ["[fields]", *(f'{k} = "{v}"' for k, v in CUSTOM_MAPPING["fields"].items())]
        path.write_text("\n".join(lines) + "\n")
        return path

    def write(self, path: Path, frames: list[tuple[float, list[dict]]]) -> Path:
        """One message per ``(t s, [car fields])``, received at ``CUSTOM_RECEIVE_NS + k`` ms."""
        from rosbags.rosbag2 import Writer
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore

        store = get_typestore(Stores.ROS2_HUMBLE)
        for name, text in CUSTOM_MSGS.items():
            store.register(get_types_from_msg(text, name))
        car, frame = store.types["sim_msgs/msg/Car"], store.types[CUSTOM_TYPE]
        defaults = dict.fromkeys(
            ("z", "heading", "vx", "vy", "length", "width", "height", "conf"), 0.0
        )
        with Writer(path, version=9) as writer:
            conn = writer.add_connection(self.topic, CUSTOM_TYPE, typestore=store)
            for k, (t, cars) in enumerate(frames):
                msg = frame(t=t, cars=[car(**{"kind": "CAR", **defaults, **c}) for c in cars])
                writer.write(
                    conn, CUSTOM_RECEIVE_NS + k * 10**6, store.serialize_cdr(msg, CUSTOM_TYPE)
                )
        return path

    def from_recording(self, rec, path: Path) -> Path:
        """The recording as one message per distinct timestamp, every column it has."""
        import numpy as np

        cols = {
            "x": rec.x,
            "y": rec.y,
            "z": rec.z,
            "heading": rec.yaw,
            "vx": rec.vx,
            "vy": rec.vy,
            "length": rec.length,
            "width": rec.width,
            "height": rec.height,
            "conf": rec.score,
        }
        names, kinds = rec.track_id, rec.class_name
        order = np.argsort(rec.timestamp, kind="stable")
        times, starts = np.unique(rec.timestamp[order], return_index=True)
        frames = []
        for t, rows in zip(times, np.split(order, starts[1:]), strict=True):
            cars = [
                {
                    "id": str(names[r]),
                    "kind": str(kinds[r]),
                    **{k: float(v[r]) for k, v in cols.items()},
                }
                for r in rows
            ]
            frames.append((float(t), cars))
        return self.write(path, frames)


@pytest.fixture
def custom_bag() -> CustomBag:
    """Writer of bags of a message type roadwatch does not know, and their mapping."""
    return CustomBag()
