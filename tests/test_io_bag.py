"""ROS recordings the tests write with rosbags (ROS 1, ROS 2 sqlite3, ROS 2 mcap) and the mcap library
(ros1 profile), read back through open_recording; the real ros1-profile MCAP; bad bags."""

from __future__ import annotations

import functools
import warnings
from pathlib import Path

import numpy as np
import pytest

rosbags = pytest.importorskip("rosbags")

from rosbags.rosbag1 import Writer as Writer1  # noqa: E402
from rosbags.rosbag2 import StoragePlugin  # noqa: E402
from rosbags.rosbag2 import Writer as Writer2  # noqa: E402
from rosbags.typesys import Stores, get_types_from_msg, get_typestore  # noqa: E402

from rptrack.io import RecordingError, RecordingWarning, SkipFrame, open_recording  # noqa: E402

REALDATA = Path(__file__).parents[1].parent / "shared" / "realdata"
PC2 = "sensor_msgs/msg/PointCloud2"
TF = "tf2_msgs/msg/TFMessage"
KINDS = ["ros1", "sqlite3", "mcap"]
DATATYPE = {"i1": 1, "u1": 2, "i2": 3, "u2": 4, "i4": 5, "u4": 6, "f4": 7, "f8": 8}
T0 = 1_700_000_000_000_000_000  # ns


def sec(ns: int) -> float:
    """What a header stamp of ``ns`` nanoseconds reads as: sec + nanosec / 1e9."""
    return ns // 10**9 + (ns % 10**9) / 1e9


@functools.cache
def store(kind):
    ts = get_typestore(Stores.ROS1_NOETIC if kind == "ros1" else Stores.ROS2_HUMBLE)
    if TF not in ts.types:  # rosbags' Noetic store has no tf2_msgs
        ts.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", TF))
    return ts


def header(ts, stamp_ns, frame_id):
    Header, Time = ts.types["std_msgs/msg/Header"], ts.types["builtin_interfaces/msg/Time"]
    kw = {"seq": 0} if "seq" in Header.__dataclass_fields__ else {}
    return Header(stamp=Time(sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9), frame_id=frame_id, **kw)


def pointcloud2(ts, arr: np.ndarray, stamp_ns: int, frame_id="lidar", height=1, row_pad=0, big=False):
    """A PointCloud2 of the structured array ``arr`` (its dtype's offsets and itemsize are the layout)."""
    PF = ts.types["sensor_msgs/msg/PointField"]
    dt = arr.dtype
    if big:
        arr = arr.astype(dt.newbyteorder(">"))
    width = len(arr) // height
    rows = np.frombuffer(arr.tobytes(), np.uint8).reshape(height, width * dt.itemsize)
    data = np.concatenate([rows, np.full((height, row_pad), 0xEE, np.uint8)], axis=1).reshape(-1)
    fields = [PF(name=n, offset=off, datatype=DATATYPE[np.dtype(sub).str[1:]], count=1)
              for n, (sub, off) in dt.fields.items()]
    return ts.types[PC2](header=header(ts, stamp_ns, frame_id), height=height, width=width, fields=fields,
                         is_bigendian=big, point_step=dt.itemsize, row_step=width * dt.itemsize + row_pad,
                         data=data, is_dense=False)


def tf_static(ts, stamp_ns, pairs):
    T = ts.types
    out = []
    for parent, child, xyz, q in pairs:
        out.append(T["geometry_msgs/msg/TransformStamped"](
            header=header(ts, stamp_ns, parent), child_frame_id=child,
            transform=T["geometry_msgs/msg/Transform"](translation=T["geometry_msgs/msg/Vector3"](*xyz),
                                                       rotation=T["geometry_msgs/msg/Quaternion"](*q))))
    return T[TF](transforms=out)


def read_all(path, **kw):
    with open_recording(path, **kw) as rec:
        return list(rec)


