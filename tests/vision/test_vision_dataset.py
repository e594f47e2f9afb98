"""Dataset tools: split by sequence (no leakage, stratified), composition, CVAT/YOLO readers, writer."""

from __future__ import annotations

import io
import zipfile
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from roadwatch.errors import InputError
from roadwatch.io.yolo import read_cvat_xml, read_yolo, sequence_of, write_yolo_dataset
from roadwatch.vision.dataset import LabelledImage, composition, split_by_sequence


def _sequences(seed: int = 3):
    """120 sequences of 5..40 frames; a sequence has accident frames in a run (share 0..1)."""
    rng = np.random.default_rng(seed)
    seqs, acc = [], []
    for s in range(120):
        n = int(rng.integers(5, 41))
        k = int(rng.integers(0, n + 1)) if rng.random() < 0.6 else 0
        seqs += [f"rec{s}"] * n
        acc += [True] * k + [False] * (n - k)
    return np.array(seqs), np.array(acc)


def test_split_keeps_sequences_whole_and_stratifies() -> None:
    seqs, acc = _sequences()
    split = split_by_sequence(seqs, acc, seed=1)
    for s in np.unique(seqs):
        assert len(np.unique(split[seqs == s])) == 1  # no sequence in two splits
    share = acc.mean()
    for k, frac in enumerate((0.8, 0.1, 0.1)):
        m = split == k
        assert abs(m.mean() - frac) <= 0.02
        assert abs(acc[m].mean() - share) <= 0.02


def test_composition_counts() -> None:
    split = np.array([0, 0, 0, 1, 2, 2])
    acc = np.array([True, False, True, False, True, False])
    rows = composition(split, acc)
    assert [(r.split, r.accident, r.no_accident, r.total) for r in rows] == [
        ("train", 2, 1, 3),
        ("val", 0, 1, 1),
        ("test", 1, 1, 2),
        ("total", 3, 3, 6),
    ]
    assert rows[0].accident_share == pytest.approx(2 / 3)
    rows = composition(split, acc, [2, 0, 1, 0, 1, 0], ["a", "a", "b", "c", "d", "e"])
    assert [(r.boxes, r.sequences) for r in rows] == [(3, 2), (0, 1), (1, 2), (4, 5)]


def test_split_rejects_bad_fractions() -> None:
    with pytest.raises(InputError):
        split_by_sequence(["a"], [True], fractions=(0.5, 0.1, 0.1))


@pytest.mark.parametrize(
    ("name", "seq"),
    [
        ("rec7/000123.jpg", "rec7"),
        ("cam3_000123.jpg", "cam3"),
        (
            "1646667310_044372291_s110_camera_basler_south1_8mm.jpg",
            "s110_camera_basler_south1_8mm@27444455",
        ),
        # Roboflow exports: the split folders and the ``_jpg.rf.<hash>`` suffix are no clip
        ("train/images/5_17_jpg.rf.8675debc4a074a7ce44485fe25b2f70d.jpg", "5"),
        ("valid/images/test11_49_jpg.rf.781297986228202e2691aaec5307f530.jpg", "test11"),
        ("test/images/test_10_jpg.rf.5e148b9a0ef84fc8d74a6c19ce6e036b.jpg", "test"),
        ("acc1-13-_jpg.rf.a9a91bca62e9c6f250f550c9808026f7.jpg", "acc1"),
        ("ezgif-frame-094_jpg.rf.fc29ebb8581e750234ae06b2224d3dd3.jpg", "ezgif-frame"),
        ("images/val/clipB/000004.png", "clipB"),
    ],
)
def test_sequence_of(name: str, seq: str) -> None:
    assert sequence_of(name) == seq  # 1646667310 // 60 = 27444455


CVAT = """<?xml version="1.0" encoding="utf-8"?>
<annotations>
  <version>1.1</version>
  <meta><task><labels><label><name>accident</name></label></labels></task></meta>
  <image id="0" name="seqA/000001.jpg" width="1920" height="1200">
    <box label="accident" occluded="0" source="manual" xtl="100.5" ytl="200" xbr="300.5" ybr="260" z_order="0"/>
    <box label="Accident" occluded="0" source="manual" xtl="10" ytl="20" xbr="30" ybr="40" z_order="0"/>
  </image>
  <image id="1" name="seqA/000002.jpg" width="1920" height="1200"/>
</annotations>
"""


def test_cvat_xml(tmp_path: Path) -> None:
    (tmp_path / "ann.xml").write_text(CVAT)
    items = read_cvat_xml(tmp_path / "ann.xml")
    assert [it.name for it in items] == ["seqA__000001", "seqA__000002"]
    assert items[0].sequence == "seqA" and items[0].width == 1920
    np.testing.assert_allclose(items[0].boxes, [[100.5, 200, 300.5, 260], [10, 20, 30, 40]])
    assert items[0].has_accident and not items[1].has_accident
    # YOLO line: centre (200.5 / 1920, 230 / 1200), size (200 / 1920, 60 / 1200)
    assert items[0].yolo_lines()[0] == "0 0.104427 0.191667 0.104167 0.050000"


def test_cvat_unknown_label_and_bad_file(tmp_path: Path) -> None:
    (tmp_path / "ann.xml").write_text(CVAT.replace('label="Accident"', 'label="fire"'))
    with pytest.raises(InputError, match="unknown label 'fire'") as err:
        read_cvat_xml(tmp_path / "ann.xml")
    assert "ann.xml" in str(err.value) and "row 1" in str(err.value)
    (tmp_path / "bad.xml").write_text("<annotations><image")
    with pytest.raises(InputError, match="not a CVAT XML"):
        read_cvat_xml(tmp_path / "bad.xml")


