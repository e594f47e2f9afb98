"""Pinhole camera: projection of points and boxes, by hand and against real TUMTraf calibrations."""

from __future__ import annotations

import json
import math

import numpy as np
import orjson
import pytest

from roadwatch.io.openlabel import read_openlabel
from roadwatch.vision.camera import Camera, center_to_rect, rect_to_center

REAL = "tumtraf/1646667310_053239541_s110_lidar_ouster_south.json"
F, CX, CY = 1000.0, 960.0, 540.0
K34 = [[F, 0.0, CX, 0.0], [0.0, F, CY, 0.0], [0.0, 0.0, 1.0, 0.0]]
#: label frame x forward, y left, z up -> camera x right, y down, z forward (camera at origin)
LOOK_ALONG_X = [[0, -1, 0, 0], [0, 0, -1, 0], [1, 0, 0, 0], [0, 0, 0, 1]]


@pytest.fixture
def cam() -> Camera:
    return Camera("front", 1920, 1080, K34, LOOK_ALONG_X)


def test_project_points_by_hand(cam):
    pts = np.array([[10.0, 1.0, 0.5], [10.0, 0.0, 0.0], [-5.0, 0.0, 0.0], [2.0, -10.0, 0.0]])
    uv, front, inside = cam.project(pts)
    # (10, 1, 0.5) -> camera (-1, -0.5, 10): u = 960 - 1000/10, v = 540 - 500/10
    np.testing.assert_allclose(uv[0], [860.0, 490.0])
    np.testing.assert_allclose(uv[1], [CX, CY])
    assert np.isnan(uv[2]).all()
    # (2, -10, 0) -> camera (10, 0, 2): u = 960 + 1000 * 5 = 5960, off the image
    np.testing.assert_allclose(uv[3], [5960.0, CY])
    assert front.tolist() == [True, True, False, True]
    assert inside.tolist() == [True, True, False, False]


def test_project_box_by_hand(cam):
    # a 2 x 2 x 2 m cube centred 10 m ahead: its near face (x = 9) gives the extreme pixels
    rect, front, inside = cam.project_box(
        np.array([10.0, 10.0]),
        np.array([0.0, 0.0]),
        np.array([0.0, 0.0]),
        np.array([0.0, math.pi / 2]),
        np.array([2.0, 4.0]),
        np.array([2.0, 2.0]),
        np.array([2.0, 2.0]),
    )
    a = F / 9.0
    np.testing.assert_allclose(rect[0], [CX - a, CY - a, CX + a, CY + a])
    # turned 90 degrees, the 4 m length lies across the view: half-extent 2 m in y, 1 m in x
    np.testing.assert_allclose(rect[1], [CX - 2 * a, CY - a, CX + 2 * a, CY + a])
    assert front.all() and inside.all()
    centre = rect_to_center(rect)
    np.testing.assert_allclose(centre[0], [CX, CY, 2 * a, 2 * a])
    np.testing.assert_allclose(center_to_rect(centre), rect)


def test_project_box_behind_and_straddling(cam):
    rect, front, inside = cam.project_box(
        np.array([-10.0, 0.5, 10.0]),
        np.array([0.0, 0.0, 500.0]),
        np.zeros(3),
        np.zeros(3),
        np.full(3, 2.0),
        np.full(3, 2.0),
        np.full(3, 2.0),
    )
    assert np.isnan(rect[0]).all()  # wholly behind
    assert not front[1] and np.isfinite(rect[1]).all()  # straddles the camera plane
    assert front[2] and not inside[2]  # in front but far to the left of the image
    clipped, _, _ = cam.project_box(12.0, 0.0, 0.0, 0.0, 4.0, 40.0, 40.0, clip=True)
    assert clipped.tolist() == [[0.0, 0.0, 1920.0, 1080.0]]


def test_distortion_radial_k1(cam):
    distorted = Camera("d", 1920, 1080, K34, LOOK_ALONG_X, distortion=[0.1, 0, 0, 0])
    pt = np.array([[10.0, -1.0, 0.0]])  # normalised (0.1, 0): r^2 = 0.01
    uv_plain, _, _ = distorted.project(pt)
    uv_dist, front, _ = distorted.project(pt, distort=True)
    np.testing.assert_allclose(uv_plain[0], [CX + 100.0, CY])
    np.testing.assert_allclose(uv_dist[0], [CX + F * 0.1 * (1 + 0.1 * 0.01), CY])
    assert front.all()
    np.testing.assert_allclose(cam.project(pt, distort=True)[0], uv_plain)  # no coefficients


def test_bad_camera_arguments():
    with pytest.raises(ValueError, match="P"):
        Camera("x", 10, 10, [[1, 2, 3]])
    with pytest.raises(ValueError, match="image size"):
        Camera("x", 0, 10, K34)


# ---------------------------------------------------------------------------- real calibrations
@pytest.fixture
def real(shared_data):
    return shared_data / REAL


