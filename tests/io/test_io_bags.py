"""ROS bag readers and writer: round trips, mappings, stored definitions, topics, time, bad bags."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from roadwatch.errors import InputError
from roadwatch.io import bags
from roadwatch.io.bag_mapping import FUSED_MAPPING, BagMapping, load_mapping
from roadwatch.io.bags import list_topics, read_bag, read_bag_full, write_bag
from roadwatch.io.inputs import read_recording
from roadwatch.io.rosdecode import ChunkDecoder
from roadwatch.io.table import read_table, write_table
from roadwatch.recording import Recording

FORMATS = [
    ("ros1", "rec.bag"),
    ("ros2-sqlite3", "rec_sqlite"),
    ("ros2-mcap", "rec_mcap"),
    ("mcap", "rec.mcap"),
]


def _recording(t0: float = 1_700_000_000.0, n_frames: int = 12) -> Recording:
    """Three tracks at 25 Hz; track 'c' leaves after 6 frames; timestamps are whole ns."""
    ts, tid, x, y, cls = [], [], [], [], []
    for k in range(n_frames):
        for j, name in enumerate(("a", "b", "c")):
            if name == "c" and k >= 6:
                continue
            ts.append(t0 + k / 25)
            tid.append(name)
            x.append(10.0 * j + 1.25 * k)
            y.append(-3.75 * j)
            cls.append(("car", "Truck", "emergency vehicle")[j])
    n = len(ts)
    rng = np.random.default_rng(7)
    vx = np.full(n, 31.25)
    vx[::4] = np.nan
    return Recording.from_columns(
        np.array(ts),
        np.array(tid),
        np.array(x),
        np.array(y),
        classes=np.array(cls),
        z=np.where(np.arange(n) % 3 == 0, np.nan, 0.5),
        yaw=rng.uniform(-np.pi, np.pi, n),
        vx=vx,
        vy=np.zeros(n),
        score=rng.uniform(0, 1, n),
        length=np.full(n, 4.25),
    )


@pytest.mark.parametrize(("fmt", "name"), FORMATS)
def test_round_trip_roadwatch_layout_is_exact(tmp_path: Path, fmt: str, name: str) -> None:
    table = write_table(_recording(), tmp_path / "in.csv")
    rec = read_table(table)
    out = write_bag(rec, tmp_path / name, format=fmt)
    back = read_recording(out)
    assert back.to_arrow().equals(rec.to_arrow())
    assert write_table(back, tmp_path / "back.csv").read_bytes() == table.read_bytes()
    (tmp_path / "in.csv").unlink()
    (tmp_path / "back.csv").unlink()
    # by hand: 12 frames of a, b and 6 of c; 25 Hz measured from the stamps
    assert back.n_rows == 12 + 12 + 6
    assert back.n_frames == 12
    assert back.frame_rate().rate_hz == pytest.approx(25.0, rel=1e-5)
    assert list(back.track_names) == ["a", "b", "c"]
    row = back.track_slice(1).start + 3  # track b, frame 3
    assert back.x[row] == 10.0 + 3 * 1.25
    assert back.class_name[row] == "TRUCK"
    assert back.timestamp[row] == 1_700_000_000.0 + 3 / 25
    topics = list_topics(out)
    assert [(t.name, t.msgtype, t.count, t.layout) for t in topics] == [
        ("/roadwatch/objects", "roadwatch_msgs/msg/TrackedObjectArray", 12, "roadwatch")
    ]
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


@pytest.mark.parametrize(("fmt", "name"), FORMATS)
def test_fused_layout_read_through_mapping(tmp_path: Path, fmt: str, name: str) -> None:
    rec = _recording(t0=0.0)
    # numeric ids survive the fused layout; string ids are renumbered
    renamed = Recording.from_columns(
        rec.timestamp,
        np.array(["17", "4", "900"])[rec.track],
        rec.x,
        rec.y,
        classes=rec.class_name,
        z=rec.z,
        vx=rec.vx,
        vy=rec.vy,
        length=rec.length,
    )
    out = write_bag(renamed, tmp_path / name, format=fmt, layout="fused", topic="/fusion/objects")
    back = read_bag(out)
    assert list_topics(out)[0].msgtype == "fusion_msgs/msg/FusedObjectList"
    assert sorted(back.track_names) == ["17", "4", "900"]
    want = renamed.to_arrow()
    got = back.to_arrow()
    for col in ("timestamp", "frame", "track_id", "class", "x", "y", "z", "vx", "vy", "length"):
        assert got.column(col).equals(want.column(col)), col
    # 'emergency vehicle' is class id 8 in TUMTraf order; read back by the fused class table
    assert set(back.class_name[back.track_names[back.track] == "900"]) == {"EMERGENCY_VEHICLE"}
    # the same through a TOML mapping file equal to the built-in one
    toml = tmp_path / "fused.toml"
    lines = ['objects = "object_list"', 'stamp = "header.stamp"', "[fields]"]
    lines += [f'{k} = "{v}"' for k, v in FUSED_MAPPING.fields.items()]
    lines += ["[classes]", '0 = "CAR"', '1 = "TRUCK"', '8 = "EMERGENCY_VEHICLE"']
    toml.write_text("\n".join(lines) + "\n")
    via_toml = read_bag(out, topic="/fusion/objects", mapping=toml)
    assert via_toml.to_arrow().equals(got)


def test_fused_layout_renumbers_string_ids(tmp_path: Path) -> None:
    rec = _recording(t0=0.0)
    back = read_bag(write_bag(rec, tmp_path / "f.bag", layout="fused"))
    assert list(back.track_names) == ["0", "1", "2"]
    assert np.array_equal(back.x, rec.x)


# ----------------------------------------------------------------------------- user types
USER_MSGS = {
    "my_msgs/msg/Pose": "float64 px\nfloat64 py\nint16 q\n",
    "my_msgs/msg/Blob": (
        "int8 flag\nstring label\nfloat32 conf\nmy_msgs/Pose pose\nstring[] tags\n"
        "float64[2] vel\nuint16 track\n"
    ),
    "my_msgs/msg/BlobList": (
        "std_msgs/Header header\nfloat32[] junk\nuint8 mode\nmy_msgs/Blob[] blobs\nstring trailer\n"
    ),
}
USER_MAPPING = {
    "objects": "blobs",
    "fields": {
        "track_id": "track",
        "class": "label",
        "x": "pose.px",
        "y": "pose.py",
        "vx": "vel[0]",
        "vy": "vel[1]",
        "score": "conf",
    },
    "classes": {"car": "CAR", "lorry": "TRUCK"},
}


def _user_store(ros_version: int):
    store = get_typestore(Stores.ROS1_NOETIC if ros_version == 1 else Stores.ROS2_HUMBLE)
    for name, text in USER_MSGS.items():
        store.register(get_types_from_msg(text, name))
    return store


def _user_messages(store, ros_version: int, n_msgs: int = 7):
    """Ragged messages (0..3 objects, odd-length strings) and the rows they should give."""
    T = store.types
    rows = []
    msgs = []
    for k in range(n_msgs):
        blobs = []
        for j in range(k % 4):
            track = 3 * j + 1
            label = "car" if j % 2 == 0 else "lorry"
            conf = np.float32(0.1 * (j + 1))
            px, py = 2.5 * k + j, -1.5 * j
            blobs.append(
                T["my_msgs/msg/Blob"](
                    flag=j - 1,
                    label=label,
                    conf=float(conf),
                    pose=T["my_msgs/msg/Pose"](px=px, py=py, q=-j),
                    tags=["x" * (k + j)] * (j + 1),
                    vel=np.array([20.0 + k, 0.5 * j]),
                    track=track,
                )
            )
            rows.append(
                (
                    (5_000_000_000 + k * 100_000_000) / 1e9,
                    str(track),
                    label,
                    px,
                    py,
                    20.0 + k,
                    0.5 * j,
                    float(conf),
                )
            )
        stamp = T["builtin_interfaces/msg/Time"](sec=5 + k // 10, nanosec=(k % 10) * 100_000_000)
        header = (
            T["std_msgs/msg/Header"](seq=k, stamp=stamp, frame_id="m")
            if ros_version == 1
            else T["std_msgs/msg/Header"](stamp=stamp, frame_id="m")
        )
        msgs.append(
            T["my_msgs/msg/BlobList"](
                header=header,
                junk=np.arange(k, dtype=np.float32),
                mode=k,
                blobs=blobs,
                trailer="end" * k,
            )
        )
    return msgs, rows


def _write_raw(path: Path, fmt: str, topics: dict[str, tuple[str, list, object]]) -> Path:
    """Write already-built messages with rosbags itself (independent of roadwatch's writer)."""
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Writer2

    if fmt == "ros1":
        writer = Writer1(path)
    else:
        plugin = StoragePlugin.MCAP if fmt == "ros2-mcap" else StoragePlugin.SQLITE3
        writer = Writer2(path, version=9, storage_plugin=plugin)
    with writer:
        for topic, (msgtype, msgs, store) in topics.items():
            conn = writer.add_connection(topic, msgtype, typestore=store)
            for k, m in enumerate(msgs):
                raw = (
                    m
                    if isinstance(m, bytes | memoryview)
                    else (
                        store.serialize_ros1(m, msgtype)
                        if fmt == "ros1"
                        else store.serialize_cdr(m, msgtype)
                    )
                )
                writer.write(conn, 1_000 + k, raw)
    return path


@pytest.mark.parametrize("fmt", ["ros1", "ros2-mcap", "ros2-sqlite3"])
def test_user_type_from_stored_definitions(tmp_path: Path, fmt: str) -> None:
    ros = 1 if fmt == "ros1" else 2
    store = _user_store(ros)
    msgs, rows = _user_messages(store, ros)
    path = _write_raw(
        tmp_path / ("u.bag" if ros == 1 else "u"),
        fmt,
        {"/blobs": ("my_msgs/msg/BlobList", msgs, store)},
    )
    rec = read_bag(path, mapping=USER_MAPPING)
    got = sorted(
        zip(
            rec.timestamp.tolist(),
            rec.track_id.tolist(),
            rec.class_name.tolist(),
            rec.x.tolist(),
            rec.y.tolist(),
            rec.vx.tolist(),
            rec.vy.tolist(),
            rec.score.tolist(),
            strict=True,
        )
    )
    want = sorted(
        (t, tid, {"car": "CAR", "lorry": "TRUCK"}[c], x, y, vx, vy, s)
        for t, tid, c, x, y, vx, vy, s in rows
    )
    assert len(got) == len(rows) == 0 + 1 + 2 + 3 + 0 + 1 + 2
    assert got == want
    # message 0 and 4 hold no objects, yet count as frames: times 5.0 .. 5.6 s, frames 0..6
    assert sorted(set(rec.frame.tolist())) == [1, 2, 3, 5, 6]


@pytest.mark.parametrize("ros", [1, 2])
def test_vectorised_decoder_matches_rosbags(ros: int) -> None:
    store = _user_store(ros)
    msgs, _ = _user_messages(store, ros, n_msgs=9)
    ser = store.serialize_ros1 if ros == 1 else store.serialize_cdr
    raws = [bytes(ser(m, "my_msgs/msg/BlobList")) for m in msgs]
    paths = {
        "conf": ("conf",),
        "q": ("pose", "q"),
        "flag": ("flag",),
        "label": ("label",),
        "v1": ("vel", 1),
    }
    dec = ChunkDecoder(
        store.fielddefs,
        "my_msgs/msg/BlobList",
        cdr=ros == 2,
        objects=("blobs",),
        object_fields=paths,
        message_fields={"stamp": ("header", "stamp"), "mode": ("mode",)},
    )
    out = dec.decode(raws)
    objs = [b for m in msgs for b in m.blobs]
    assert out.counts.tolist() == [len(m.blobs) for m in msgs]
    assert out.objects["conf"].tolist() == [np.float32(b.conf) for b in objs]
    assert out.objects["q"].tolist() == [b.pose.q for b in objs]
    assert out.objects["flag"].tolist() == [b.flag for b in objs]
    assert out.objects["label"].to_pylist() == [b.label for b in objs]
    assert out.objects["v1"].tolist() == [b.vel[1] for b in objs]
    assert out.message["mode"].tolist() == [m.mode for m in msgs]
    assert out.message["stamp.nanosec"].tolist() == [m.header.stamp.nanosec for m in msgs]


def test_mapping_that_does_not_fit_the_type(tmp_path: Path) -> None:
    rec = _recording()
    out = write_bag(rec, tmp_path / "r.bag")
    bad = {"objects": "objects", "fields": {"track_id": "id", "x": "position.x", "y": "nothere"}}
    with pytest.raises(InputError, match="no field 'nothere'") as err:
        read_bag(out, mapping=bad)
    assert str(err.value).startswith(str(out))
    with pytest.raises(ValueError, match="required"):
        BagMapping(fields={"x": "a", "y": "b"})


def test_unknown_class_id(tmp_path: Path) -> None:
    rec = _recording(t0=0.0)
    out = write_bag(rec, tmp_path / "f.bag", layout="fused")
    few = {
        "objects": "object_list",
        "fields": dict(FUSED_MAPPING.fields),
        "classes": {"0": "CAR", "1": "TRUCK"},
    }
    with pytest.raises(InputError, match="unknown class 8") as err:
        read_bag(out, mapping=few)
    assert err.value.row == 1  # the first message already holds the emergency vehicle
    other = read_bag(out, mapping={**few, "unknown_class": "other"})
    assert set(other.class_name[other.track_names[other.track] == "2"]) == {"OTHER"}


# ----------------------------------------------------------------------------- topics, time
def test_topic_choice(tmp_path: Path) -> None:
    store = bags.rosmsg.typestore(1)
    rec = _recording()
    one = tmp_path / "one.bag"
    write_bag(rec, one)
    from rosbags.rosbag1 import Reader

    with Reader(one) as r:
        raws = [bytes(raw) for _, _, raw in r.messages()]
    two = _write_raw(
        tmp_path / "two.bag",
        "ros1",
        {
            "/left/objects": ("roadwatch_msgs/msg/TrackedObjectArray", raws, store),
            "/right/objects": ("roadwatch_msgs/msg/TrackedObjectArray", raws[:5], store),
        },
    )
    with pytest.raises(InputError) as err:
        read_bag(two)
    msg = str(err.value)
    assert "ambiguous" in msg
    assert "/left/objects (roadwatch_msgs/msg/TrackedObjectArray, 12 messages)" in msg
    assert "/right/objects (roadwatch_msgs/msg/TrackedObjectArray, 5 messages)" in msg
    assert "\n" not in msg
    assert read_bag(two, topic="/right/objects").n_frames == 5
    with pytest.raises(InputError, match=r"no topic '/nope' \(topics: /left/objects"):
        read_bag(two, topic="/nope")


def test_zero_stamps_fall_back_to_receive_time(tmp_path: Path) -> None:
    store = bags.rosmsg.typestore(2)
    T = store.types
    msgs = []
    for k in range(5):
        obj = T["roadwatch_msgs/msg/TrackedObject"](
            id="v",
            classification="CAR",
            position=T["geometry_msgs/msg/Point"](x=float(k), y=0.0, z=0.0),
            velocity=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
            yaw=0.0,
            size=T["geometry_msgs/msg/Vector3"](x=0.0, y=-1.0, z=1.5),
            score=1.0,
        )
        stamp = T["builtin_interfaces/msg/Time"](sec=0, nanosec=0)
        msgs.append(
            T["roadwatch_msgs/msg/TrackedObjectArray"](
                header=T["std_msgs/msg/Header"](stamp=stamp, frame_id=""), objects=[obj]
            )
        )
    path = _write_raw(
        tmp_path / "z", "ros2-mcap", {"/o": ("roadwatch_msgs/msg/TrackedObjectArray", msgs, store)}
    )
    got = read_bag_full(path)
    assert got.clock == "receive"
    assert got.clock_text() == "the bag's receive time (header.stamp is zero in every message)"
    rec = got.recording
    # receive times 1000 + k ns
    assert rec.timestamp.tolist() == [(1_000 + k) / 1e9 for k in range(5)]
    # sizes <= 0 are "not given": class defaults (CAR 4.5 x 1.8), the given height stays
    assert rec.length[0] == 4.5 and rec.width[0] == 1.8 and rec.height[0] == 1.5


def _one_car_per_frame(stamps: list[float]) -> list[tuple[float, list[dict]]]:
    return [(t, [{"id": "c", "x": float(k), "y": 0.0}]) for k, t in enumerate(stamps)]


@pytest.mark.parametrize(
    ("stamps", "clock", "want"),
    [
        # a relative clock from exactly 0.0 s: the message stamps, not the receive clock
        ([0.0, 0.04, 0.08, 0.12], "stamp", [0.0, 0.04, 0.08, 0.12]),
        # a zero in the middle is a time like any other
        ([-0.04, 0.0, 0.04], "stamp", [-0.04, 0.0, 0.04]),
        # never set (all zero): the receive times, UNIX_NS + k ms
        ([0.0, 0.0, 0.0], "receive", [1_700_000_000.0, 1_700_000_000.001, 1_700_000_000.002]),
    ],
)
def test_float_stamps_from_zero_stay_on_the_message_clock(
    tmp_path: Path, custom_bag, stamps: list[float], clock: str, want: list[float]
) -> None:
    path = custom_bag.write(tmp_path / "b", _one_car_per_frame(stamps))
    got = read_bag_full(path, mapping=custom_bag.mapping)
    assert got.clock == clock
    assert got.recording.timestamp.tolist() == want
    assert got.recording.x.tolist() == [float(k) for k in range(len(stamps))]
    text = got.clock_text()
    assert text == (
        "message stamps (t)"
        if clock == "stamp"
        else "the bag's receive time (t is zero in every message)"
    )


def test_nan_float_stamp_is_bad_input(tmp_path: Path, custom_bag) -> None:
    path = custom_bag.write(tmp_path / "b", _one_car_per_frame([0.0, float("nan"), 0.08]))
    with pytest.raises(InputError, match=r"field 't', row 2: stamp on /sim/frames is not a finite"):
        read_bag(path, mapping=custom_bag.mapping)


def test_time_stamp_from_zero_stays_on_the_message_clock(tmp_path: Path) -> None:
    """A header stamp of 0 s 0 ns on the first frame only (a simulator's clock) is kept."""
    rec = _recording(t0=0.0)
    back = read_bag_full(write_bag(rec, tmp_path / "r.bag"))
    assert back.clock == "stamp" and back.stamp_field == "header.stamp"
    assert back.recording.timestamp.min() == 0.0
    assert np.array_equal(np.unique(back.recording.timestamp), np.arange(12) / 25)


def test_receive_time_by_mapping(tmp_path: Path) -> None:
    out = write_bag(_recording(), tmp_path / "r.bag")
    from roadwatch.io.bag_mapping import ROADWATCH_MAPPING

    m = BagMapping(
        fields=dict(ROADWATCH_MAPPING.fields), stamp="receive", msgtype=ROADWATCH_MAPPING.msgtype
    )
    got = read_bag_full(out, mapping=m)
    assert got.clock == "receive" and got.stamp_field is None
    assert got.clock_text() == "the bag's receive time (the mapping reads no message stamp)"
    rec = got.recording
    assert rec.timestamp[0] == 1_700_000_000.0  # the writer uses the stamp as receive time
    assert load_mapping("fused") is FUSED_MAPPING


def test_reading_in_small_chunks_gives_the_same(tmp_path: Path) -> None:
    out = write_bag(_recording(), tmp_path / "r.mcap", format="mcap")
    assert read_bag(out, chunk_messages=5).to_arrow().equals(read_bag(out).to_arrow())


# ----------------------------------------------------------------------------- bad bags
def _truncate(path: Path, keep: float) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])


