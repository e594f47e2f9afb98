"""Shared fixtures: paths to the real data in ../shared/data (tests skip only when it is absent),
the CLI runner, custom bags, and ``cell_model`` (an ONNX detector known by hand)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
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


#: px, the stride of the ``cell_model`` graph.
CELL = 32


@pytest.fixture(scope="session")
def cell_model() -> Callable[..., Path]:
    """``cell_model(path, *, box, shape)`` writes a tiny YOLOv8-shaped ONNX graph whose
    detections are known by hand, with input ``shape`` (ints or dim names), and returns
    ``path``. It sees each 32 x 32 input cell on its own: it averages each cell, scores class 0
    by ``relu(red - green)`` and class 1 by ``relu(green - red)`` (values 0..1, so grey — the
    letterbox border included — scores 0) and puts a ``box`` x ``box`` box (input px) on the
    cell's centre. Building it needs the ``onnx`` package (tests using it skip without)."""
    onnx = pytest.importorskip("onnx")
    from onnx import TensorProto, helper

    def _cell_model(path: Path, *, box: float, shape: list) -> Path:
        """Write the cell-detector graph with input ``shape`` (ints or dim names); returns ``path``."""

        def const(name: str, value, dtype=TensorProto.FLOAT) -> onnx.TensorProto:
            arr = np.asarray(value)
            return helper.make_tensor(name, dtype, arr.shape, arr.ravel().tolist())

        nodes = [
            helper.make_node(
                "AveragePool", ["images"], ["pool"], kernel_shape=[CELL, CELL], strides=[CELL, CELL]
            ),
            helper.make_node("Split", ["pool", "split"], ["r", "g", "b"], axis=1),
            helper.make_node("Sub", ["r", "g"], ["rg"]),
            helper.make_node("Relu", ["rg"], ["s0"]),
            helper.make_node("Neg", ["rg"], ["gr"]),
            helper.make_node("Relu", ["gr"], ["s1"]),
            helper.make_node("Mul", ["r", "zero"], ["r0"]),
            helper.make_node("Add", ["r0", "one"], ["ones"]),  # (n, 1, h, w) of 1
            helper.make_node("CumSum", ["ones", "axis_w"], ["col"]),  # 1, 2, ... along width
            helper.make_node("CumSum", ["ones", "axis_h"], ["row"]),
            helper.make_node("Mul", ["col", "cell"], ["col_px"]),
            helper.make_node("Sub", ["col_px", "half"], ["cx"]),  # cell centre, input px
            helper.make_node("Mul", ["row", "cell"], ["row_px"]),
            helper.make_node("Sub", ["row_px", "half"], ["cy"]),
            helper.make_node("Mul", ["ones", "box"], ["wh"]),
            helper.make_node("Concat", ["cx", "cy", "wh", "wh", "s0", "s1"], ["grid"], axis=1),
            helper.make_node("Reshape", ["grid", "out_shape"], ["output0"]),
        ]
        inits = [
            const("split", [1, 1, 1], TensorProto.INT64),
            const("zero", 0.0),
            const("one", 1.0),
            const("cell", float(CELL)),
            const("half", CELL / 2),
            const("box", float(box)),
            const("axis_w", 3, TensorProto.INT64),
            const("axis_h", 2, TensorProto.INT64),
            const("out_shape", [0, 6, -1], TensorProto.INT64),
        ]
        graph = helper.make_graph(
            nodes,
            "cells",
            [helper.make_tensor_value_info("images", TensorProto.FLOAT, shape)],
            [helper.make_tensor_value_info("output0", TensorProto.FLOAT, [shape[0], 6, "anchors"])],
            initializer=inits,
        )
        model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
        model.ir_version = 8
        for key, value in (
            ("stride", "32"),
            ("imgsz", "[640, 640]"),
            ("names", "{0: 'a', 1: 'b'}"),
        ):
            model.metadata_props.add(key=key, value=value)
        onnx.checker.check_model(model)
        onnx.save(model, str(path))
        return path

    return _cell_model