def write_bag(kind, path: Path, messages):
    """messages: (topic, msgtype, log time ns, message object) in any order; written in log-time order."""
    ts = store(kind)
    messages = sorted(messages, key=lambda m: m[2])
    if kind == "ros1":
        writer = Writer1(path)
    else:
        plugin = StoragePlugin.SQLITE3 if kind == "sqlite3" else StoragePlugin.MCAP
        writer = Writer2(path, version=9, storage_plugin=plugin)
    with writer:
        conns = {}
        for topic, msgtype, t, msg in messages:
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=ts)
            raw = ts.serialize_ros1(msg, msgtype) if kind == "ros1" else ts.serialize_cdr(msg, msgtype)
            writer.write(conns[topic], t, raw)
    return path


def bag_path(tmp_path, kind, name="rec"):
    return tmp_path / (f"{name}.bag" if kind == "ros1" else name)


def xyz_array(n, seed, dtype="f4", extra=(), itemsize=None):
    names = ["x", "y", "z", *[e[0] for e in extra]]
    fmts = [dtype] * 3 + [e[1] for e in extra]
    size = np.dtype(dtype).itemsize
    offsets = [0, size, 2 * size] + [e[2] for e in extra]
    dt = np.dtype({"names": names, "formats": fmts, "offsets": offsets,
                   "itemsize": itemsize or max(o + np.dtype(f).itemsize for o, f in zip(offsets, fmts, strict=True))})
    arr = np.zeros(n, dt)
    rng = np.random.default_rng(seed)
    for c in "xyz":
        arr[c] = rng.uniform(-20, 20, n)
    return arr


def xyz_of(arr):
    return np.stack([arr["x"], arr["y"], arr["z"]], axis=1).astype(np.float32)


@pytest.fixture(scope="module", params=KINDS)
def two_topic_bag(request, tmp_path_factory):
    """Two PointCloud2 topics (a float32 Ouster-like one with `t`, a float64 big-endian padded organised one with
    NaNs), /tf_static and an IMU-like other topic, with the second topic's messages arriving late."""
    kind = request.param
    ts = store(kind)
    msgs, expected = [], {"/front": [], "/back": []}
    for i in range(5):
        stamp = T0 + i * 100_000_000
        a = xyz_array(50, i, "f4", extra=[("intensity", "f4", 16), ("t", "u4", 20)], itemsize=32)
        a["t"] = np.arange(50, dtype=np.uint32) * 1_000_000  # 0..49 ms after the stamp
        msgs.append(("/front", PC2, stamp + 5_000_000, pointcloud2(ts, a, stamp, "/front_lidar")))
        expected["/front"].append((sec(stamp), xyz_of(a), sec(stamp) + np.arange(50) * 1e-3))
        b = xyz_array(4 * 6, 100 + i, "f8", extra=[("ring", "u2", 24)], itemsize=32)
        b["x"][[0, 7, 13]] = np.nan
        bstamp = stamp + 30_000_000
        # received 80 ms after its stamp: after the next /front message in the bag
        msgs.append(("/back", PC2, bstamp + 80_000_000, pointcloud2(ts, b, bstamp, "back_lidar", height=4,
                                                                     row_pad=8, big=True)))
        keep = np.isfinite(b["x"])
        expected["/back"].append((sec(bstamp), xyz_of(b)[keep], None))
    msgs.append(("/tf_static", TF, T0, tf_static(ts, T0, [("base_link", "front_lidar", (0.1, 0.0, 0.5),
                                                             (0.0, 0.0, 0.0, 1.0)),
                                                            ("/base_link", "back_lidar", (-0.2, 0.0, 0.4),
                                                             (0.0, 0.0, 1.0, 0.0))])))
    Vec = ts.types["geometry_msgs/msg/Vector3"]
    msgs.append(("/other", "geometry_msgs/msg/Vector3", T0 + 1, Vec(1.0, 2.0, 3.0)))
    path = write_bag(kind, bag_path(tmp_path_factory.mktemp(kind), kind), msgs)
    return kind, path, expected