@pytest.mark.parametrize(
    ("fmt", "name", "damage", "match"),
    [
        ("ros1", "t.bag", "half", "not a readable ROS1 bag"),
        ("ros1", "t.bag", "header", "not a readable ROS1 bag"),
        ("mcap", "t.mcap", "half", "not a readable MCAP file"),
        ("ros2-sqlite3", "t_dir", "db", "not a readable ROS2 bag"),
        ("ros2-mcap", "t_dir", "yaml", "not a readable ROS2 bag"),
        ("ros1", "t.bag", "empty", "empty file"),
    ],
)
def test_corrupt_or_truncated_bag(
    tmp_path: Path, fmt: str, name: str, damage: str, match: str
) -> None:
    path = write_bag(_recording(), tmp_path / name, format=fmt)
    if damage == "half":
        _truncate(path, 0.5)
    elif damage == "header":
        path.write_bytes(path.read_bytes()[:13] + b"\xff" * 64)
    elif damage == "empty":
        path.write_bytes(b"")
    elif damage == "db":
        db = next(path.glob("*.db3"))
        db.write_bytes(b"garbage" * 10)
    else:
        (path / "metadata.yaml").write_text("rosbag2_bagfile_information: [")
    with pytest.raises(InputError, match=match) as err:
        read_bag(path)
    assert str(err.value).startswith(str(path))
    assert "\n" not in str(err.value)


