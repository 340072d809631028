"""Raw sensor data as drivers write it: wild coordinates (NaN, +-inf, 1e30) through a whole run, the range
gate, the floor histogram, and the readers keeping an organised cloud's image grid."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from rptrack.cli import app
from rptrack.io import RecordingWarning, decode_cloud, decode_fields, open_recording, read_npy, read_pcd, read_ply
from rptrack.io.tum import read_tum
from rptrack.pipeline.ground import floor_level
from rptrack.sim import ground_truth, turtlebot_scenario
from rptrack.sim.bag import _typestore, camera_pose, pointcloud2, tf_static, write_bag
from rptrack.sim.recording import iter_scans

XYZ = [("x", 0, 7, 1), ("y", 4, 7, 1), ("z", 8, 7, 1)]


def write_wild_bag(path: Path, scenario, spoil) -> Path:
    """``scenario`` as an mcap bag (sensor-frame clouds, /tf_static), each cloud passed through ``spoil``."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    ts = _typestore("mcap")
    cam = scenario.cameras[0]
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        tf_conn = w.add_connection("/tf_static", "tf2_msgs/msg/TFMessage", typestore=ts)
        conn = w.add_connection("/cam/points", "sensor_msgs/msg/PointCloud2", typestore=ts)
        stamp0 = scenario.start_stamp
        tf = tf_static(ts, [("world", "cam", camera_pose(cam))], stamp0, False)
        w.write(tf_conn, int(stamp0 * 1e9), ts.serialize_cdr(tf, "tf2_msgs/msg/TFMessage"))
        for k, stamp, scans in iter_scans(scenario, frame="sensor"):
            pts = spoil(scans[0].points.copy(), np.random.default_rng(k))
            msg = pointcloud2(ts, pts, stamp, "cam", False)
            w.write(conn, int(round(stamp * 1e9)), ts.serialize_cdr(msg, "sensor_msgs/msg/PointCloud2"))
    return path


