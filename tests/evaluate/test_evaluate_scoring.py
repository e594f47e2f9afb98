"""``roadwatch dataset eval`` and :mod:`roadwatch.evaluate.scoring` on a tiny folder with known boxes,
scored by the cell graph of conftest.py (each 32 px cell scores ``red / 255``), so every figure
is worked out by hand below.

Four 64 x 64 PNG frames (cells named (column, row)):

* ``a`` accident, true box [0, 0, 32, 24]; red cells (0, 0) = 230 (score 0.902, box [0, 0, 32, 32],
  IoU 0.75 with the truth: a hit up to IoU 0.75) and (1, 1) = 77 (0.302, false);
* ``b`` accident, true box [32, 0, 64, 32]; red cell (0, 1) = 156 (0.612, elsewhere: false);
* ``c`` no accident; red cell (1, 0) = 128 (0.502, false);
* ``d`` no accident; red cell (0, 0) = 179 (0.702, false).

Boxes ranked 0.902 hit, 0.702, 0.612, 0.502, 0.302 false; 2 true boxes: AP@0.5 = 1 x 1/2 = 0.5,
AP@0.5:0.95 = 0.5 x 6/10 (the hit holds at 0.50 ... 0.75) = 0.3. Images by best score: a 0.902
(+), d 0.702 (-), b 0.612 (+), c 0.502 (-): AUC = 3 of 4 pairs = 0.75, AP = 1/2 x 1 + 1/2 x 2/3.
At confidence 0.55: boxes 0.902, 0.702, 0.612 kept, 1 hit: P 1/3, R 1/2; accident images flagged
2 / 2, normal images 1 / 2 (d).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from roadwatch.evaluate.scoring import EVAL_DECODE_SCORE, predict_dataset, score_predictions
from roadwatch.io.yolo import read_yolo
from roadwatch.vision.onnx_detector import OnnxDetector

SIZE = 64
GREY = 50
FRAMES = {
    "a": ([(0, 0, 230), (1, 1, 77)], ["0 0.25 0.1875 0.5 0.375"]),
    "b": ([(0, 1, 156)], ["0 0.75 0.25 0.5 0.5"]),
    "c": ([(1, 0, 128)], []),
    "d": ([(0, 0, 179)], []),
}


def _write_frames(images: Path, labels: Path) -> None:
    images.mkdir(parents=True)
    labels.mkdir(parents=True)
    for name, (cells, lines) in FRAMES.items():
        img = np.full((SIZE, SIZE, 3), GREY, dtype=np.uint8)
        for col, row, red in cells:
            img[row * 32 : (row + 1) * 32, col * 32 : (col + 1) * 32] = (red, 0, 0)
        Image.fromarray(img).save(images / f"{name}.png")
        (labels / f"{name}.txt").write_text("".join(f"{ln}\n" for ln in lines))


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    _write_frames(tmp_path / "ds" / "images", tmp_path / "ds" / "labels")
    return tmp_path / "ds"


@pytest.fixture
def model(tmp_path: Path, cell_model) -> Path:
    return cell_model(tmp_path / "cells.onnx", box=32, shape=["batch", 3, "height", "width"])


def test_scores_by_hand(folder: Path, model: Path) -> None:
    items = read_yolo(folder)
    det = OnnxDetector(model, imgsz=SIZE, score_threshold=EVAL_DECODE_SCORE)
    pred = predict_dataset(det, items)
    sc = score_predictions(items, pred, confidence=0.55)
    assert (sc.images, sc.accident_images, sc.boxes, sc.detections) == (4, 2, 2, 5)
    assert sc.box_ap50 == pytest.approx(0.5)
    assert sc.box_ap50_95 == pytest.approx(0.3)
    assert sc.image_auc == pytest.approx(0.75)
    assert sc.image_ap == pytest.approx(0.5 + 0.5 * 2 / 3)
    assert (sc.box_precision, sc.box_recall) == pytest.approx((1 / 3, 1 / 2))
    assert (sc.image_recall, sc.normal_flagged) == pytest.approx((1.0, 0.5))
    # 5 % of 2 normal images: none may be flagged -> above d's 0.702: a's 0.902, 1 of 2 accidents
    assert sc.fpr5_confidence == pytest.approx(230 / 255, abs=1e-5)
    assert sc.fpr5_image_recall == pytest.approx(0.5)
    # detections per 0.1 bin: 0.302, 0.502, 0.612, 0.702 false, 0.902 right
    assert [b.count for b in sc.box_calibration] == [0, 0, 0, 1, 0, 1, 1, 1, 0, 1]
    assert [b.positives for b in sc.box_calibration] == [0] * 9 + [1]
    # images: c 0.502 (-), b 0.612 (+), d 0.702 (-), a 0.902 (+)
    assert [b.positives for b in sc.image_calibration] == [0, 0, 0, 0, 0, 0, 1, 0, 0, 1]
    assert sc.box_calibration[9].mean_score == pytest.approx(230 / 255, abs=1e-5)
    assert sc.ms_per_image > 0


def test_eval_cli_json_on_a_folder_and_a_data_yaml(tmp_path: Path, folder: Path, model, cli):
    res = cli(
        "dataset", "eval", folder, "--model", model, "--imgsz", SIZE, "--confidence", 0.55, "--json"
    )
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["box_ap50"] == pytest.approx(0.5) and doc["image_auc"] == pytest.approx(0.75)
    assert doc["box_ap50_95"] == pytest.approx(0.3) and doc["images"] == 4
    assert doc["box_calibration"][1]["rate"] is None  # empty bin
    # a Roboflow-style data.yaml: "test: ../test/images", labels in the parallel test/labels
    rf = tmp_path / "rf"
    _write_frames(rf / "test" / "images", rf / "test" / "labels")
    (rf / "data.yaml").write_text(
        "train: ../train/images\ntest: ../test/images\nnc: 1\nnames: ['Accident']\n"
    )
    res = cli(
        "dataset",
        "eval",
        rf / "data.yaml",
        "--model",
        model,
        "--imgsz",
        SIZE,
        "--confidence",
        0.55,
        "--json",
    )
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["image_ap"] == pytest.approx(0.5 + 0.5 * 2 / 3)
    res = cli("dataset", "eval", folder, "--model", model, "--imgsz", SIZE)
    assert res.exit_code == 0 and "box AP@0.5" in res.output and "0.500" in res.output


def test_eval_cli_bad_input(tmp_path: Path, folder: Path, model: Path, cli) -> None:
    def fails(*args, match: str) -> None:
        res = cli("dataset", "eval", *args)
        assert res.exit_code == 2, res.output
        assert match in res.output and "Traceback" not in res.output
        assert len(res.output.strip().splitlines()) == 1, res.output

    fails(tmp_path / "nope", "--model", model, match="no such file or folder")
    (tmp_path / "empty").mkdir()
    fails(tmp_path / "empty", "--model", model, match="no images found")
    bad = tmp_path / "broken.onnx"
    bad.write_bytes(b"not onnx")
    fails(folder, "--model", bad, match="not a loadable ONNX model")
    (tmp_path / "data.yaml").write_text("train: images\n")
    fails(tmp_path / "data.yaml", "--model", model, match="no 'test' split")
    (folder / "labels" / "c.txt").write_text("0 0.5 0.5\n")
    fails(folder, "--model", model, match="expected 'class cx cy w h'")