def test_corrupt_message_names_the_message(tmp_path: Path) -> None:
    store = bags.rosmsg.typestore(1)
    rec = _recording()
    good = write_bag(rec, tmp_path / "g.bag")
    from rosbags.rosbag1 import Reader

    with Reader(good) as r:
        raws = [bytes(raw) for _, _, raw in r.messages()]
    raws[3] = raws[3][:-7]  # truncated message
    path = _write_raw(
        tmp_path / "c.bag", "ros1", {"/o": ("roadwatch_msgs/msg/TrackedObjectArray", raws, store)}
    )
    with pytest.raises(InputError, match="corrupt") as err:
        read_bag(path)
    assert err.value.row == 4


def test_empty_topic_and_no_known_topic(tmp_path: Path) -> None:
    store = bags.rosmsg.typestore(1)
    empty = _write_raw(
        tmp_path / "e.bag", "ros1", {"/o": ("roadwatch_msgs/msg/TrackedObjectArray", [], store)}
    )
    with pytest.raises(InputError, match="no messages on topic /o"):
        read_bag(empty)
    T = store.types
    hdr = T["std_msgs/msg/Header"](
        seq=0, stamp=T["builtin_interfaces/msg/Time"](sec=1, nanosec=0), frame_id=""
    )
    none = _write_raw(
        tmp_path / "n.bag",
        "ros1",
        {
            "/o": (
                "roadwatch_msgs/msg/TrackedObjectArray",
                [T["roadwatch_msgs/msg/TrackedObjectArray"](header=hdr, objects=[])],
                store,
            ),
            "/h": ("std_msgs/msg/Header", [hdr], store),
        },
    )
    with pytest.raises(InputError, match="all empty"):
        read_bag(none)
    with pytest.raises(InputError, match="std_msgs/msg/Header, which roadwatch does not know"):
        read_bag(none, topic="/h")