def infinities_and_huge(pts, rng):
    """10 % of the points with a +-inf coordinate, 1 % with a 1e30 one (as some LiDAR drivers write)."""
    n = len(pts)
    bad = rng.choice(n, n // 10, replace=False)
    pts[bad, rng.integers(0, 3, len(bad))] = rng.choice([np.inf, -np.inf], len(bad))
    huge = rng.choice(n, n // 100, replace=False)
    pts[huge, rng.integers(0, 3, len(huge))] = 1e30
    return pts


@pytest.mark.parametrize("profile", ["default", "paper"])
def test_pointcloud2_with_infinities_and_1e30_runs_normally(tmp_path, profile):
    sc = turtlebot_scenario("square", duration=8.0, resolution=(176, 144), seed=3)
    bag = write_wild_bag(tmp_path / "wild", sc, infinities_and_huge)
    out = tmp_path / "est.tum"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RecordingWarning)
        res = CliRunner().invoke(app, ["track", str(bag), "--model", "turtlebot", "--out", str(out), "--profile",
                                       profile], catch_exceptions=False)
    assert res.exit_code == 0, res.output + res.stderr
    assert "Traceback" not in res.output + res.stderr
    line = next(x for x in res.output.splitlines() if x.startswith("raw data: "))
    share = float(line.split("raw data: ")[1].split("%")[0])
    assert 0.6 < share < 1.2  # the 1e30 rows (of the points left after the reader dropped the infinite ones)
    rows = read_tum(out)
    if profile == "default":  # the paper profile's slow validation gives fewer poses on 8 s
        assert len(rows) > 30
    err = np.linalg.norm(rows[:, 1:4] - ground_truth(sc, rows[:, 0])[:, 1:4], axis=1)
    assert len(rows) > 5 and np.median(err) < 0.1


def test_range_gate_is_from_the_sensor(tmp_path):
    """The gate counts from the sensor (its frame's origin), not from the room's."""
    from rptrack.config import TrackerConfig
    from rptrack.pipeline.flying_pixels import RawFilter

    raw = RawFilter(TrackerConfig(input={"max_range": 5.0}).input)
    pts = np.array([[4.9, 0, 0], [5.1, 0, 0], [0, 0, -4.99], [3, 3, 3]], np.float32)
    np.testing.assert_array_equal(raw.mask(pts), [True, False, True, False])
    np.testing.assert_array_equal(raw.mask(pts, origin=(5.0, 0, 0)), [True, True, False, True])
    assert raw.stats.out_of_range == 3 and raw.stats.points == 8


def test_floor_level_ignores_wild_heights():
    rng = np.random.default_rng(0)
    z = np.concatenate([rng.normal(0.0, 0.01, 4000), rng.uniform(0, 2.5, 6000)]).astype(np.float32)
    level, sigma = floor_level(z)
    wild = z.copy()
    wild[::100] = 1e30
    wild[1::10] = np.inf
    wild[2::10] = -np.inf
    wild[3::50] = np.nan
    level2, sigma2 = floor_level(wild)
    assert abs(level) < 0.005 and abs(level2 - level) < 0.005 and abs(sigma2 - sigma) < 0.003
    assert floor_level(np.full(100, 1e30, np.float32)) == (pytest.approx(1e30), 0.0)
    assert floor_level(np.array([np.inf] * 50 + [0.0] * 10)) is None


# --------------------------------------------------------------------------------------------- organised clouds


def test_pointcloud2_organised_grid_with_holes_and_row_padding():
    h, w, pad = 3, 4, 8
    pts = np.arange(h * w * 3, dtype=np.float32).reshape(h * w, 3) + 1
    pts[[1, 6, 11]] = np.nan
    pts[4] = 0.0  # "no return" written as the origin
    rows = np.frombuffer(pts.tobytes(), np.uint8).reshape(h, w * 12)
    data = np.concatenate([rows, np.zeros((h, pad), np.uint8)], axis=1).reshape(-1)
    cloud = decode_cloud(type("Msg", (), dict(fields=XYZ, point_step=12, row_step=w * 12 + pad, width=w, height=h,
                                              data=data, is_bigendian=False))(), stamp=1.0)
    keep = [0, 2, 3, 5, 7, 8, 9, 10]
    np.testing.assert_array_equal(cloud.points, pts[keep])
    assert (cloud.grid.height, cloud.grid.width) == (3, 4)
    np.testing.assert_array_equal(cloud.grid.pixels, keep)
    points, times = decode_fields(XYZ, point_step=12, row_step=w * 12 + pad, width=w, height=h, data=data)
    np.testing.assert_array_equal(points, pts[keep])
    flat = decode_cloud(type("Msg", (), dict(fields=XYZ, point_step=12, row_step=h * w * 12, width=h * w, height=1,
                                             data=pts.tobytes(), is_bigendian=False))(), stamp=1.0)
    assert flat.grid is None  # height 1: unorganised


def test_pcd_ply_npy_organisation(tmp_path):
    h, w = 2, 3
    pts = np.arange(18, dtype=np.float32).reshape(6, 3) + 1
    pts[4] = np.nan
    header = (f"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH {w}\nHEIGHT {h}\n"
              "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS 6\n")
    (tmp_path / "b.pcd").write_bytes((header + "DATA binary\n").encode() + pts.tobytes())
    (tmp_path / "a.pcd").write_text(header + "DATA ascii\n" + "\n".join(" ".join(map(str, p)) for p in pts) + "\n")
    for name in ("a.pcd", "b.pcd"):
        cloud = read_pcd(tmp_path / name)
        assert (cloud.grid.height, cloud.grid.width) == (2, 3)
        np.testing.assert_array_equal(cloud.grid.pixels, [0, 1, 2, 3, 5])
    flat = header.replace(f"WIDTH {w}\nHEIGHT {h}", "WIDTH 6\nHEIGHT 1")
    (tmp_path / "c.pcd").write_bytes((flat + "DATA binary\n").encode() + pts.tobytes())
    assert read_pcd(tmp_path / "c.pcd").grid is None
    np.save(tmp_path / "o.npy", pts.reshape(h, w, 3))
    cloud = read_npy(tmp_path / "o.npy")
    np.testing.assert_array_equal(cloud.grid.pixels, [0, 1, 2, 3, 5])
    np.testing.assert_array_equal(cloud.points, pts[[0, 1, 2, 3, 5]])
    ply = "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n"
    (tmp_path / "p.ply").write_text(ply + "1 2 3\n4 5 6\n")
    assert read_ply(tmp_path / "p.ply").grid is None
    frames = list(open_recording(tmp_path / "o.npy"))
    assert frames[0].grid is not None and len(frames[0].grid.pixels) == 5


def test_organised_sim_bag_round_trip(tmp_path):
    """write_bag(organised=True) publishes a ToF camera's whole image; the reader gives back the same points
    as the unorganised bag, each with its pixel."""
    sc = turtlebot_scenario("square", duration=1.0, resolution=(44, 36), seed=2)
    write_bag(sc, tmp_path / "org", "mcap", organised=True)
    write_bag(sc, tmp_path / "flat", "mcap")
    org, flat = list(open_recording(tmp_path / "org")), list(open_recording(tmp_path / "flat"))
    scans = [s[0] for _, _, s in iter_scans(sc, frame="sensor")]
    assert len(org) == len(flat) == len(scans)
    for a, b, s in zip(org, flat, scans, strict=True):
        np.testing.assert_array_equal(a.points, b.points)
        assert b.grid is None and (a.grid.height, a.grid.width) == (36, 44)
        np.testing.assert_array_equal(a.grid.pixels, s.index)
