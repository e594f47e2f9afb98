"""OpenLABEL (TUMTraf) reader and writer: the real file, synthetic sequences, bad input."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import orjson
import pytest

from roadwatch.errors import InputError
from roadwatch.events import Event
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


# ---------------------------------------------------------------------------- synthetic files
def cuboid(x=1.0, y=2.0, z=0.5, yaw=0.0, length=4.0, width=2.0, height=1.5, attributes=None):
    val = [x, y, z, 0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2), length, width, height]
    out = {"name": "shape3D", "val": val}
    if attributes is not None:
        out["attributes"] = attributes
    return out


def obj(cls="CAR", name=None, bbox=None, **kw):
    od = {"type": cls, "cuboid": cuboid(**kw), "bbox": bbox or []}
    if name is not None:
        od["name"] = name
    return {"object_data": od}


def frame(objects, timestamp=None, **props):
    fp = dict(props)
    if timestamp is not None:
        fp["timestamp"] = timestamp
    return {"objects": objects, "frame_properties": fp}


def doc(frames, **top):
    return {"openlabel": {"metadata": {"schema_version": "1.0.0"}, **top, "frames": frames}}


def dump(path: Path, content) -> Path:
    path.write_bytes(orjson.dumps(content))
    return path


U1 = "11111111-1111-4111-8111-111111111111"
U2 = "22222222-2222-4222-8222-222222222222"
U3 = "33333333-3333-4333-8333-333333333333"
U4 = "44444444-4444-4444-8444-444444444444"


def test_folder_sorted_by_exact_ns_not_float_or_name(tmp_path):
    # lexicographic order puts 1000_ before 999_; 1646667310.000000001 and .000000002 are the
    # same float64; the misleading frame_properties.timestamp values must not be used.
    names = {
        U1: "999_999999999_s.json",
        U2: "1000_000000000_s.json",
        U3: "1646667310_000000002_s.json",
        U4: "1646667310_000000001_s.json",
    }
    for i, (uid, name) in enumerate(names.items()):
        dump(tmp_path / name, doc({"0": frame({uid: obj()}, timestamp=100.0 - i)}))
    data = read_openlabel(tmp_path)
    rec = data.recording
    rows = by_track(rec)
    expected_order = [U1, U2, U4, U3]
    assert [int(rec.frame[rows[u]]) for u in expected_order] == [0, 1, 2, 3]
    ns = [999 * 10**9 + 999999999, 1000 * 10**9, 1646667310 * 10**9 + 1, 1646667310 * 10**9 + 2]
    assert [int(rec.extras["timestamp_ns"][rows[u]]) for u in expected_order] == ns
    assert data.frame_time_ns.tolist() == ns
    assert rec.timestamp[rows[U3]] == rec.timestamp[rows[U4]] == 1646667310.0
    assert data.frame_source[2] == (str(tmp_path / names[U4]), "0")


def test_folder_falls_back_to_frame_properties_timestamp(tmp_path):
    dump(tmp_path / "a.json", doc({"0": frame({U1: obj(x=2.0)}, timestamp=20.5)}))
    dump(tmp_path / "b.json", doc({"0": frame({U1: obj(x=1.0)}, timestamp=10.25)}))
    rec = read_openlabel(tmp_path).recording
    assert rec.timestamp.tolist() == [10.25, 20.5]
    assert rec.x.tolist() == [1.0, 2.0]
    assert rec.frame.tolist() == [0, 1]
    assert rec.extras["timestamp_ns"].tolist() == [10_250_000_000, 20_500_000_000]


def test_missing_timestamps_error_or_frame_rate(tmp_path):
    path = dump(
        tmp_path / "seq.json", doc({"3": frame({U1: obj(x=3.0)}), "1": frame({U1: obj(x=1.0)})})
    )
    with pytest.raises(InputError) as err:
        read_openlabel(path)
    msg = str(err.value)
    assert str(path) in msg and "frame_properties.timestamp" in msg and "frame '" in msg
    assert "frame_rate_hz" in msg
    rec = read_openlabel(path, frame_rate_hz=10.0).recording
    assert rec.timestamp.tolist() == [0.0, 0.1]  # ordered by frame key: 1, then 3
    assert rec.x.tolist() == [1.0, 3.0]
    assert rec.frame.tolist() == [1, 3]


def test_multi_frame_file_keeps_keys_and_tracks(tmp_path):
    frames = {
        "54": frame({U1: obj(x=5.4), U2: obj(cls="BUS", x=-1.0)}, timestamp=105.4),
        "0": frame({U1: obj(x=0.0)}, timestamp=100.0),
        "7": frame({U2: obj(cls="BUS", x=-0.7)}, timestamp=100.7),
    }
    path = dump(tmp_path / "merged.json", doc(frames))
    data = read_openlabel(path)
    rec = data.recording
    assert rec.n_tracks == 2
    assert data.frames.tolist() == [0, 7, 54]
    s1, s2 = rec.track_slice(0), rec.track_slice(1)
    assert rec.track_names.tolist() == [U1, U2]
    assert rec.frame[s1].tolist() == [0, 54] and rec.x[s1].tolist() == [0.0, 5.4]
    assert rec.frame[s2].tolist() == [7, 54] and rec.x[s2].tolist() == [-0.7, -1.0]
    assert rec.class_name[s2].tolist() == ["BUS", "BUS"]


def test_placeholder_cuboids_keep_their_2d_boxes(tmp_path):
    placeholder = {
        "object_data": {
            "type": "CAR",
            "name": "CAR_22222222",
            "cuboid": {"name": "shape3D", "val": [0, 0, 0, 0, 0, 0, 1, 0, 0, 0]},
            "bbox": [
                {
                    "name": "full_bbox",
                    "val": [100, 200, 30, 40],
                    "attributes": {"text": [{"name": "sensor_id", "val": "cam_a"}]},
                }
            ],
        }
    }
    lidar = obj(bbox=[{"name": "full_bbox", "val": [5, 6, 7, 8]}])
    path = dump(
        tmp_path / "1646667310_000000000_cam_b.json",
        doc({"0": frame({U1: lidar, U2: placeholder})}),
    )
    data = read_openlabel(path)
    assert data.recording.track_names.tolist() == [U1]
    b = data.boxes2d
    assert b.n == 2
    order = np.argsort(b.track.astype(str))
    assert b.track[order].tolist() == [U1, U2]
    assert b.sensor[order].tolist() == ["cam_b", "cam_a"]  # file sensor, then the attribute
    assert b.x_center[order].tolist() == [5.0, 100.0]
    assert b.height[order].tolist() == [8.0, 40.0]
    assert b.frame.tolist() == [0, 0]
    assert b.for_sensor("cam_a").tolist() == [int(order[1])]


def test_camera_only_labels_have_no_recording(tmp_path):
    placeholder = {
        "object_data": {
            "type": "CAR",
            "cuboid": {"name": "shape3D", "val": [0, 0, 0, 0, 0, 0, 1, 0, 0, 0]},
            "bbox": [{"name": "full_bbox", "val": [1, 2, 3, 4]}],
        }
    }
    path = dump(tmp_path / "1_000000000_cam.json", doc({"0": frame({U1: placeholder})}))
    data = read_openlabel(path)
    assert not data.has_recording and data.boxes2d.n == 1
    with pytest.raises(InputError, match="no 3D cuboids"):
        _ = data.recording


@pytest.mark.parametrize("z_is_bottom", [False, True])
def test_z_is_bottom_adds_half_height(tmp_path, z_is_bottom):
    path = dump(tmp_path / "1_000000000_s.json", doc({"0": frame({U1: obj(z=0.25, height=3.5)})}))
    rec = read_openlabel(path, z_is_bottom=z_is_bottom).recording
    assert rec.z[0] == (0.25 + 1.75 if z_is_bottom else 0.25)
    # and written back with the same convention, it reads the same
    out = tmp_path / "out"
    write_openlabel(rec, out, z_is_bottom=z_is_bottom)
    again = read_openlabel(out, z_is_bottom=z_is_bottom).recording
    assert again.z[0] == rec.z[0]
    (written,) = out.iterdir()
    val = orjson.loads(written.read_bytes())["openlabel"]["frames"]["0"]["objects"][U1]
    assert val["object_data"]["cuboid"]["val"][2] == 0.25


@pytest.mark.parametrize(
    ("spelling", "expected"),
    [
        ("emergency vehicle", "EMERGENCY_VEHICLE"),
        ("EMERGENCY VEHICLE", "EMERGENCY_VEHICLE"),
        ("Emergency_Vehicle", "EMERGENCY_VEHICLE"),
        ("motorcycle", "MOTORCYCLE"),
    ],
)
def test_class_spellings(tmp_path, spelling, expected):
    path = dump(tmp_path / "1_000000000_s.json", doc({"0": frame({U1: obj(cls=spelling)})}))
    assert read_openlabel(path).recording.class_name.tolist() == [expected]


@pytest.mark.parametrize("yaw", [0.0, 0.3, -2.0, math.pi / 2, 3.1])
def test_yaw_from_quaternion(tmp_path, yaw):
    path = dump(tmp_path / "1_000000000_s.json", doc({"0": frame({U1: obj(yaw=yaw)})}))
    assert read_openlabel(path).recording.yaw[0] == pytest.approx(yaw, abs=1e-12)


def test_full_quaternion_gives_yaw_about_z(tmp_path):
    # rotation: yaw 0.7 about z, then pitch 0.2 about y (intrinsic z-y-x), as a quaternion
    cy, sy = math.cos(0.35), math.sin(0.35)
    cp, sp = math.cos(0.1), math.sin(0.1)
    q = [-sy * sp, cy * sp, sy * cp, cy * cp]  # x, y, z, w of qz(0.7) * qy(0.2)
    body = {"type": "CAR", "cuboid": {"val": [1, 2, 3, *q, 4, 2, 1.5]}}
    path = dump(tmp_path / "1_000000000_s.json", doc({"0": frame({U1: {"object_data": body}})}))
    assert read_openlabel(path).recording.yaw[0] == pytest.approx(0.7, abs=1e-12)


def test_attributes_kept_and_malformed_skipped(tmp_path):
    attrs = {
        "text": [
            {"name": "occlusion_level", "val": "PARTIALLY_OCCLUDED"},
            {"name": "sub_type", "val": "SEMI"},
            {"name": "body_color"},  # malformed: no val
            "junk",  # malformed: not an object
            {"name": "x", "val": "collides with a contract column"},
        ],
        "num": [
            {"name": "score", "val": 0.75},
            {"name": "speed", "val": 12.5},
            {"name": "num_points", "val": "many"},  # malformed: not a number
        ],
        "boolean": [{"name": "has_flashing_lights", "val": True}],
        "vec": [
            {"name": "velocity", "val": [3.0, -4.0, 0.5]},
            {"name": "track_history", "val": [1, 2, 3, 4, 5, 6]},
        ],
    }
    a = obj(cls="TRUCK", name="TRUCK_11111111", attributes=attrs)
    b = obj(cls="CAR", x=10.0, attributes={"num": "not a list", "text": [{"val": "no name"}]})
    path = dump(tmp_path / "1_000000000_s.json", doc({"0": frame({U1: a, U2: b})}))
    rec = read_openlabel(path).recording
    r = by_track(rec)
    ex = rec.extras
    assert rec.score[r[U1]] == 0.75 and math.isnan(rec.score[r[U2]])
    assert ex["speed"][r[U1]] == 12.5 and math.isnan(ex["speed"][r[U2]])
    assert ex["sub_type"][r[U1]] == "SEMI" and ex["sub_type"][r[U2]] is None
    assert ex["occlusion_level"][r[U1]] == "PARTIALLY_OCCLUDED"
    assert ex["has_flashing_lights"][r[U1]] is True
    assert ex["attr_x"][r[U1]] == "collides with a contract column"
    assert (rec.vx[r[U1]], rec.vy[r[U1]]) == (3.0, -4.0) and ex["vz"][r[U1]] == 0.5
    assert "body_color" not in ex and "num_points" not in ex and "track_history" not in ex
    assert ex["name"][r[U1]] == "TRUCK_11111111" and ex["name"][r[U2]] is None
    # written and read again, the attributes come back
    out = tmp_path / "out.json"
    write_openlabel(rec, out, per_frame=False)
    again = read_openlabel(out).recording
    for name in ("sub_type", "occlusion_level", "has_flashing_lights", "attr_x"):
        assert again.extras[name].tolist() == ex[name].tolist(), name
    # a missing name is written as <TYPE>_<first 8 of the uid>
    assert again.extras["name"].tolist() == ["TRUCK_11111111", "CAR_22222222"]
    np.testing.assert_array_equal(again.extras["speed"], ex["speed"])
    np.testing.assert_array_equal(again.score, rec.score)
    np.testing.assert_array_equal(again.vx, rec.vx)
    np.testing.assert_array_equal(again.extras["vz"], ex["vz"])


# ---------------------------------------------------------------------------- bad input
GOOD_FRAME = {"0": frame({U1: obj()}, timestamp=1.0)}


def bad_cuboid(val):
    return doc({"7": frame({U1: {"object_data": {"type": "CAR", "cuboid": {"val": val}}}}, 1.0)})


@pytest.mark.parametrize(
    ("content", "fragments"),
    [
        (b"{not json", ["not valid JSON"]),
        (b"", ["empty file"]),
        (b'{"frames": {}}', ["field 'openlabel'", "not an OpenLABEL file"]),
        (b'{"openlabel": []}', ["field 'openlabel'", "JSON object"]),
        (b'{"openlabel": {"metadata": {}}}', ["field 'openlabel.frames'", "no frames"]),
        (b'{"openlabel": {"frames": {}}}', ["field 'openlabel.frames'", "no frames"]),
        (
            orjson.dumps(bad_cuboid([1, 2, 3, 0, 0, 0, 1, 4, 2])),
            ["field 'object_data.cuboid.val'", "frame '7'", U1, "expected 10 numbers", "got 9"],
        ),
        (
            orjson.dumps(bad_cuboid([1, "2", 3, 0, 0, 0, 1, 4, 2, 1])),
            ["field 'object_data.cuboid.val'", "frame '7'", "value 1 is not a finite number"],
        ),
        (
            orjson.dumps(bad_cuboid([1, 2, 3, 0, 0, 0, 1, 4, 0, 1])),
            ["field 'object_data.cuboid.val'", "frame '7'", "must be positive"],
        ),
        (
            orjson.dumps(bad_cuboid([1, 2, 3, 0, 0, 0, 0, 4, 2, 1])),
            ["field 'object_data.cuboid.val'", "zero quaternion"],
        ),
        (
            orjson.dumps(bad_cuboid("1 2 3")),
            ["field 'object_data.cuboid.val'", "got str"],
        ),
        (
            orjson.dumps(doc({"5": frame({U1: obj(cls="SPACESHIP")}, 1.0)})),
            ["field 'object_data.type'", "frame '5'", U1, "unknown class 'SPACESHIP'"],
        ),
        (
            orjson.dumps(doc({"5": frame({U1: {"object_data": {"cuboid": cuboid()}}}, 1.0)})),
            ["field 'object_data.type'", "frame '5'", "missing class"],
        ),
        (
            orjson.dumps(doc({"5": frame({U1: obj()}, "soon")})),
            ["field 'frame_properties.timestamp'", "frame '5'", "not a number: 'soon'"],
        ),
        (
            orjson.dumps(doc({"5": frame({U1: obj(bbox=[{"val": [1, 2]}])}, 1.0)})),
            ["field 'object_data.bbox.val'", "frame '5'", "expected 4 numbers"],
        ),
        (
            orjson.dumps(doc(GOOD_FRAME, coordinate_systems={"a": {"pose_wrt_parent": {}}})),
            ["field 'coordinate_systems.a.pose_wrt_parent'"],
        ),
        (
            orjson.dumps(
                doc(
                    GOOD_FRAME,
                    streams={
                        "cam": {"stream_properties": {"intrinsics_pinhole": {"width_px": 10}}}
                    },
                )
            ),
            ["field 'streams.cam.stream_properties.intrinsics_pinhole'", "camera_matrix_3x4"],
        ),
    ],
)
def test_bad_input_names_file_field_and_frame(tmp_path, content, fragments):
    path = tmp_path / "bad.json"
    path.write_bytes(content)
    with pytest.raises(InputError) as err:
        read_openlabel(path)
    msg = str(err.value)
    assert "\n" not in msg
    assert msg.startswith(str(path))
    for fragment in fragments:
        assert fragment in msg, (fragment, msg)


def test_bad_folders(tmp_path):
    with pytest.raises(InputError, match=r"folder holds no OpenLABEL \.json files"):
        read_openlabel(tmp_path)
    with pytest.raises(InputError, match="no such file"):
        read_openlabel(tmp_path / "missing.json")
    dump(tmp_path / "1_000000000_s.json", doc(GOOD_FRAME))
    (tmp_path / "2_000000000_s.json").write_text("[1, 2")
    with pytest.raises(InputError) as err:
        read_openlabel(tmp_path)
    assert str(tmp_path / "2_000000000_s.json") in str(err.value)


def test_same_track_twice_at_one_time_is_an_error(tmp_path):
    # two files whose exact times differ by 1 ns but fall on the same float64 second
    dump(tmp_path / "1646667310_000000001_s.json", doc({"0": frame({U1: obj()})}))
    dump(tmp_path / "1646667310_000000002_s.json", doc({"0": frame({U1: obj()})}))
    with pytest.raises(InputError, match="duplicate") as err:
        read_openlabel(tmp_path)
    msg = str(err.value)
    assert "1646667310_00000000" in msg and "frame '0'" in msg and U1 in msg


def test_cli_convert_bad_openlabel_exits_2(cli, tmp_path):
    path = tmp_path / "BAD.json"
    path.write_bytes(orjson.dumps(bad_cuboid([1, 2, 3])))
    out = tmp_path / "out.csv"
    res = cli("convert", path, out)
    assert res.exit_code == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert str(path) in lines[0] and "object_data.cuboid.val" in lines[0]
    assert "frame '7'" in lines[0]
    assert "Traceback" not in res.output
    assert not out.exists()


def test_cli_convert_openlabel_to_table_and_back(cli, tmp_path, real):
    table = tmp_path / "tracks.csv"
    res = cli("convert", real, table)
    assert res.exit_code == 0, res.output
    from roadwatch.io.table import read_table

    rec = read_table(table)
    first = read_openlabel(real).recording
    assert rec.track_names.tolist() == first.track_names.tolist()
    np.testing.assert_array_equal(rec.x, first.x)
    np.testing.assert_array_equal(rec.yaw, first.yaw)
    outdir = tmp_path / "labels"
    res = cli("convert", table, f"{outdir}/")
    assert res.exit_code == 0, res.output
    assert [p.name for p in outdir.iterdir()] == [real.name]  # exact ns and sensor from the table
    again = read_openlabel(outdir).recording
    np.testing.assert_array_equal(again.timestamp, first.timestamp)
    np.testing.assert_array_equal(again.z, first.z)
    np.testing.assert_allclose(again.yaw, first.yaw, rtol=0, atol=1e-15)
    assert again.class_name.tolist() == first.class_name.tolist()


# ---------------------------------------------------------------------------- writer
def small_recording(**extras) -> Recording:
    """Two tracks over frames 0..9 at 100.0 + 0.1 k s; 'car_7' is no valid OpenLABEL uid."""
    k = np.arange(10)
    t = np.concatenate([100.0 + 0.1 * k, 100.0 + 0.1 * k])
    tid = np.array(["car_7"] * 10 + ["12"] * 10, dtype=object)
    return Recording.from_columns(
        t,
        tid,
        np.concatenate([2.0 * k, 50.0 - k]),
        np.concatenate([np.zeros(10), np.full(10, 3.5)]),
        classes=np.array(["CAR"] * 10 + ["TRUCK"] * 10, dtype=object),
        frame=np.concatenate([k, k]),
        yaw=np.concatenate([np.zeros(10), np.full(10, math.pi)]),
        extras=extras,
    )


EVENTS = [
    Event(
        type="accident",
        track_ids=("car_7", "12"),
        start_time=100.25,
        end_time=100.55,
        x=5.0,
        y=1.75,
        detected_time=100.6,
        confidence=0.9,
        lane_id="2",
        sources=("rules",),
        details={"ttc_s": 0.5},
    ),
    Event(
        type="standing_vehicle",
        track_ids=("12",),
        start_time=99.0,
        end_time=200.0,
        x=45.0,
        y=3.5,
        status="candidate",
    ),
]


def test_events_written_with_frame_intervals_multi_frame(tmp_path):
    rec = small_recording()
    out = tmp_path / "all.json"
    write_openlabel(rec, out, per_frame=False, events=EVENTS)
    ol = orjson.loads(out.read_bytes())["openlabel"]
    # accident: 100.25 s lies in frame 2 (100.2 s), 100.55 s in frame 5 (100.5 s)
    assert ol["actions"]["0"]["frame_intervals"] == [{"frame_start": 2, "frame_end": 5}]
    assert ol["events"]["0"]["frame_intervals"] == [{"frame_start": 2, "frame_end": 2}]
    assert ol["actions"]["0"]["type"] == ol["events"]["0"]["type"] == "accident"
    # standing vehicle: starts before the first frame, ends after the last
    assert ol["actions"]["1"]["frame_intervals"] == [{"frame_start": 0, "frame_end": 9}]
    num = {d["name"]: d["val"] for d in ol["actions"]["0"]["action_data"]["num"]}
    text = {d["name"]: d["val"] for d in ol["actions"]["0"]["action_data"]["text"]}
    assert num["confidence"] == 0.9 and num["start_time"] == 100.25
    assert text["status"] == "confirmed" and text["lane_id"] == "2"
    rel = ol["relations"]["0"]
    assert rel["type"] == "involves"
    assert {"type": "action", "uid": "0"} in rel["rdf_subjects"]
    uids = [o["uid"] for o in rel["rdf_objects"]]
    assert uids[1] == "12" and len(uids[0]) == 36  # car_7 got a UUID
    assert ol["objects"][uids[0]]["type"] == "CAR"
    assert ol["frames"]["2"]["events"] == {"0": {}}
    assert set(ol["frames"]["3"]["actions"]) == {"0", "1"}
    assert set(ol["frames"]["7"]["actions"]) == {"1"}
    assert "events" not in ol["frames"]["3"]
    assert ol["frame_intervals"] == [{"frame_start": 0, "frame_end": 9}]
    back = read_openlabel(out)
    assert list(back.events) == EVENTS
    assert back.events[0].details == {"ttc_s": 0.5}


def test_events_written_per_frame_and_read_back(tmp_path):
    rec = small_recording()
    out = tmp_path / "seq"
    write_openlabel(rec, out, events=EVENTS, sensor="s040_camera_basler_north_16mm")
    files = sorted(out.iterdir())
    assert len(files) == 10
    for f in files:
        ol = orjson.loads(f.read_bytes())["openlabel"]
        (key,) = ol["frames"]
        expected = {"1"} | ({"0"} if 2 <= int(key) <= 5 else set())
        assert set(ol["actions"]) == expected, key
    back = read_openlabel(out)
    assert list(back.events) == EVENTS
    assert back.recording.track_names.tolist() == ["12", "car_7"]


def test_writer_track_ids_names_and_defaults(tmp_path):
    rec = small_recording()
    out = tmp_path / "seq"
    write_openlabel(rec, out)
    names = sorted(p.name for p in out.iterdir())
    # 100.1 s is 100.099999999999994315658... in float64: the name rounds to whole ns
    assert names[0] == "100_000000000_roadwatch.json"
    assert names[1] == "100_100000000_roadwatch.json"
    back = read_openlabel(out).recording
    assert back.track_names.tolist() == rec.track_names.tolist()
    np.testing.assert_array_equal(back.timestamp, rec.timestamp)
    np.testing.assert_array_equal(back.frame, rec.frame)
    np.testing.assert_array_equal(back.x, rec.x)
    np.testing.assert_allclose(back.yaw, rec.yaw, rtol=0, atol=1e-15)
    # z was not given: boxes stand on z = 0, centre at height / 2
    np.testing.assert_array_equal(back.z, rec.height / 2)
    doc0 = orjson.loads((out / names[0]).read_bytes())["openlabel"]["frames"]["0"]["objects"]
    truck = doc0["12"]["object_data"]
    assert truck["name"] == "TRUCK_12" and truck["type"] == "TRUCK"
    q = truck["cuboid"]["val"][3:7]
    assert q == pytest.approx([0.0, 0.0, 1.0, 0.0], abs=1e-15)  # yaw pi: qz = sin(pi/2)


def test_multi_frame_keeps_exact_ns(tmp_path):
    ns = np.array([1646667310 * 10**9 + k for k in (1, 500_000_001)], dtype=np.int64)
    rec = Recording.from_columns(
        np.array([1646667310.0, 1646667310.5]),
        np.array([U1, U1], dtype=object),
        np.array([1.0, 2.0]),
        np.array([0.0, 0.0]),
        frame=np.array([0, 1]),
        extras={"timestamp_ns": ns},
    )
    out = tmp_path / "m.json"
    write_openlabel(rec, out, per_frame=False)
    back = read_openlabel(out)
    assert back.frame_time_ns.tolist() == ns.tolist()
    assert back.recording.extras["timestamp_ns"].tolist() == ns.tolist()


def test_writer_refuses_same_time_frames_and_leaves_nothing(tmp_path):
    rec = Recording.from_columns(
        np.array([1.0, 1.0]),
        np.array(["a", "b"], dtype=object),
        np.array([0.0, 1.0]),
        np.array([0.0, 0.0]),
        frame=np.array([0, 1]),
    )
    with pytest.raises(InputError, match="same time"):
        write_openlabel(rec, tmp_path / "seq")
    assert list(tmp_path.iterdir()) == []


def test_writer_replaces_its_folder_but_not_a_foreign_one(tmp_path):
    out = tmp_path / "seq"
    out.mkdir()
    (out / "0_000000000_old.json").write_text("{}")
    write_openlabel(small_recording(), out)
    assert len(list(out.iterdir())) == 10 and not (out / "0_000000000_old.json").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["seq"]  # no temporary leftovers
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep")
    with pytest.raises(InputError, match="holds other files"):
        write_openlabel(small_recording(), foreign)
    assert [p.name for p in foreign.iterdir()] == ["notes.txt"]


def test_cli_convert_openlabel_folder_to_one_file_keeps_calibration(cli, tmp_path, real):
    out = tmp_path / "merged.json"
    res = cli("convert", real, out)
    assert res.exit_code == 0, res.output
    ol = orjson.loads(out.read_bytes())["openlabel"]
    assert set(ol["streams"]) == {"s110_camera_basler_south1_8mm", "s110_camera_basler_south2_8mm"}
    assert ol["frames"]["0"]["frame_properties"]["weather_type"] == "SUNNY"
    back = read_openlabel(out)
    first = read_openlabel(real)
    for name, cam in first.cameras.items():
        np.testing.assert_array_equal(back.cameras[name].matrix, cam.matrix)
    np.testing.assert_array_equal(back.recording.x, first.recording.x)


def test_plain_openlabel_layout_and_quaternion_pose(tmp_path):
    """type/name from top-level objects; a pose given as quaternion + translation."""
    s = math.sqrt(0.5)
    content = doc(
        {"0": frame({U1: {"object_data": {"cuboid": cuboid()}}}, timestamp="12.000000001")},
        objects={U1: {"name": "ego", "type": "van"}},
        coordinate_systems={
            "map": {"type": "scene_cs", "parent": "", "children": ["lidar"]},
            "lidar": {
                "type": "sensor_cs",
                "parent": "map",
                "children": [],
                "pose_wrt_parent": {"quaternion": [0, 0, s, s], "translation": [1, 2, 3]},
            },
        },
    )
    data = read_openlabel(dump(tmp_path / "plain.json", content))
    rec = data.recording
    assert rec.class_name.tolist() == ["VAN"] and rec.extras["name"].tolist() == ["ego"]
    assert rec.extras["timestamp_ns"].tolist() == [12_000_000_001]  # decimal string, exact
    pose = data.coordinate_systems["lidar"].pose
    np.testing.assert_allclose(pose[:3, :3], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)
    assert pose[:3, 3].tolist() == [1, 2, 3]


@pytest.mark.parametrize("per_frame", [True, False])
def test_random_recording_round_trips_exactly(tmp_path, per_frame):
    rng = np.random.default_rng(7)
    n_tracks, n_frames = 6, 25
    k = np.tile(np.arange(n_frames), n_tracks)
    keep = rng.random(k.size) < 0.8  # tracks appear and vanish
    track = np.repeat(np.arange(n_tracks), n_frames)[keep]
    k = k[keep]
    n = k.size
    ns = 1_700_000_000 * 10**9 + k * 40_000_017  # 25 Hz with an odd ns step
    rec = Recording.from_columns(
        np.array([float(f"{t // 10**9}.{t % 10**9:09d}") for t in ns]),
        np.array([f"t{i}" for i in track], dtype=object),
        rng.normal(0, 100, n),
        rng.normal(0, 100, n),
        classes=np.array(["CAR", "BUS", "PEDESTRIAN", "VAN", "BICYCLE", "TRUCK"])[track],
        frame=k + 100,
        z=rng.normal(1, 0.2, n),
        yaw=rng.uniform(-math.pi, math.pi, n),
        length=rng.uniform(1, 15, n),
        width=rng.uniform(0.5, 3, n),
        height=rng.uniform(1, 4, n),
        score=rng.uniform(0, 1, n),
        extras={"timestamp_ns": ns.astype(np.int64), "speed": rng.uniform(0, 40, n)},
    )
    out = tmp_path / ("seq" if per_frame else "all.json")
    write_openlabel(rec, out, per_frame=per_frame)
    back = read_openlabel(out).recording
    assert back.track_names.tolist() == rec.track_names.tolist()
    for col in ("timestamp", "frame", "cls", "x", "y", "z", "length", "width", "height", "score"):
        np.testing.assert_array_equal(getattr(back, col), getattr(rec, col), err_msg=col)
    np.testing.assert_array_equal(back.extras["timestamp_ns"], rec.extras["timestamp_ns"])
    np.testing.assert_array_equal(back.extras["speed"], rec.extras["speed"])
    dyaw = np.angle(np.exp(1j * (back.yaw - rec.yaw)))
    assert np.abs(dyaw).max() < 1e-15 * 4


def test_cli_convert_frame_rate_and_z_is_bottom(cli, tmp_path):
    path = dump(
        tmp_path / "merged.json",
        doc({"0": frame({U1: obj(z=0.0, height=2.0)}), "1": frame({U1: obj(z=0.0, height=2.0)})}),
    )
    out = tmp_path / "t.csv"
    res = cli("convert", path, out)
    assert res.exit_code == 2 and "--frame-rate" in res.stderr
    res = cli("convert", path, out, "--frame-rate", "20", "--z-is-bottom")
    assert res.exit_code == 0, res.output
    from roadwatch.io.table import read_table

    rec = read_table(out)
    assert rec.timestamp.tolist() == [0.0, 0.05]
    assert rec.z.tolist() == [1.0, 1.0]