def test_writer_leaves_nothing_on_failure(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    rec = _recording()
    real = bags._serialized

    def failing(*args, **kwargs):
        for n, item in enumerate(real(*args, **kwargs)):
            if n == 3:
                raise RuntimeError("disk full")
            yield item

    monkeypatch.setattr(bags, "_serialized", failing)
    for fmt, name in FORMATS:
        with pytest.raises(RuntimeError):
            write_bag(rec, tmp_path / name, format=fmt)
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("layout", ["roadwatch", "fused"])
@pytest.mark.parametrize("fmt", ["ros1", "ros2-mcap"])
@pytest.mark.parametrize("frame_id", ["", "m", "map", "odom", "world_frame"])
def test_vectorised_writer_gives_rosbags_bytes(
    tmp_path: Path, layout: str, fmt: str, frame_id: str
) -> None:
    """Byte for byte what rosbags' own serialisers give, for every alignment case."""
    rec = _recording(n_frames=5)
    ids = np.array(["a", "bb", "ccc", "fahrzeug-\u00e4\u00f6", "x" * 13])
    varied = Recording.from_columns(
        rec.timestamp,
        ids[rec.track + (rec.frame % 2) * 2],
        rec.x,
        rec.y,
        classes=rec.class_name,
        z=rec.z,
        yaw=rec.yaw,
        vx=rec.vx,
        score=rec.score,
    )
    paths = {}
    for ser in ("numpy", "rosbags"):
        paths[ser] = write_bag(
            varied,
            tmp_path / f"{ser}{'.bag' if fmt == 'ros1' else ''}",
            format=fmt,
            layout=layout,
            frame_id=frame_id,
            serializer=ser,
        )
    from rosbags.rosbag1 import Reader as Reader1
    from rosbags.rosbag2 import Reader as Reader2

    got = {}
    for ser, p in paths.items():
        with Reader1(p) if fmt == "ros1" else Reader2(p) as r:
            got[ser] = [(t, bytes(raw)) for _, t, raw in r.messages()]
    assert len(got["numpy"]) == 5
    assert got["numpy"] == got["rosbags"]


def test_writer_replaces_an_existing_bag_folder(tmp_path: Path) -> None:
    rec = _recording()
    out = write_bag(rec, tmp_path / "d", format="ros2-mcap")
    small = rec.take(np.flatnonzero(rec.frame < 3))
    write_bag(small, out, format="ros2-sqlite3")
    assert read_bag(out).n_frames == 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d"]


@pytest.mark.parametrize("damage", ["half", "empty"])
def test_cli_bad_bag_exits_2_with_one_line(cli, tmp_path: Path, damage: str) -> None:
    path = write_bag(_recording(), tmp_path / "t.bag")
    if damage == "half":
        _truncate(path, 0.5)
    else:
        path.write_bytes(b"")
    res = cli("convert", path, tmp_path / "out.csv")
    assert res.exit_code == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0]
    assert "Traceback" not in res.output
    assert not (tmp_path / "out.csv").exists()