def test_topics_listed_and_chosen(two_topic_bag):
    _, path, _ = two_topic_bag
    with pytest.raises(RecordingError) as info:
        open_recording(path)
    text = str(info.value)
    assert text.startswith(str(path)) and "choose with --topic" in text
    assert "/back (5 messages)" in text and "/front (5 messages)" in text and "/other" not in text
    with pytest.raises(RecordingError, match=r"\[/nope\]: no such topic .*/back \(5 messages\)"):
        open_recording(path, topics="/nope")
    with pytest.raises(RecordingError, match=r"\[/other\]: topic is geometry_msgs/msg/Vector3, not"):
        open_recording(path, topics=["/other"])


def test_all_topics(two_topic_bag):
    _, path, _ = two_topic_bag
    with open_recording(path, all_topics=True) as rec:
        assert rec.topics == ["/back", "/front"] and rec.message_count == 10
        assert rec.topic_types["/other"] == "geometry_msgs/msg/Vector3"


def test_one_topic_exact(two_topic_bag):
    _, path, expected = two_topic_bag
    with open_recording(path, topics="/front") as rec:
        assert rec.topics == ["/front"] and rec.message_count == 5
        assert rec.available_topics == {"/back": 5, "/front": 5}
        assert rec.frame_ids == {"/front": "front_lidar"}  # the leading slash is dropped
        frames = list(rec)
    assert len(frames) == 5
    for frame, (stamp, pts, times) in zip(frames, expected["/front"], strict=True):
        assert frame.stamp == stamp and frame.topic == "/front" and frame.frame_id == "front_lidar"
        assert frame.points.dtype == np.float32 and frame.points.flags.c_contiguous
        np.testing.assert_array_equal(frame.points, pts)
        np.testing.assert_allclose(frame.times, times, rtol=0, atol=1e-6)


def test_two_topics_interleaved_by_stamp(two_topic_bag):
    _, path, expected = two_topic_bag
    with open_recording(path, topics=["/front", "/back"]) as rec, warnings.catch_warnings():
        warnings.simplefilter("error")  # reordering the late /back messages is not a backwards stamp
        frames = list(rec)
    assert rec.message_count == 10
    assert rec.frame_ids == {"/front": "front_lidar", "/back": "back_lidar"}
    assert [f.topic for f in frames] == ["/front", "/back"] * 5
    stamps = [f.stamp for f in frames]
    assert stamps == sorted(stamps)
    for frame, (stamp, pts, _) in zip(frames[1::2], expected["/back"], strict=True):
        assert frame.stamp == stamp and frame.times is None
        np.testing.assert_array_equal(frame.points, pts)  # big-endian float64, padded rows, NaNs dropped


def test_static_transforms(two_topic_bag):
    _, path, _ = two_topic_bag
    with open_recording(path, topics="/back") as rec:
        tfs = rec.static_transforms()
    assert [(t.parent, t.child) for t in tfs] == [("base_link", "front_lidar"), ("base_link", "back_lidar")]
    parent, child, translation, rotation = tfs[1]
    np.testing.assert_array_equal(translation, [-0.2, 0.0, 0.4])
    np.testing.assert_array_equal(rotation, [0.0, 0.0, 1.0, 0.0])
    assert translation.dtype == np.float64 and rotation.shape == (4,)


def test_start_and_duration(two_topic_bag):
    _, path, _ = two_topic_bag
    # the bag starts at T0 (the /tf_static message); /front messages are received at T0 + 5 ms + k * 100 ms
    with open_recording(path, topics="/front", start=0.1, duration=0.2) as rec:
        stamps = [round(f.stamp - T0 * 1e-9, 3) for f in rec]
    assert stamps == [0.1, 0.2]


