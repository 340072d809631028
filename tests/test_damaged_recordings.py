"""Recordings cut off or corrupted (rptrack.io.salvage and the readers' mid-file damage): the frames before
the damage come out equal to the intact file's, one warning names the file and where it broke, a run writes
the poses up to there and ends with that line; nothing readable is a one-line error and a non-zero exit."""

from __future__ import annotations

import functools
import struct
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from rptrack.cli import app
from rptrack.io import RecordingError, RecordingWarning, open_recording
from rptrack.io.scanners import scan_db3, scan_mcap, scan_ros1
from rptrack.io.tum import read_tum
from rptrack.sim import turtlebot_scenario
from rptrack.sim.bag import _typestore, pointcloud2, write_bag
from rptrack.sim.recording import iter_scans

PC2 = "sensor_msgs/msg/PointCloud2"


@functools.cache
def scenario(seconds: float = 3.0):
    return turtlebot_scenario("square", duration=seconds, resolution=(44, 36), seed=2)


@functools.cache
def originals() -> list[np.ndarray]:
    return [s[0].points for _, _, s in iter_scans(scenario(), frame="sensor")]


@pytest.fixture(scope="module")
def bags(tmp_path_factory) -> dict[str, Path]:
    """The same 15 messages as a ROS 1 bag, a ROS 2 sqlite3 file and a ROS 2 mcap file (single files)."""
    root = tmp_path_factory.mktemp("bags")
    write_bag(scenario(), root / "r.bag", "ros1")
    write_bag(scenario(), root / "s", "sqlite3")
    write_bag(scenario(), root / "m", "mcap")
    return {"ros1": root / "r.bag", "sqlite3": root / "s" / "s.db3", "mcap": root / "m" / "m.mcap"}


def read(path: Path):
    """(frames, the recording's broken line, the warnings' texts)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RecordingWarning)
        with open_recording(path) as rec:
            frames = list(rec)
    return frames, rec.broken, [str(w.message) for w in caught if issubclass(w.category, RecordingWarning)]


def assert_prefix(frames):
    """The frames are the intact recording's first ones, point for point."""
    assert len(frames) <= len(originals())
    for f, want in zip(frames, originals(), strict=False):
        np.testing.assert_array_equal(f.points, want)


# A db3 file keeps its first rows in a page written when its table first splits, a good way into the file:
# cut before that page, nothing is readable (an error, as any unreadable file).
CUTS = [(kind, share) for kind in ("ros1", "mcap") for share in (0.3, 0.55, 0.97)] + [
    ("sqlite3", share) for share in (0.55, 0.8, 0.97)]


@pytest.mark.parametrize("kind, share", CUTS)
def test_cut_off_recordings_give_the_frames_before_the_cut(tmp_path, bags, kind, share):
    raw = bags[kind].read_bytes()
    cut = tmp_path / f"cut{bags[kind].suffix}"
    cut.write_bytes(raw[: int(len(raw) * share)])
    frames, broken, said = read(cut)
    assert_prefix(frames)
    assert int(share * 15) - 3 <= len(frames) <= 15  # the whole messages before the cut
    assert len(said) == 1 and said[0].startswith(str(cut)) and "\n" not in said[0]
    if len(frames) < 15 or kind != "sqlite3":  # a db3 cut in its index pages still has all its rows
        assert broken.startswith(str(cut)) and "breaks off at" in broken and "\n" not in broken


@pytest.mark.parametrize("kind", ["ros1", "sqlite3", "mcap"])
def test_nothing_readable_is_an_error(tmp_path, bags, kind):
    raw = bags[kind].read_bytes()
    for size in (0, 5, 200):
        cut = tmp_path / f"cut{size}{bags[kind].suffix}"
        cut.write_bytes(raw[:size])
        with pytest.raises(RecordingError) as info:
            read(cut)
        assert str(info.value).startswith(str(cut)) and "\n" not in str(info.value)


def write_chunked_mcap(path: Path, compression) -> Path:
    """A ROS 2 mcap file with CRC-checked chunks of a few messages each, written with the mcap library."""
    from mcap.writer import Writer

    ts = _typestore("mcap")
    with open(path, "wb") as fh:
        w = Writer(fh, chunk_size=30_000, compression=compression)
        w.start(profile="ros2", library="rptrack-tests")
        text = ts.generate_msgdef(PC2, ros_version=2)[0]
        sid = w.register_schema(name=PC2, encoding="ros2msg", data=text.encode())
        cid = w.register_channel(topic="/p", message_encoding="cdr", schema_id=sid)
        for _, stamp, scans in iter_scans(scenario(), frame="sensor"):
            msg = pointcloud2(ts, scans[0].points, stamp, "cam", False)
            t = int(round(stamp * 1e9))
            w.add_message(cid, log_time=t, publish_time=t, data=ts.serialize_cdr(msg, PC2))
        w.finish()
    return path


def mcap_chunks(raw: bytes) -> list[int]:
    pos, out = 8, []
    while pos < len(raw) and raw[pos] != 0x0F:
        if raw[pos] == 0x06:
            out.append(pos)
        pos += 9 + struct.unpack_from("<Q", raw, pos + 1)[0]
    return out