def test_big_endian_cdr_goes_through_rosbags(tmp_path: Path) -> None:
    """The vectorised decoder takes little-endian CDR; big-endian chunks fall back to rosbags."""
    store = _user_store(2)
    msgs, rows = _user_messages(store, 2)
    raws = [
        bytes(store.serialize_cdr(m, "my_msgs/msg/BlobList", little_endian=False)) for m in msgs
    ]
    assert raws[0][:2] == b"\x00\x00"  # CDR_BE
    be = _write_raw(tmp_path / "be", "ros2-mcap", {"/blobs": ("my_msgs/msg/BlobList", raws, store)})
    le = _write_raw(tmp_path / "le", "ros2-mcap", {"/blobs": ("my_msgs/msg/BlobList", msgs, store)})
    a = read_bag(be, mapping=USER_MAPPING)
    b = read_bag(le, mapping=USER_MAPPING)
    assert a.n_rows == len(rows) and a.to_arrow().equals(b.to_arrow())


def test_mapping_without_topic_picks_the_topic_whose_type_fits(tmp_path: Path) -> None:
    ros_store = _user_store(1)
    msgs, rows = _user_messages(ros_store, 1)
    rw = bags.rosmsg.typestore(1)
    T = rw.types
    hdr = T["std_msgs/msg/Header"](
        seq=0, stamp=T["builtin_interfaces/msg/Time"](sec=1, nanosec=0), frame_id=""
    )
    path = _write_raw(
        tmp_path / "two.bag",
        "ros1",
        {
            "/blobs": ("my_msgs/msg/BlobList", msgs, ros_store),
            "/header": ("std_msgs/msg/Header", [hdr], rw),
        },
    )
    assert read_bag(path, mapping=USER_MAPPING).n_rows == len(rows)