@pytest.mark.parametrize("kind", KINDS)
def test_single_topic_chosen_by_itself_and_skips(tmp_path, kind):
    ts = store(kind)
    good = xyz_array(10, 0)
    empty = np.zeros(0, good.dtype)
    nan = xyz_array(6, 1)
    nan["y"] = np.nan
    msgs = [
        ("/points", PC2, T0, pointcloud2(ts, good, T0)),
        ("/points", PC2, T0 + 10**8, pointcloud2(ts, empty, T0 + 10**8)),  # zero-length message
        ("/points", PC2, T0 + 2 * 10**8, pointcloud2(ts, nan, T0 + 2 * 10**8)),  # all NaN
        ("/points", PC2, T0 + 3 * 10**8, pointcloud2(ts, good, T0 - 10**9)),  # stamp going backwards
        ("/points", PC2, T0 + 4 * 10**8, pointcloud2(ts, good, T0 + 4 * 10**8)),
    ]
    path = write_bag(kind, bag_path(tmp_path, kind), msgs)
    with pytest.warns(RecordingWarning) as record, open_recording(path) as rec:
        assert rec.topics == ["/points"]
        frames = list(rec)
    texts = [str(w.message) for w in record]
    assert any("[/points]" in t and "zero-length message" in t and "skipped" in t for t in texts)
    assert any("all 6 points are NaN" in t for t in texts)
    assert any("stamps going backwards" in t for t in texts)
    assert all(t.startswith(str(path)) and "\n" not in t for t in texts)
    assert [f.stamp for f in frames] == [sec(T0), sec(T0 + 4 * 10**8)]
    assert rec.skipped == 3


@pytest.mark.parametrize("kind", KINDS)
def test_cloud_without_xyz_is_an_error_naming_file_and_topic(tmp_path, kind):
    ts = store(kind)
    arr = np.zeros(3, [("a", "f4"), ("b", "f4")])
    path = write_bag(kind, bag_path(tmp_path, kind), [("/cam", PC2, T0, pointcloud2(ts, arr, T0))])
    with pytest.raises(RecordingError, match=r"\[/cam\]: the cloud has no x/y/z field") as info:
        read_all(path)
    assert str(info.value).startswith(str(path)) and not isinstance(info.value, SkipFrame)


@pytest.mark.parametrize("kind", KINDS)
def test_zero_header_stamp_falls_back_to_receive_time(tmp_path, kind):
    ts = store(kind)
    path = write_bag(kind, bag_path(tmp_path, kind), [("/p", PC2, T0 + 123, pointcloud2(ts, xyz_array(5, 0), 0))])
    with pytest.warns(RecordingWarning, match="header stamps are zero"):
        (frame,) = read_all(path)
    assert frame.stamp == sec(T0 + 123)
    # simulated time: stamp 0 received at 0 is time zero, not an unset header
    sim = write_bag(kind, bag_path(tmp_path, kind, "sim"), [("/p", PC2, 0, pointcloud2(ts, xyz_array(5, 0), 0)),
                                                           ("/p", PC2, 10**8, pointcloud2(ts, xyz_array(5, 0), 10**8))])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert [f.stamp for f in read_all(sim)] == [0.0, 0.1]


def test_standalone_db3_and_mcap_files(tmp_path):
    for kind, ext in (("sqlite3", ".db3"), ("mcap", ".mcap")):
        ts = store(kind)
        folder = write_bag(kind, tmp_path / kind, [("/p", PC2, T0, pointcloud2(ts, xyz_array(7, 3), T0))])
        (f,) = read_all(folder / f"{kind}{ext}")
        np.testing.assert_array_equal(f.points, xyz_of(xyz_array(7, 3)))


def test_five_million_point_message(tmp_path):
    ts = store("sqlite3")
    big = xyz_array(5_000_000, 0)
    path = write_bag("mcap", tmp_path / "big", [("/p", PC2, T0, pointcloud2(ts, big, T0))])
    (frame,) = read_all(path)
    assert frame.points.shape == (5_000_000, 3)
    np.testing.assert_array_equal(frame.points[::99_991], xyz_of(big)[::99_991])


# --------------------------------------------------------------------------------------------- bad files


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    base = tmp_path_factory.mktemp("bags")
    out = {}
    for kind in KINDS:
        ts = store(kind)
        msgs = [("/p", PC2, T0 + i * 10**8, pointcloud2(ts, xyz_array(2000, i), T0 + i * 10**8)) for i in range(8)]
        out[kind] = write_bag(kind, bag_path(base, kind, kind), msgs)
    return out


