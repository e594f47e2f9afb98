"""OpenLABEL (TUMTraf) reader and writer: the real file, synthetic sequences, bad input."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from roadwatch.io.openlabel import read_openlabel, write_openlabel
from roadwatch.recording import Recording

REAL = "tumtraf/1646667310_053239541_s110_lidar_ouster_south.json"


def yaw_of(q: list[float]) -> float:
    """Yaw about z of a scalar-last quaternion (x, y, z, w): the test's own formula."""
    qx, qy, qz, qw = q
    return math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


def raw_objects(path: Path) -> dict[str, dict]:
    """uuid -> object_data of the single frame, parsed with the standard json module."""
    with path.open() as fh:
        doc = json.load(fh)
    (frame,) = doc["openlabel"]["frames"].values()
    return {uid: obj["object_data"] for uid, obj in frame["objects"].items()}


def by_track(rec: Recording) -> dict[str, int]:
    return {t: i for i, t in enumerate(rec.track_id.tolist())}


# ---------------------------------------------------------------------------- real file
@pytest.fixture
def real(shared_data) -> Path:
    return shared_data / REAL


def test_real_file_tracks_classes_and_values(real):
    data = read_openlabel(real)
    rec = data.recording
    assert rec.n_tracks == 15 and rec.n_rows == 15
    names, counts = np.unique(rec.class_name.astype(str), return_counts=True)
    assert dict(zip(names.tolist(), counts.tolist(), strict=True)) == {
        "CAR": 11,
        "PEDESTRIAN": 3,
        "TRUCK": 1,
    }
    raw = raw_objects(real)
    assert set(rec.track_id.tolist()) == set(raw)
    rows = by_track(rec)
    for uid, od in raw.items():
        v = od["cuboid"]["val"]
        r = rows[uid]
        assert rec.x[r] == v[0] and rec.y[r] == v[1] and rec.z[r] == v[2]
        assert (rec.length[r], rec.width[r], rec.height[r]) == (v[7], v[8], v[9])
        assert rec.yaw[r] == pytest.approx(yaw_of(v[3:7]), abs=1e-12)
        assert rec.class_name[r] == od["type"]
        assert rec.extras["name"][r] == od["name"]
        num = {e["name"]: e["val"] for e in od["cuboid"]["attributes"]["num"]}
        text = {e["name"]: e["val"] for e in od["cuboid"]["attributes"]["text"]}
        assert rec.extras["num_points"][r] == num["num_points"]
        assert rec.extras["occlusion_level"][r] == text["occlusion_level"]
        assert rec.extras["body_color"][r] == text["body_color"]


def test_real_file_time_is_exact_from_name(real):
    data = read_openlabel(real)
    rec = data.recording
    exact_ns = 1646667310 * 10**9 + 53239541
    assert (rec.extras["timestamp_ns"] == exact_ns).all()
    assert data.frame_time_ns.tolist() == [exact_ns]
    # float64 seconds: the correctly rounded value of the decimal time
    assert (rec.timestamp == float("1646667310.053239541")).all()
    assert data.sensor == "s110_lidar_ouster_south"
    assert data.label_frame == "s110_lidar_ouster_south"
    assert data.frame_properties[0]["weather_type"] == "SUNNY"


def test_real_file_coordinate_tree(real):
    data = read_openlabel(real)
    cs = data.coordinate_systems
    assert cs["s110_base"].parent == "hd_map_origin"
    assert cs["s110_lidar_ouster_south"].children == (
        "s110_camera_basler_south1_8mm",
        "s110_camera_basler_south2_8mm",
    )
    with real.open() as fh:
        raw = json.load(fh)["openlabel"]["coordinate_systems"]
    m = raw["s110_lidar_ouster_south"]["pose_wrt_parent"]["matrix4x4"]
    assert cs["s110_lidar_ouster_south"].pose[0, 3] == m[3]  # row-major
    assert cs["s110_lidar_ouster_south"].pose[1, 0] == m[4]
    assert cs["hd_map_origin"].pose is None


@pytest.mark.parametrize("per_frame", [True, False])
def test_real_file_round_trips(real, tmp_path, per_frame):
    first = read_openlabel(real)
    out = tmp_path / ("seq" if per_frame else "all.json")
    write_openlabel(
        first.recording,
        out,
        per_frame=per_frame,
        coordinate_systems=first.coordinate_systems,
        streams=first.streams,
        frame_properties=first.frame_properties,
    )
    if per_frame:
        assert [p.name for p in out.iterdir()] == [real.name]
    second = read_openlabel(out)
    a, b = first.recording, second.recording
    assert a.track_names.tolist() == b.track_names.tolist()
    for col in ("timestamp", "x", "y", "z", "length", "width", "height", "cls", "frame"):
        np.testing.assert_array_equal(getattr(a, col), getattr(b, col), err_msg=col)
    np.testing.assert_allclose(b.yaw, a.yaw, rtol=0, atol=1e-15)
    for name in ("timestamp_ns", "name", "body_color", "occlusion_level", "sensor_id"):
        assert a.extras[name].tolist() == b.extras[name].tolist(), name
    np.testing.assert_array_equal(a.extras["num_points"], b.extras["num_points"])
    assert second.frame_properties[0]["weather_type"] == "SUNNY"
    assert set(second.cameras) == set(first.cameras)
    for name, cam in first.cameras.items():
        np.testing.assert_array_equal(cam.matrix, second.cameras[name].matrix)