def test_real_cameras_project_like_the_files_own_matrices(real):
    data = read_openlabel(real)
    with real.open() as fh:
        raw = json.load(fh)["openlabel"]
    objects = raw["frames"]["0"]["objects"]
    pts = np.array([o["object_data"]["cuboid"]["val"][:3] for o in objects.values()])
    assert set(data.cameras) == {"s110_camera_basler_south1_8mm", "s110_camera_basler_south2_8mm"}
    for name, cam in data.cameras.items():
        intr = raw["streams"][name]["stream_properties"]["intrinsics_pinhole"]
        pose = raw["coordinate_systems"][name]["pose_wrt_parent"]["matrix4x4"]
        p_mat = np.array(intr["camera_matrix_3x4"], dtype=float)
        m = np.array(pose, dtype=float).reshape(4, 4)
        assert (cam.width_px, cam.height_px) == (intr["width_px"], intr["height_px"])
        assert cam.frame == "s110_lidar_ouster_south"
        uv, front, inside = cam.project(pts)
        for i, p in enumerate(pts):
            h = p_mat @ m @ np.array([p[0], p[1], p[2], 1.0])
            assert front[i] == (h[2] > 0)
            if h[2] > 0:
                np.testing.assert_allclose(uv[i], h[:2] / h[2], rtol=1e-12)
                on = 0 <= h[0] / h[2] < intr["width_px"] and 0 <= h[1] / h[2] < intr["height_px"]
                assert inside[i] == on
        assert inside.any()  # each camera sees some of the labelled road users


def test_poses_compose_along_the_tree(real):
    """Labels in the parent frame s110_base give the same pixels once moved there."""
    lidar = read_openlabel(real)
    base = read_openlabel(real, label_frame="s110_base")
    with real.open() as fh:
        raw = json.load(fh)["openlabel"]
    lidar_to_base = np.array(
        raw["coordinate_systems"]["s110_lidar_ouster_south"]["pose_wrt_parent"]["matrix4x4"]
    ).reshape(4, 4)
    rec = lidar.recording
    pts = np.stack([rec.x, rec.y, rec.z], axis=1)
    in_base = pts @ lidar_to_base[:3, :3].T + lidar_to_base[:3, 3]
    for name in lidar.cameras:
        uv_a, front_a, _ = lidar.cameras[name].project(pts)
        uv_b, front_b, _ = base.cameras[name].project(in_base)
        assert base.cameras[name].frame == "s110_base"
        np.testing.assert_array_equal(front_a, front_b)
        np.testing.assert_allclose(uv_a[front_a], uv_b[front_b], rtol=1e-9)
    # the map origin, one more step up the tree: s110_base's pose maps base -> hd_map_origin
    top = read_openlabel(real, label_frame="hd_map_origin")
    base_to_map = np.array(
        raw["coordinate_systems"]["s110_base"]["pose_wrt_parent"]["matrix4x4"]
    ).reshape(4, 4)
    in_map = in_base @ base_to_map[:3, :3].T + base_to_map[:3, 3]
    for name in lidar.cameras:
        uv_a, front_a, _ = lidar.cameras[name].project(pts)
        uv_c, _, _ = top.cameras[name].project(in_map)
        np.testing.assert_allclose(uv_a[front_a], uv_c[front_a], rtol=1e-9)


def test_synthetic_openlabel_camera(tmp_path):
    """A small file: LiDAR 5 m above the map origin, a camera on the LiDAR looking along +x."""
    lidar_pose = np.eye(4)
    lidar_pose[2, 3] = 5.0  # LiDAR -> map: z + 5
    cam_pose = np.array(LOOK_ALONG_X, dtype=float)  # LiDAR -> camera
    content = {
        "openlabel": {
            "metadata": {"schema_version": "1.0.0"},
            "coordinate_systems": {
                "map": {"type": "scene_cs", "parent": "", "children": ["lidar"]},
                "lidar": {
                    "type": "sensor_cs",
                    "parent": "map",
                    "children": ["cam"],
                    "pose_wrt_parent": {"matrix4x4": lidar_pose.reshape(-1).tolist()},
                },
                "cam": {
                    "type": "sensor_cs",
                    "parent": "lidar",
                    "children": [],
                    "pose_wrt_parent": {"matrix4x4": cam_pose.reshape(-1).tolist()},
                },
            },
            "streams": {
                "cam": {
                    "type": "camera",
                    "stream_properties": {
                        "intrinsics_pinhole": {
                            "width_px": 1920,
                            "height_px": 1080,
                            "camera_matrix_3x4": np.array(K34).reshape(-1).tolist(),
                            "distortion_coeffs_1xN": [0.01, 0.0, 0.0, 0.0, 0.0],
                        }
                    },
                },
                "orphan": {
                    "type": "camera",
                    "stream_properties": {
                        "intrinsics_pinhole": {
                            "width_px": 100,
                            "height_px": 100,
                            "camera_matrix_3x4": K34,
                        }
                    },
                },
            },
            "frames": {
                "0": {
                    "frame_properties": {"timestamp": 1.5},
                    "objects": {
                        "11111111-1111-4111-8111-111111111111": {
                            "object_data": {
                                "type": "CAR",
                                "cuboid": {"val": [10, 1, 0.5, 0, 0, 0, 1, 4, 2, 1.5]},
                            }
                        }
                    },
                }
            },
        }
    }
    path = tmp_path / "1_500000000_lidar.json"
    path.write_bytes(orjson.dumps(content))
    data = read_openlabel(path)
    assert data.label_frame == "lidar"
    cam = data.cameras["cam"]
    np.testing.assert_array_equal(cam.distortion, [0.01, 0, 0, 0, 0])
    rec = data.recording
    uv, front, inside = cam.project(np.stack([rec.x, rec.y, rec.z], axis=1))
    np.testing.assert_allclose(uv[0], [860.0, 490.0])
    assert front[0] and inside[0]
    # the same point given in the map frame (z + 5) lands on the same pixel
    in_map = read_openlabel(path, label_frame="map").cameras["cam"]
    np.testing.assert_allclose(in_map.project(np.array([[10.0, 1.0, 5.5]]))[0][0], [860.0, 490.0])
    # a camera outside the tree is kept with an identity pose, and a warning says so
    assert data.cameras["orphan"].frame == "orphan"
    assert any("orphan" in w for w in data.warnings)
