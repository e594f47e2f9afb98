"""ONNX detector and image folders: bad inputs, the demo model end to end, the detect CLI."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from typer.testing import CliRunner

from roadwatch.cli.main import app
from roadwatch.errors import InputError
from roadwatch.io.images import FolderImages, frame_key, read_cameras_json, write_cameras_json
from roadwatch.io.yolo import load_image
from roadwatch.vision.onnx_detector import OnnxDetector
from roadwatch.vision.render import look_at_view, to_camera

DEMO = Path(__file__).resolve().parents[2] / "src" / "roadwatch" / "models" / "accident_demo.onnx"
CAM = to_camera(
    look_at_view((0.0, 0.0, 8.0), 0.0, 0.1, focal_px=650.0, width=96, height=60), "cam0"
)


def test_missing_and_corrupt_model(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="model file not found") as err:
        OnnxDetector(tmp_path / "nope.onnx")
    assert "nope.onnx" in str(err.value)
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"\x00not an onnx graph")
    with pytest.raises(InputError, match="not a loadable ONNX model"):
        OnnxDetector(bad)


def test_corrupt_and_missing_image(tmp_path: Path) -> None:
    (tmp_path / "x.jpg").write_bytes(b"garbage")
    with pytest.raises(InputError, match="not a readable image"):
        load_image(tmp_path / "x.jpg")
    with pytest.raises(InputError, match="not found"):
        load_image(tmp_path / "y.jpg")


@pytest.mark.parametrize(
    ("stem", "key"),
    [
        ("000123", ("frame", 123.0)),
        ("1646667310053239541", ("time", 1646667310.053239541)),
        ("1646667310_044372291_s110_camera_basler_south1_8mm", ("time", 1646667310.044372291)),
        ("frame_a", None),
    ],
)
def test_frame_key(stem: str, key) -> None:
    got = frame_key(stem)
    if key is None:
        assert got is None
    else:
        assert got[0] == key[0] and got[1] == pytest.approx(key[1], abs=1e-9)


def test_folder_images_map_to_frames(tmp_path: Path) -> None:
    write_cameras_json({"cam0": CAM}, tmp_path / "cameras.json")
    back = read_cameras_json(tmp_path / "cameras.json")["cam0"]
    np.testing.assert_allclose(back.P, CAM.P)
    (tmp_path / "cam0").mkdir()
    img = Image.new("RGB", (96, 60), (1, 2, 3))
    for name in ("000002.jpg", "000005.jpg", "000099.jpg"):  # frame 99 is not in the recording
        img.save(tmp_path / "cam0" / name)
    frame_ids = np.array([0, 1, 2, 3, 4, 5])
    src = FolderImages.from_folder(tmp_path, frame_ids, frame_ids * 0.1)
    np.testing.assert_array_equal(src.frames("cam0"), [2, 5])
    assert src.load("cam0", 5).shape == (60, 96, 3)
    # timestamps in ns: t0 + 0.31 s is nearest frame 3 (t0 + 0.3 s), within half an interval
    t0 = 1_600_000_000
    (tmp_path / "cam0" / "000002.jpg").unlink()
    (tmp_path / "cam0" / "000005.jpg").unlink()
    img.save(tmp_path / "cam0" / f"{t0}310000000.jpg")
    img.save(tmp_path / "cam0" / f"{t0}_120000000_cam0.jpg")  # TUMTraf style: frame 1
    img.save(tmp_path / "cam0" / f"{t0 + 5}000000000.jpg")  # 4.5 s after the last frame: ignored
    src = FolderImages.from_folder(tmp_path, frame_ids, t0 + frame_ids * 0.1)
    np.testing.assert_array_equal(src.frames("cam0"), [1, 3])
    (tmp_path / "cam1").mkdir()
    img.save(tmp_path / "cam1" / "000001.jpg")
    with pytest.raises(InputError, match="no calibration"):
        FolderImages.from_folder(tmp_path, frame_ids, frame_ids * 0.1)


def test_folder_without_calibration(tmp_path: Path) -> None:
    (tmp_path / "cam0").mkdir()
    with pytest.raises(InputError, match="calibration file not found"):
        FolderImages.from_folder(tmp_path, np.arange(3), np.arange(3) * 0.1)


@pytest.mark.skipif(not DEMO.is_file(), reason="demo model not built")
def test_demo_model_finds_a_rendered_accident() -> None:
    from roadwatch.vision.synth import random_frame

    det = OnnxDetector(DEMO, score_threshold=0.25)
    assert det.names.get(0) == "accident"
    hits = 0
    for seed in range(900_000, 900_006):
        rendered, spec = random_frame(seed, accident=True, lighting="day", weather="clear")
        (d,) = det.detect([np.asarray(rendered.image)])
        assert d.boxes.shape[1] == 4 and (d.scores[:-1] >= d.scores[1:]).all()
        if spec.accident and len(d) and (d.boxes[0, 2] > rendered.boxes[0, 0]):
            hits += 1
    assert hits >= 4
    # batched: two images in one call give the same as one by one
    ims = [np.asarray(random_frame(s)[0].image) for s in (7, 8)]
    both = det.detect(ims)
    np.testing.assert_allclose(both[1].scores, det.detect([ims[1]])[0].scores, rtol=1e-4)


def test_detect_cli_bad_model_and_images_exit_2(tmp_path: Path) -> None:
    import orjson

    lanes = {
        "type": "FeatureCollection",
        "features": [
            {
                "type": "Feature",
                "properties": {"lane_id": "1", "width": 3.75},
                "geometry": {"type": "LineString", "coordinates": [[0, 0], [200, 0]]},
            }
        ],
    }
    (tmp_path / "lanes.geojson").write_bytes(orjson.dumps(lanes))
    rows = ["timestamp,track_id,x,y"] + [f"{k / 10},a,{10 + k},0" for k in range(20)]
    (tmp_path / "t.csv").write_text("\n".join(rows) + "\n")
    write_cameras_json({"cam0": CAM}, tmp_path / "img" / "cameras.json")
    (tmp_path / "img" / "cam0").mkdir()
    Image.new("RGB", (96, 60)).save(tmp_path / "img" / "cam0" / "000001.jpg")
    base = [
        "detect",
        str(tmp_path / "t.csv"),
        "--lanes",
        str(tmp_path / "lanes.geojson"),
        "--out",
        str(tmp_path / "o"),
    ]
    runner = CliRunner()
    res = runner.invoke(
        app, [*base, "--images", str(tmp_path / "img"), "--model", str(tmp_path / "m.onnx")]
    )
    assert res.exit_code == 2 and "model file not found" in res.output
    res = runner.invoke(app, [*base, "--images", str(tmp_path / "nowhere")])
    assert res.exit_code == 2 and "images folder not found" in res.output
    res = runner.invoke(app, [*base, "--mode", "vision"])
    assert res.exit_code == 2 and "needs --images" in res.output
    assert not (tmp_path / "o" / "events.jsonl").exists()