@pytest.mark.parametrize(
    ("fmt", "compression"),
    [
        ("ros1", "bz2"),
        ("ros1", "lz4"),
        ("ros2-sqlite3", "file"),
        ("ros2-mcap", "message"),
        ("ros2-mcap", "storage"),
    ],
)
def test_compressed_bags(tmp_path: Path, fmt: str, compression: str) -> None:
    from rosbags.rosbag1 import Reader as Reader1
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin
    from rosbags.rosbag2 import Reader as Reader2
    from rosbags.rosbag2 import Writer as Writer2

    rec = _recording()
    plain = write_bag(rec, tmp_path / ("p.bag" if fmt == "ros1" else "p"), format=fmt)
    with Reader1(plain) if fmt == "ros1" else Reader2(plain) as r:
        msgs = [(c.msgtype, t, bytes(raw)) for c, t, raw in r.messages()]
    path = tmp_path / ("c.bag" if fmt == "ros1" else "c")
    if fmt == "ros1":
        writer = Writer1(path)
        writer.set_compression(Writer1.CompressionFormat[compression.upper()])
        store = bags.rosmsg.typestore(1)
    else:
        plugin = StoragePlugin.MCAP if fmt == "ros2-mcap" else StoragePlugin.SQLITE3
        writer = Writer2(path, version=9, storage_plugin=plugin)
        writer.set_compression(CompressionMode[compression.upper()], CompressionFormat.ZSTD)
        store = bags.rosmsg.typestore(2)
    with writer:
        conn = writer.add_connection("/o", msgs[0][0], typestore=store)
        for _, t, raw in msgs:
            writer.write(conn, t, raw)
    assert read_bag(path).to_arrow().equals(rec.to_arrow())


def test_broken_stored_definition(tmp_path: Path) -> None:
    rec = _recording()
    good = write_bag(rec, tmp_path / "g.bag")
    from rosbags.rosbag1 import Reader

    with Reader(good) as r:
        raws = [bytes(raw) for _, _, raw in r.messages()]
    path = tmp_path / "b.bag"
    from rosbags.rosbag1 import Writer

    with Writer(path) as w:
        conn = w.add_connection(
            "/o",
            "roadwatch_msgs/msg/TrackedObjectArray",
            msgdef="std_msgs/Header header\nuint8[ objects\n",
            md5sum="0" * 32,
        )
        for k, raw in enumerate(raws):
            w.write(conn, k + 1, raw)
    with pytest.raises(InputError, match="cannot parse the message definition") as err:
        read_bag(path)
    assert str(err.value).startswith(str(path))