def test_truncated_bags(tmp_path, bags):
    """A file cut off gives the frames before the cut (io.salvage), with one warning that names the file,
    the regular reader's hint and where it broke; cut before the first message, it is an error."""
    files = {"ros1": bags["ros1"], "sqlite3": bags["sqlite3"] / "sqlite3.db3", "mcap": bags["mcap"] / "mcap.mcap"}
    for kind, src in files.items():
        raw = src.read_bytes()
        cut = tmp_path / f"cut_{kind}{src.suffix}"
        cut.write_bytes(raw[: len(raw) * 2 // 3])
        with pytest.warns(RecordingWarning) as caught:
            with open_recording(cut) as rec:
                frames = list(rec)
        text = " ".join(str(w.message) for w in caught)
        assert text.startswith(str(cut)) and "breaks off at" in text
        assert {"ros1": "rosbag reindex", "sqlite3": "malformed", "mcap": "truncated"}[kind] in text
        assert 0 < len(frames) < 8 and str(cut) in rec.broken and "\n" not in rec.broken
        for i, f in enumerate(frames):
            np.testing.assert_array_equal(f.points, xyz_of(xyz_array(2000, i)))
        cut.write_bytes(raw[:300])
        with pytest.raises(RecordingError) as info:
            read_all(cut)
        assert str(info.value).startswith(str(cut)) and "\n" not in str(info.value)


@pytest.mark.parametrize("suffix", [".bag", ".mcap", ".db3"])
def test_not_a_recording(tmp_path, suffix):
    p = tmp_path / f"notes{suffix}"
    p.write_text("this is a text file\n")
    with pytest.raises(RecordingError, match="not a readable ROS bag") as info:
        open_recording(p)
    assert str(info.value).startswith(str(p))
    p.write_bytes(b"")
    with pytest.raises(RecordingError) as info:
        open_recording(p)
    assert str(info.value).startswith(str(p))


def test_missing_and_odd_paths(tmp_path, bags):
    with pytest.raises(RecordingError, match="no such file or folder"):
        open_recording(tmp_path / "nope.bag")
    folder = tmp_path / "nometa"  # what a recorder that was killed leaves: read, with a warning
    folder.mkdir()
    (folder / "rec.db3").write_bytes((bags["sqlite3"] / "sqlite3.db3").read_bytes())
    with pytest.warns(RecordingWarning, match="no metadata.yaml"):
        assert len(read_all(folder)) == 8
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "metadata.yaml").write_text("rosbag2_bagfile_information: [")
    with pytest.raises(RecordingError, match="not a readable ROS bag") as info:
        open_recording(broken)
    assert "\n" not in str(info.value)


def test_no_pointcloud_topic(tmp_path):
    ts = store("ros1")
    Vec = ts.types["geometry_msgs/msg/Vector3"]
    path = write_bag("ros1", tmp_path / "v.bag", [("/v", "geometry_msgs/msg/Vector3", T0, Vec(1.0, 2.0, 3.0))])
    with pytest.raises(RecordingError, match=r"no sensor_msgs/PointCloud2 topic \(topics: /v"):
        open_recording(path)


# --------------------------------------------------------------------------------------------- ros1 mcap


def write_ros1_mcap(path: Path, messages):
    """An MCAP with the ros1 profile (what `mcap convert` makes of a ROS 1 bag), written with the mcap library."""
    from mcap.writer import Writer

    ts = store("ros1")
    with open(path, "wb") as fh:
        w = Writer(fh, chunk_size=20_000)  # several chunks: a cut-off file keeps whole ones
        w.start(profile="ros1", library="rptrack-tests")
        channels = {}
        for topic, msgtype, t, msg in sorted(messages, key=lambda m: m[2]):
            if topic not in channels:
                msgdef, md5 = ts.generate_msgdef(msgtype, ros_version=1)
                name = msgtype.replace("/msg/", "/")
                sid = w.register_schema(name=name, encoding="ros1msg", data=msgdef.encode())
                channels[topic] = w.register_channel(topic=topic, message_encoding="ros1", schema_id=sid,
                                                     metadata={"md5sum": md5})
            w.add_message(channels[topic], log_time=t, publish_time=t, data=ts.serialize_ros1(msg, msgtype))
        w.finish()
    return path


def test_ros1_mcap_written_and_truncated(tmp_path):
    ts = store("ros1")
    arrs = [xyz_array(3000, i, extra=[("t", "u4", 12)]) for i in range(6)]
    msgs = [("/p", PC2, T0 + i * 10**8, pointcloud2(ts, a, T0 + i * 10**8, "os")) for i, a in enumerate(arrs)]
    msgs.append(("/tf_static", TF, T0, tf_static(ts, T0, [("map", "os", (1.0, 2.0, 3.0), (0, 0, 0, 1))])))
    path = write_ros1_mcap(tmp_path / "r1.mcap", msgs)
    with open_recording(path) as rec:
        assert type(rec).__name__ == "McapRecording" and rec.profile == "ros1"
        assert rec.topics == ["/p"] and rec.message_count == 6 and rec.frame_ids == {"/p": "os"}
        frames = list(rec)
        tfs = rec.static_transforms()
    assert [f.stamp for f in frames] == [sec(T0 + i * 10**8) for i in range(6)]
    for f, a in zip(frames, arrs, strict=True):
        np.testing.assert_array_equal(f.points, xyz_of(a))
    assert [(t.parent, t.child) for t in tfs] == [("map", "os")]
    np.testing.assert_array_equal(tfs[0].translation, [1.0, 2.0, 3.0])
    with open_recording(path, start=0.2, duration=0.25) as rec:
        assert [round(f.stamp - T0 * 1e-9, 3) for f in rec] == [0.2, 0.3, 0.4]
    raw = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(raw[: len(raw) // 2])
    with pytest.warns(RecordingWarning, match="truncated"):
        with open_recording(cut) as rec:
            frames = list(rec)
    assert 0 < len(frames) < 6 and rec.message_count == len(frames)
    for f, a in zip(frames, arrs, strict=False):
        np.testing.assert_array_equal(f.points, xyz_of(a))
    header_only = tmp_path / "header.mcap"
    header_only.write_bytes(raw[:40])
    with pytest.raises(RecordingError, match="header.mcap"):
        open_recording(header_only)


def test_real_ros1_mcap_ouster():
    path = REALDATA / "pointcloudset_test_mcap" / "test.mcap"
    if not path.is_file():
        pytest.skip(f"{path} is not here")
    with open_recording(path) as rec:
        assert rec.available_topics == {"/os1_cloud_node/points": 2}
        assert rec.topics == ["/os1_cloud_node/points"] and rec.message_count == 2
        assert rec.frame_ids == {"/os1_cloud_node/points": "os1_lidar"}
        frames = list(rec)
        tfs = {(t.parent, t.child): t for t in rec.static_transforms()}
    # 2048 x 64 = 131072 beams each, of which 85356 and 85263 are the driver's (0, 0, 0) "no return" (range 0)
    assert [len(f) for f in frames] == [131072 - 85356, 131072 - 85263]
    for f in frames:
        assert f.points.dtype == np.float32 and f.points.flags.c_contiguous
        r = np.linalg.norm(f.points, axis=1)
        assert 0.5 < r.min() and r.max() < 20.0 and 1.0 < np.median(r) < 3.0  # an indoor room
        # Ouster `t` is ns after the header stamp: a 10 Hz sweep spans ~0.1 s
        assert f.times is not None and f.times.min() >= f.stamp and 0.09 < np.ptp(f.times) < 0.11
    assert 0.09 < frames[1].stamp - frames[0].stamp < 0.11
    np.testing.assert_allclose(tfs[("os1_sensor", "os1_lidar")].translation, [0, 0, 0.03618])


def test_rosbag2_without_message_definitions_is_read_with_the_standard_types(tmp_path):
    """Bags that carry their message definitions are read with types built from them alone (no store of
    standard types is built: 0.1 s of start-up); a rosbag2 without any (as written before Humble) still reads."""
    import sqlite3

    ts = store("sqlite3")
    arr = xyz_array(50, 3)
    messages = [("/points", "sensor_msgs/msg/PointCloud2", 1_500_000_000, pointcloud2(ts, arr, 1_500_000_000))]
    with_defs = write_bag("sqlite3", tmp_path / "new", messages)
    old = write_bag("sqlite3", tmp_path / "old", messages)
    with sqlite3.connect(next(old.glob("*.db3"))) as db:
        db.execute("DELETE FROM message_definitions")
    for path in (with_defs, old):
        with open_recording(path) as rec:
            assert rec.topics == ["/points"]
            frames = list(rec)
        assert len(frames) == 1
        np.testing.assert_array_equal(frames[0].points, xyz_of(arr))


# --------------------------------------------------------------------------------------------- ros2 mcap


@pytest.mark.parametrize("two_topic_bag", ["mcap"], indirect=True)
def test_ros2_mcap_read_with_mcap_as_rosbags_reads_it(two_topic_bag):
    """A standalone ROS 2 .mcap file is read with the mcap library (io.mcap_file: no rosbags start-up cost), and
    gives what rosbags gives for the same file: the same frames, stamps, times, frame ids and transforms."""
    from rptrack.io.bag import BagRecording

    _kind, folder, _expected = two_topic_bag
    (path,) = folder.glob("*.mcap")
    with open_recording(path, all_topics=True) as rec:
        assert type(rec).__name__ == "McapRecording" and rec.profile == "ros2"
        ours = (list(rec), rec.static_transforms(), rec.frame_ids, rec.available_topics, rec.topic_types)
    with BagRecording(path, all_topics=True) as rec:
        theirs = (list(rec), rec.static_transforms(), rec.frame_ids, rec.available_topics, rec.topic_types)
    # The bag folder of that one file too: read from its file, named as the folder.
    with open_recording(folder, all_topics=True) as rec:
        assert type(rec).__name__ == "McapRecording" and rec.path == folder and rec.storage == path
        assert [f.stamp for f in rec] == [f.stamp for f in ours[0]]
    assert len(ours[0]) == len(theirs[0]) > 0
    for a, b in zip(ours[0], theirs[0], strict=True):
        assert (a.stamp, a.frame_id, a.topic) == (b.stamp, b.frame_id, b.topic)
        np.testing.assert_array_equal(a.points, b.points)
        assert (a.times is None) == (b.times is None)
        if a.times is not None:
            np.testing.assert_array_equal(a.times, b.times)
    assert [(t.parent, t.child) for t in ours[1]] == [(t.parent, t.child) for t in theirs[1]]
    for a, b in zip(ours[1], theirs[1], strict=True):
        np.testing.assert_array_equal(a.translation, b.translation)
        np.testing.assert_array_equal(a.rotation, b.rotation)
    assert ours[2:] == theirs[2:]


@pytest.mark.parametrize("two_topic_bag", ["mcap"], indirect=True)
def test_mcap_summary_is_read_once_for_every_pass(two_topic_bag, monkeypatch):
    """Opening a standalone .mcap file, its first frame_id, /tf_static and two passes over its frames read the
    file's summary (its chunk indexes) once: each pass's reader is handed the one read at open
    (McapRecording._seeking_reader), and the passes give what readers reading their own summary give."""
    import mcap.reader

    from rptrack.io.mcap_file import McapRecording

    _kind, folder, _expected = two_topic_bag
    (path,) = folder.glob("*.mcap")
    with monkeypatch.context() as own_summaries:  # every pass's reader reads its own summary, as before
        own_summaries.setattr(McapRecording, "_seeking_reader",
                              lambda self, fh: self._make_reader(fh, validate_crcs=True))
        with open_recording(path, all_topics=True) as rec:
            assert type(rec).__name__ == "McapRecording" and not rec.linear
            own = ([(f.stamp, f.topic, f.points.tobytes()) for f in rec], rec.static_transforms())
    reads = []
    real = mcap.reader._read_summary_from_stream_reader
    monkeypatch.setattr(mcap.reader, "_read_summary_from_stream_reader",
                        lambda *a, **k: reads.append(1) or real(*a, **k))
    with open_recording(path, all_topics=True) as rec:
        first = [(f.stamp, f.topic, f.points.tobytes()) for f in rec]
        again = [(f.stamp, f.topic, f.points.tobytes()) for f in rec]
        transforms = rec.static_transforms()
        assert rec.frame_ids
    assert len(reads) == 1
    assert first == again == own[0] and len(first) == 10
    assert [(t.parent, t.child, t.translation.tolist()) for t in transforms] == \
        [(t.parent, t.child, t.translation.tolist()) for t in own[1]]


def test_ros2_mcap_channel_without_a_definition_goes_to_rosbags(tmp_path):
    """A ROS 2 MCAP file with a channel the mcap decoder has no definition for is read by rosbags (which brings
    its store of standard types), as before the mcap reader: here a cloud channel without a schema, which
    rosbags lists as schemaless, so the file has no cloud topic to track."""
    from mcap.writer import Writer

    ts = store("mcap")
    path = tmp_path / "noschema.mcap"
    with open(path, "wb") as fh:
        w = Writer(fh)
        w.start(profile="ros2", library="rptrack-tests")
        cid = w.register_channel(topic="/p", message_encoding="cdr", schema_id=0)
        w.add_message(cid, log_time=T0, publish_time=T0, data=ts.serialize_cdr(pointcloud2(ts, xyz_array(40, 5), T0),
                                                                                PC2))
        w.finish()
    with pytest.raises(RecordingError) as info:
        open_recording(path)
    text = str(info.value)
    assert text.startswith(str(path)) and "no sensor_msgs/PointCloud2 topic" in text and "__schemaless__" in text


@pytest.mark.parametrize("two_topic_bag", ["mcap"], indirect=True)
def test_only_a_bag_folder_of_one_plain_mcap_file_is_read_with_mcap(tmp_path, two_topic_bag):
    """A bag split into several files, or with file compression, stays with rosbags (single_mcap is None)."""
    import shutil

    import yaml

    from rptrack.io.mcap_file import single_mcap

    _kind, folder, _expected = two_topic_bag
    (file,) = folder.glob("*.mcap")
    assert single_mcap(folder) == file
    for change in ("split", "compressed", "sqlite3"):
        copy = tmp_path / change
        shutil.copytree(folder, copy)
        meta = yaml.safe_load((copy / "metadata.yaml").read_text())
        info = meta["rosbag2_bagfile_information"]
        if change == "split":
            info["relative_file_paths"] = [file.name, "second.mcap"]
            shutil.copy(file, copy / "second.mcap")
        elif change == "compressed":
            info["compression_format"] = "zstd"
        else:
            info["storage_identifier"] = "sqlite3"
        (copy / "metadata.yaml").write_text(yaml.safe_dump(meta))
        assert single_mcap(copy) is None, change


def test_ros2_mcap_without_indexes_or_statistics_is_read_front_to_back(tmp_path):
    """A ROS 2 MCAP written without chunk indexes and statistics is whole, not damaged: it is read front to back
    (its CRCs checked), with no warning, and its --start/--duration window still applies."""
    from mcap.writer import IndexType, Writer

    ts = store("mcap")
    msgdef, _ = ts.generate_msgdef(PC2, ros_version=2)
    arrs = [xyz_array(500, i) for i in range(6)]
    path = tmp_path / "plain.mcap"
    with open(path, "wb") as fh:
        w = Writer(fh, chunk_size=4_000, index_types=IndexType.NONE, use_statistics=False)
        w.start(profile="ros2", library="rptrack-tests")
        sid = w.register_schema(name=PC2, encoding="ros2msg", data=msgdef.encode())
        cid = w.register_channel(topic="/p", message_encoding="cdr", schema_id=sid)
        for i, a in enumerate(arrs):
            t = T0 + i * 10**8
            w.add_message(cid, log_time=t, publish_time=t, data=ts.serialize_cdr(pointcloud2(ts, a, t), PC2))
        w.finish()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with open_recording(path) as rec:
            assert type(rec).__name__ == "McapRecording" and rec.linear and not rec.truncated
            assert rec.message_count == 6
            frames = list(rec)
        with open_recording(path, start=0.2, duration=0.25) as rec:
            assert [round(f.stamp - T0 * 1e-9, 3) for f in rec] == [0.2, 0.3, 0.4]
    for f, a in zip(frames, arrs, strict=True):
        np.testing.assert_array_equal(f.points, xyz_of(a))
