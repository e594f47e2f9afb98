"""Train -> ONNX export -> roadwatch's own inference, offline (needs the optional 'train' extra)."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("ultralytics")

from roadwatch.io.yolo import write_yolo_dataset
from roadwatch.vision.dataset import LabelledImage
from roadwatch.vision.onnx_detector import OnnxDetector
from roadwatch.vision.synth import random_frame
from roadwatch.vision.train import reduced_model_yaml, train

pytestmark = pytest.mark.train


def test_tiny_training_run_end_to_end(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("YOLO_CONFIG_DIR", str(tmp_path / "cfg"))
    items = []
    for k in range(8):
        rendered, _ = random_frame(70_000 + k, accident=k % 2 == 0, scale=0.2)
        buf = io.BytesIO()
        rendered.image.save(buf, format="JPEG")
        w, h = rendered.image.size
        items.append(
            LabelledImage(
                f"f{k}",
                f"s{k}",
                w,
                h,
                rendered.boxes,
                np.zeros(len(rendered.boxes), dtype=np.int64),
                data=buf.getvalue(),
            )
        )
    data = write_yolo_dataset(items, np.array([0, 0, 0, 0, 1, 1, 2, 2]), tmp_path / "ds")
    model = reduced_model_yaml(tmp_path / "yolov8n-test.yaml", nc=1)
    result = train(data, tmp_path / "run", model=model, imgsz=64, epochs=1, batch=4)
    assert result.weights.is_file() and result.onnx.is_file()
    det = OnnxDetector(result.onnx, score_threshold=0.0)
    assert det.imgsz == 64 and det.names == {0: "accident"}
    # the export says whose model it is: not ultralytics' AGPL default string
    meta = det.session.get_modelmeta().custom_metadata_map
    assert meta["license"] == "Apache-2.0" and meta["author"] == "roadwatch developers"
    assert "CC BY 4.0" in meta["data"] and meta["imgsz"] == "[64, 64]"
    # the export has dynamic batch, height and width: rect inputs, all images in one call
    shape = det.session.get_inputs()[0].shape
    assert [isinstance(d, str) for d in shape] == [True, False, True, True]
    assert det.rect and det.fixed_batch is None
    out = det.detect([np.asarray(random_frame(1, scale=0.2)[0].image)] * 2)
    assert len(out) == 2 and out[0].boxes.shape[1] == 4


def test_bare_pt_name_is_refused(tmp_path: Path) -> None:
    from roadwatch.errors import InputError

    (tmp_path / "data.yaml").write_text("path: .\n")
    with pytest.raises(InputError, match="would be downloaded"):
        train(tmp_path / "data.yaml", tmp_path / "run", model="yolov8n.pt")


def test_weights_from_onnx_rebuild_the_exported_model(tmp_path: Path, monkeypatch) -> None:
    """The shipped demo model's ONNX -> .pt -> ONNX again: the same detections (half-precision
    weights in the .pt: scores within 1e-3, boxes within 0.05 px), and a definition of another
    size is refused."""
    from roadwatch.errors import InputError
    from roadwatch.vision import demo_model_path
    from roadwatch.vision.train import export_onnx, weights_from_onnx

    monkeypatch.setenv("YOLO_CONFIG_DIR", str(tmp_path / "cfg"))
    model = reduced_model_yaml(tmp_path / "yolov8n-demo.yaml", nc=1)
    pt = weights_from_onnx(demo_model_path(), model, tmp_path / "init.pt")
    again = OnnxDetector(export_onnx(pt, imgsz=416), score_threshold=0.05)
    demo = OnnxDetector(demo_model_path(), score_threshold=0.05)
    image = np.asarray(random_frame(500_000)[0].image)
    a, b = demo.detect([image])[0], again.detect([image])[0]
    assert len(a) > 0 and len(a) == len(b)
    np.testing.assert_allclose(b.scores, a.scores, atol=1e-3)
    np.testing.assert_allclose(b.boxes, a.boxes, atol=0.05)
    wider = reduced_model_yaml(tmp_path / "yolov8n-wide.yaml", nc=1, width=0.5)
    with pytest.raises(InputError, match="not the same architecture"):
        weights_from_onnx(demo_model_path(), wider, tmp_path / "x.pt")


def test_widen_weights_copy_the_source_where_it_fits(tmp_path: Path, monkeypatch) -> None:
    """The demo model's weights into YOLOv8n's width (channel cap 1024): the stem, as wide in
    both, is copied whole; a wider layer holds the source in its leading block and its own
    initialisation beyond; a narrower layer keeps its own; a missing source is refused."""
    import torch
    from ultralytics import YOLO

    from roadwatch.errors import InputError
    from roadwatch.vision import demo_model_path
    from roadwatch.vision.train import WIDENED_BN_SCALE, weights_from_onnx, widen_weights

    monkeypatch.setenv("YOLO_CONFIG_DIR", str(tmp_path / "cfg"))
    init = weights_from_onnx(
        demo_model_path(), reduced_model_yaml(tmp_path / "yolov8n-demo.yaml"), tmp_path / "a.pt"
    )
    wide_yaml = reduced_model_yaml(tmp_path / "yolov8n-wide.yaml", max_channels=1024)
    out, n = widen_weights(init, wide_yaml, tmp_path / "wide.pt")
    src = YOLO(str(init)).model.state_dict()
    dst = YOLO(str(out)).model.state_dict()
    stem = "model.0.conv.weight"
    assert dst[stem].shape == src[stem].shape
    torch.testing.assert_close(dst[stem].float(), src[stem].float())
    deep = "model.8.cv1.conv.weight"  # 64 -> 256 output channels
    assert dst[deep].shape[0] == 4 * src[deep].shape[0]
    block = tuple(slice(0, k) for k in src[deep].shape)
    torch.testing.assert_close(dst[deep][block].float(), src[deep].float())
    assert dst[deep][src[deep].shape[0] :].abs().sum() > 0  # its own initialisation, not zeros
    bn = "model.8.cv1.bn.weight"
    new_bn = dst[bn][len(src[bn]) :].float()  # the new channels start faint (stored as fp16)
    torch.testing.assert_close(new_bn, torch.full_like(new_bn, WIDENED_BN_SCALE), atol=1e-4, rtol=0)
    assert 0 < n <= len(dst)
    narrow_yaml = reduced_model_yaml(tmp_path / "yolov8n-narrow.yaml", width=0.125)
    narrow, _ = widen_weights(init, narrow_yaml, tmp_path / "narrow.pt")
    kept = YOLO(str(narrow)).model.state_dict()[stem]  # narrower than the source: not copied
    assert kept.shape[0] < src[stem].shape[0]
    with pytest.raises(InputError, match="weights file not found"):
        widen_weights(tmp_path / "missing.pt", wide_yaml, tmp_path / "x.pt")