@pytest.mark.parametrize("compression", ["NONE", "ZSTD", "LZ4"])
@pytest.mark.parametrize("cut", [False, True])
def test_corrupt_mcap_chunk(tmp_path, compression, cut):
    """A corrupt chunk (its CRC or its compression fails) ends the recording there, whether the file is whole
    (the regular reader) or also cut off (no summary: the salvage reader)."""
    from mcap.writer import CompressionType

    path = write_chunked_mcap(tmp_path / "c.mcap", getattr(CompressionType, compression))
    raw = bytearray(path.read_bytes())
    chunks = mcap_chunks(bytes(raw))
    assert len(chunks) >= 4
    bad = chunks[2]
    raw[bad + 300:bad + 360] = b"\x55" * 60
    end = mcap_chunks(bytes(raw))[-1] + 40 if cut else len(raw)
    path.write_bytes(bytes(raw[:end]))
    frames, broken, said = read(path)
    assert_prefix(frames)
    before = sum(1 for f in originals()[: len(frames)])  # the frames of the two good chunks
    assert 2 <= before == len(frames) < 15
    assert "breaks off at" in broken and len(said) == 1


def test_corrupt_compressed_ros1_chunk(tmp_path):
    from rosbags.rosbag1 import Writer

    ts = _typestore("ros1")
    path = tmp_path / "bz.bag"
    writer = Writer(path)
    writer.set_compression(Writer.CompressionFormat.BZ2)
    writer.chunk_threshold = 20_000  # several chunks (rosbags: 1 MiB)
    with writer:
        conn = writer.add_connection("/p", PC2, typestore=ts)
        for _, stamp, scans in iter_scans(scenario(), frame="sensor"):
            msg = pointcloud2(ts, scans[0].points, stamp, "cam", True)
            writer.write(conn, int(round(stamp * 1e9)), ts.serialize_ros1(msg, PC2))
    raw = bytearray(path.read_bytes())
    starts = [i for i in range(len(raw)) if raw.startswith(b"compression=bz2", i)]
    assert len(starts) >= 4
    raw[starts[2] + 200:starts[2] + 260] = b"\x55" * 60
    path.write_bytes(bytes(raw))
    frames, broken, said = read(path)
    assert_prefix(frames)
    assert 2 <= len(frames) < 15 and "breaks off at" in broken and len(said) == 1
    path.write_bytes(bytes(raw[: starts[-1]]))  # and cut off: no index, read front to back
    frames2, broken2, _ = read(path)
    assert len(frames2) == len(frames) and "breaks off at" in broken2


def test_killed_recorder_leaves_a_folder_without_metadata(tmp_path, bags):
    folder = tmp_path / "rec"
    folder.mkdir()
    raw = bags["mcap"].read_bytes()
    (folder / "rec_0.mcap").write_bytes(raw[: len(raw) // 2])
    frames, broken, said = read(folder)
    assert_prefix(frames)
    assert 3 <= len(frames) < 15 and "no metadata.yaml" in said[0] and str(folder / "rec_0.mcap") in broken


def test_track_writes_the_poses_before_the_damage(tmp_path):
    sc = turtlebot_scenario("square", duration=10.0, resolution=(176, 144), seed=4)
    write_bag(sc, tmp_path / "full", "mcap")
    raw = (tmp_path / "full" / "full.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(raw[: int(len(raw) * 0.6)])
    out = tmp_path / "est.tum"
    runner = CliRunner()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RecordingWarning)
        res = runner.invoke(app, ["track", str(cut), "--model", "turtlebot", "--out", str(out)],
                            catch_exceptions=False)
    assert res.exit_code == 0, res.output + res.stderr
    last = res.output.strip().splitlines()[-1]
    assert last.startswith(f"warning: {cut} breaks off at the message after +") and "tracked up to there" in last
    rows = read_tum(out)
    t_cut = float(last.split("+")[1].split(" s")[0])
    assert len(rows) > 20 and rows[-1, 0] - sc.start_stamp <= t_cut + 1e-6
    nothing = tmp_path / "nothing.mcap"
    nothing.write_bytes(raw[:300])
    res = runner.invoke(app, ["track", str(nothing), "--model", "turtlebot", "--out", str(tmp_path / "n.tum")])
    assert res.exit_code != 0
    err = res.stderr.strip()
    assert err.startswith("rptrack: error:") and len(err.splitlines()) == 1 and str(nothing) in err


@st.composite
def damage(draw):
    kind = draw(st.sampled_from(["ros1", "sqlite3", "mcap"]))
    share = draw(st.floats(0.0, 1.0))
    flips = draw(st.lists(st.tuples(st.floats(0.0, 1.0), st.integers(0, 255)), max_size=6))
    return kind, share, flips


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(damage())
def test_any_damage_gives_frames_or_one_error(tmp_path, bags, case):
    """Cut anywhere and with bytes overwritten anywhere: the reader gives frames of finite points (the
    intact ones when only cut) or a RecordingError, and nothing else; the scanners stop with their Damage."""
    kind, share, flips = case
    raw = bytearray(bags[kind].read_bytes())
    raw = raw[: int(len(raw) * share)]
    for where, value in flips:
        if raw:
            raw[int(where * (len(raw) - 1))] = value
    path = tmp_path / f"d{bags[kind].suffix}"
    path.write_bytes(bytes(raw))
    try:
        frames, _, _ = read(path)
    except RecordingError as err:
        assert str(err).startswith(str(path)) and "\n" not in str(err)
        return
    for f in frames:
        assert np.isfinite(f.points).all()
    if not flips:
        assert_prefix(frames)
    scan = {"ros1": scan_ros1, "sqlite3": scan_db3, "mcap": scan_mcap}[kind]
    from rptrack.io.scanners import Damage

    try:
        for _ in scan(path):
            pass
    except Damage:
        pass