def test_string_that_is_not_utf8(tmp_path: Path) -> None:
    store = bags.rosmsg.typestore(1)
    good = write_bag(_recording(), tmp_path / "g.bag")
    from rosbags.rosbag1 import Reader

    with Reader(good) as r:
        raws = [bytearray(raw) for _, _, raw in r.messages()]
    # ROS1 layout: seq u32, stamp 2 x u32, frame_id u32 + "map", count u32, id u32 + "a" ...
    first_id = 4 + 8 + 4 + 3 + 4 + 4
    assert raws[2][first_id : first_id + 1] == b"a"
    raws[2][first_id] = 0xFF
    path = _write_raw(
        tmp_path / "u.bag",
        "ros1",
        {"/o": ("roadwatch_msgs/msg/TrackedObjectArray", [bytes(r) for r in raws], store)},
    )
    with pytest.raises(InputError, match="not UTF-8"):
        read_bag(path)


def _rechunk(src: Path, out: Path, chunk_size: int) -> list[tuple[int, list[int]]]:
    """``src`` rewritten by the ``mcap`` library's writer in zstd chunks of about
    ``chunk_size`` bytes, as recorders write; returns per chunk the byte offset where it ends
    and the log times (ns) of its messages, read back independently."""
    from mcap.records import Channel, Chunk, Message, MessageIndex, Schema
    from mcap.stream_reader import StreamReader
    from mcap.writer import Writer

    with src.open("rb") as f, out.open("wb") as g:
        w = Writer(g, chunk_size=chunk_size)
        w.start(profile="ros2", library="roadwatch-tests")
        schema_ids, channel_ids = {}, {}
        for rec in StreamReader(f).records:
            if isinstance(rec, Schema):
                schema_ids[rec.id] = w.register_schema(rec.name, rec.encoding, rec.data)
            elif isinstance(rec, Channel):
                channel_ids[rec.id] = w.register_channel(
                    rec.topic, rec.message_encoding, schema_ids[rec.schema_id]
                )
            elif isinstance(rec, Message):
                w.add_message(channel_ids[rec.channel_id], rec.log_time, rec.data, rec.log_time)
        w.finish()
    chunks: list[tuple[int, list[int]]] = []
    with out.open("rb") as f:  # each chunk is followed by the message index of its messages
        for rec in StreamReader(f, emit_chunks=True).records:
            if isinstance(rec, Chunk):
                chunks.append((f.tell(), []))
            elif isinstance(rec, MessageIndex):
                chunks[-1][1].extend(t for t, _ in rec.records)
    return chunks


@pytest.mark.parametrize("keep", [0.2, 0.5, 0.77, 0.95, -100])
def test_mcap_cut_short_is_read_up_to_the_damage(tmp_path: Path, keep: float) -> None:
    rec = _recording(n_frames=600)
    whole = tmp_path / "whole.mcap"
    chunks = _rechunk(write_bag(rec, tmp_path / "r.mcap", format="mcap"), whole, 8192)
    assert len(chunks) >= 8
    data = whole.read_bytes()
    cut = len(data) + keep if keep < 0 else int(len(data) * keep)
    damaged = tmp_path / "cut.mcap"
    damaged.write_bytes(data[: int(cut)])
    complete = [t for end, times in chunks if end <= cut for t in times]
    assert complete  # every case cuts after the first chunk
    got = read_bag_full(damaged)
    assert got.salvage is not None
    assert got.salvage.messages == len(complete)
    assert got.salvage.size == int(cut) and got.salvage.stopped_at <= cut
    assert got.salvage.seconds == pytest.approx((max(complete) - min(complete)) / 1e9)
    # the salvaged recording is the undamaged file's up to the last complete message
    full = read_bag(whole)
    keep_rows = full.timestamp <= max(complete) / 1e9 + 1e-9
    assert got.recording.n_rows == int(keep_rows.sum())
    np.testing.assert_array_equal(got.recording.timestamp, full.timestamp[keep_rows])
    np.testing.assert_array_equal(got.recording.x, full.x[keep_rows])
    assert list(got.recording.track_id) == list(full.track_id[keep_rows])
    assert "messages" in got.salvage.line() and "\n" not in got.salvage.line()
    with pytest.raises(InputError, match="not a readable MCAP file"):
        read_bag_full(damaged, strict=True)
    assert read_bag_full(whole).salvage is None