def _jpeg(w: int = 64, h: int = 32) -> bytes:
    buf = io.BytesIO()
    Image.new("RGB", (w, h), (10, 20, 30)).save(buf, format="JPEG")
    return buf.getvalue()


def test_yolo_zip_of_cvat_export(tmp_path: Path) -> None:
    z = tmp_path / "export.zip"
    with zipfile.ZipFile(z, "w") as zf:
        zf.writestr("obj.names", "accident\n")
        zf.writestr("obj.data", "classes = 1\nnames = data/obj.names\n")
        zf.writestr("obj_train_data/run1_0001.jpg", _jpeg())
        zf.writestr("obj_train_data/run1_0001.txt", "0 0.5 0.5 0.25 0.5\n")
        zf.writestr("obj_train_data/run1_0002.jpg", _jpeg())
    items = read_yolo(z)
    assert [it.name for it in items] == ["run1_0001", "run1_0002"]
    # 64 x 32 image: centre (32, 16), size (16, 16) -> [24, 8, 40, 24]
    np.testing.assert_allclose(items[0].boxes, [[24, 8, 40, 24]])
    assert items[0].sequence == "run1" and not items[1].has_accident


def test_yolo_folder_bad_inputs(tmp_path: Path) -> None:
    (tmp_path / "a_1.jpg").write_bytes(_jpeg())
    (tmp_path / "a_1.txt").write_text("3 0.5 0.5 0.1 0.1\n")
    with pytest.raises(InputError, match="unknown class id 3"):
        read_yolo(tmp_path)
    (tmp_path / "a_1.txt").write_text("0 0.5 0.5 0.1 0.1\n")
    (tmp_path / "a_2.jpg").write_bytes(b"not a jpeg at all")
    with pytest.raises(InputError, match="not a readable image") as err:
        read_yolo(tmp_path)
    assert "a_2.jpg" in str(err.value)


def test_write_dataset_round_trip(tmp_path: Path) -> None:
    items = [
        LabelledImage(
            f"f{k}",
            f"s{k // 2}",
            64,
            32,
            np.array([[24.0, 8.0, 40.0, 24.0]]) if k % 2 else np.zeros((0, 4)),
            np.zeros(k % 2, dtype=np.int64),
            data=_jpeg(),
        )
        for k in range(6)
    ]
    split = np.array([0, 0, 1, 1, 2, 2])
    data_yaml = write_yolo_dataset(items, split, tmp_path / "ds")
    assert (
        tmp_path / "ds" / "labels" / "val" / "f3.txt"
    ).read_text() == "0 0.500000 0.500000 0.250000 0.500000\n"
    assert "names:\n  0: accident" in data_yaml.read_text()
    back = {it.name: it for it in read_yolo(tmp_path / "ds")}
    np.testing.assert_allclose(back["f3"].boxes, items[3].boxes)
    with pytest.raises(InputError, match="not empty"):
        write_yolo_dataset(items, split, tmp_path / "ds")


def _openlabel(tmp_path: Path) -> Path:
    import orjson

    cam = "s040_camera_basler_north_16mm"
    frame = {
        "frame_properties": {
            "timestamp": 1.0,
            "image_file_names": [f"1646667310_044372291_{cam}.jpg"],
        },
        "objects": {
            "u1": {
                "object_data": {
                    "type": "ACCIDENT",
                    "bbox": [
                        {
                            "name": "full_bbox",
                            "val": [100, 50, 40, 20],
                            "attributes": {"text": [{"name": "sensor_id", "val": cam}]},
                        }
                    ],
                }
            },
            "u2": {
                "object_data": {
                    "type": "CAR",
                    "bbox": [{"name": "full_bbox", "val": [10, 10, 4, 4]}],
                }
            },
        },
    }
    doc = {
        "openlabel": {
            "metadata": {"schema_version": "1.0.0"},
            "frames": {"0": frame},
            "streams": {
                cam: {
                    "type": "camera",
                    "stream_properties": {
                        "intrinsics_pinhole": {"width_px": 1920, "height_px": 1200}
                    },
                }
            },
        }
    }
    path = tmp_path / "labels.json"
    path.write_bytes(orjson.dumps(doc))
    return path


def test_openlabel_2d_boxes(tmp_path: Path) -> None:
    from roadwatch.io.yolo import read_openlabel_2d

    (item,) = read_openlabel_2d(_openlabel(tmp_path))
    # full_bbox is centre/size: [100, 50, 40, 20] -> [80, 40, 120, 60]; the CAR is no accident
    np.testing.assert_allclose(item.boxes, [[80, 40, 120, 60]])
    assert (item.width, item.height) == (1920, 1200) and item.path is None


def test_dataset_build_cli(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from roadwatch.cli.main import app

    (tmp_path / "seqA").mkdir()
    for n in ("000001.jpg", "000002.jpg"):
        (tmp_path / "seqA" / n).write_bytes(_jpeg(1920, 1200))
    (tmp_path / "ann.xml").write_text(CVAT)
    runner = CliRunner()
    res = runner.invoke(
        app, ["dataset", "build", str(tmp_path / "ann.xml"), "--out", str(tmp_path / "ds")]
    )
    assert res.exit_code == 0, res.output
    assert "total" in res.output and "50.00 %" in res.output
    assert (tmp_path / "ds" / "data.yaml").is_file()
    (tmp_path / "bad.xml").write_text(CVAT.replace('label="Accident"', 'label="fire"'))
    res = runner.invoke(
        app, ["dataset", "build", str(tmp_path / "bad.xml"), "--out", str(tmp_path / "ds2")]
    )
    assert res.exit_code == 2 and "unknown label 'fire'" in res.output
    assert not (tmp_path / "ds2").exists()
