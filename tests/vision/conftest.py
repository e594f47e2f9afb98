"""Vision tests: the ``train`` marker (tests that need the optional ultralytics extra) and the
``cell_model`` fixture: a tiny YOLOv8-shaped ONNX graph whose detections are known by hand.

The graph sees each 32 x 32 input cell on its own: it averages each cell, scores class 0 by
``relu(red - green)`` and class 1 by ``relu(green - red)`` (values 0..1, so grey — the letterbox
border included — scores 0) and puts a ``box`` x ``box`` box (input px) on the cell's centre.
Building it needs the ``onnx`` package (tests using it skip without); onnxruntime runs it.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

CELL = 32  # px, the cell graph's stride


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers", "train: needs the optional 'train' extra (ultralytics, torch)"
    )


@pytest.fixture(scope="session")
def cell_model() -> Callable[..., Path]:
    """``cell_model(path, *, box, shape)`` writes the cell-detector graph with input ``shape``
    (ints or dim names) and returns ``path``."""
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