def test_mcap_damaged_chunk_is_not_read_as_data(tmp_path: Path) -> None:
    """A flipped byte inside a chunk of a file cut short fails the chunk's CRC: reading stops
    before that chunk, never reading damaged data as messages."""
    whole = tmp_path / "whole.mcap"
    chunks = _rechunk(
        write_bag(_recording(n_frames=600), tmp_path / "r.mcap", format="mcap"), whole, 8192
    )
    data = bytearray(whole.read_bytes())
    at = (chunks[2][0] + chunks[3][0]) // 2  # inside the fourth chunk
    data[at] ^= 0xFF
    bad = tmp_path / "flipped.mcap"
    bad.write_bytes(bytes(data[: chunks[5][0]]))  # and cut after the sixth: no summary
    got = read_bag_full(bad)
    assert got.salvage is not None
    assert got.salvage.messages == sum(len(times) for _, times in chunks[:3])


@pytest.mark.parametrize("damage", ["missing", "unreadable"])
def test_ros2_sqlite_bag_without_metadata_reads_its_database(tmp_path: Path, damage: str) -> None:
    rec = _recording()
    bag = write_bag(rec, tmp_path / "b", format="ros2-sqlite3")
    whole = read_bag_full(bag)
    if damage == "missing":
        (bag / "metadata.yaml").unlink()
    else:
        (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: [")
    got = read_bag_full(bag)
    assert got.salvage is not None and got.salvage.messages == rec.n_frames
    assert "metadata.yaml" in got.salvage.reason
    assert got.salvage.seconds == pytest.approx(float(np.ptp(rec.timestamp)), abs=1e-6)
    np.testing.assert_array_equal(got.recording.timestamp, whole.recording.timestamp)
    np.testing.assert_array_equal(got.recording.x, whole.recording.x)
    assert list(got.recording.track_id) == list(whole.recording.track_id)
    assert (got.topic, got.msgtype, got.clock) == (whole.topic, whole.msgtype, whole.clock)
    with pytest.raises(InputError, match="not a readable ROS2 bag"):
        read_bag_full(bag, strict=True)


def _ros1_in_small_chunks(src: Path, out: Path, compression: str | None) -> Path:
    """``src`` rewritten by rosbags' ROS1 writer in chunks of about 4 KiB (as long recordings
    are: a recorder's chunk is ~768 KiB), optionally compressed."""
    from rosbags.rosbag1 import Reader, Writer

    with Reader(src) as r:
        conn = r.connections[0]
        msgs = [(ts, bytes(raw)) for _, ts, raw in r.messages()]
    w = Writer(out)
    if compression:
        w.set_compression(Writer.CompressionFormat[compression.upper()])
    w.chunk_threshold = 4096
    w.open()
    c = w.add_connection(conn.topic, conn.msgtype, msgdef=conn.msgdef.data, md5sum=conn.digest)
    for ts, raw in msgs:
        w.write(c, ts, raw)
    w.close()
    return out


@pytest.mark.parametrize("compression", [None, "lz4", "bz2"])
@pytest.mark.parametrize("keep", [0.25, 0.6, -60])
def test_ros1_bag_without_index_is_read_chunk_by_chunk(
    tmp_path: Path, compression: str | None, keep: float
) -> None:
    src = write_bag(_recording(n_frames=400), tmp_path / "r.bag")
    whole_path = _ros1_in_small_chunks(src, tmp_path / "whole.bag", compression)
    whole = read_bag_full(whole_path).recording
    data = whole_path.read_bytes()
    cut = len(data) + keep if keep < 0 else int(len(data) * keep)
    damaged = tmp_path / "cut.bag"
    damaged.write_bytes(data[: int(cut)])
    got = read_bag_full(damaged)
    assert got.salvage is not None and 0 < got.salvage.messages <= 400
    rec = got.recording
    n = rec.n_rows
    if keep < 0:  # only the index is lost: everything is read
        assert got.salvage.messages == 400 and n == whole.n_rows
    else:  # a prefix of the recording, up to the last complete chunk
        assert n < whole.n_rows
        assert got.salvage.messages == rec.n_frames
    keep_rows = whole.timestamp <= rec.timestamp.max()  # rows are by track, then time
    assert int(keep_rows.sum()) == n
    np.testing.assert_array_equal(rec.timestamp, whole.timestamp[keep_rows])
    np.testing.assert_array_equal(rec.x, whole.x[keep_rows])
    assert list(rec.track_id) == list(whole.track_id[keep_rows])
    with pytest.raises(InputError, match="not a readable ROS1 bag"):
        read_bag_full(damaged, strict=True)


def test_custom_type_bag_without_metadata_decodes_from_its_stored_definition(
    tmp_path: Path, custom_bag
) -> None:
    """A message type roadwatch does not know: its definition comes from the database."""
    frames = [(0.1 * k, [{"id": "c", "x": float(k), "y": 1.5}]) for k in range(20)]
    bag = custom_bag.write(tmp_path / "custom", frames)
    mapping = custom_bag.mapping_toml(tmp_path / "m.toml")
    whole = read_bag_full(bag, mapping=mapping)
    (bag / "metadata.yaml").unlink()
    got = read_bag_full(bag, mapping=mapping)
    assert got.salvage is not None and got.salvage.messages == 20
    np.testing.assert_array_equal(got.recording.x, whole.recording.x)
    np.testing.assert_array_equal(got.recording.timestamp, whole.recording.timestamp)
