"""Placing the sensors of a recording: extrinsics, /tf_static (also rooted at the sensor itself), the floor
found in the first clouds that show one, the per-sensor report and its warnings."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rptrack.io.frames import Frame, StaticTransform
from rptrack.sensors.extrinsics import Extrinsics
from rptrack.sensors.placement import FloorWarning, PlacementError, place_sensors
from rptrack.sensors.transforms import quaternion_of
from rptrack.sim import SpinningLidar, ToFCamera
from rptrack.sim.bag import camera_pose
from rptrack.sim.scene import Room

ROOM = Room()
CAM = ToFCamera.pico_monstar((0.1, 0.1, 2.5), (1.9, 1.9, 0.0), (160, 130))  # tilted 44.5 deg down
LIDAR = SpinningLidar((3.0, 2.5, 1.2), Rotation.from_euler("ZYX", [30.0, 25.0, 0.0], degrees=True).as_matrix(),
                      columns=512)


class FakeRecording:
    """What placement reads of a recording: its path and its /tf_static."""

    def __init__(self, transforms=(), path="rec.mcap"):
        self.path = Path(path)
        self._tfs = list(transforms)

    def static_transforms(self):
        return self._tfs


def tf(parent: str, child: str, parent_t_child: np.ndarray) -> StaticTransform:
    return StaticTransform(parent, child, parent_t_child[:3, 3].copy(), quaternion_of(parent_t_child))


def cloud(sensor, frame_id, stamp=0.0, topic="/points", source="", floor=True) -> Frame:
    pts = sensor.capture(ROOM.objects, np.random.default_rng(int(stamp * 10)), frame="sensor")
    if not floor:  # the floor's returns cut away: a cloud of walls and furniture only
        world = pts.astype(np.float64) @ sensor.rotation.T + sensor.origin
        pts = np.ascontiguousarray(pts[world[:, 2] > 0.05])
    return Frame(pts, stamp, frame_id, topic, source=source)


def place(rec, frames, **kw):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        placement = place_sensors(rec, {f.topic: f for f in frames}, **kw)
    return placement, [str(w.message) for w in caught if issubclass(w.category, FloorWarning)]


def test_floor_search_reports_height_and_tilt():
    placement, warned = place(FakeRecording(), [cloud(CAM, "frames")])
    assert placement.frame_id == "floor" and not warned
    (line,) = placement.lines()
    assert line.startswith("sensor frames: 2.50 m above the floor, tilted 44 deg down (floor found in its cloud: "
                           "camera optical frame"), line
    pose = placement.poses["/points"]
    assert pose[2, 3] == pytest.approx(2.5, abs=0.01)


def test_tf_root_that_is_the_sensor_frame_gets_a_floor():
    """An Ouster's /tf_static holds only os_sensor -> os_lidar (3.6 cm up, turned 180 deg): os_sensor is
    no world; the floor is found under the sensor as without /tf_static."""
    sensor_t_lidar = np.eye(4)
    sensor_t_lidar[:3, :3] = Rotation.from_euler("z", 180, degrees=True).as_matrix()
    sensor_t_lidar[2, 3] = 0.03618
    rec = FakeRecording([tf("os_sensor", "os_lidar", sensor_t_lidar)])
    placement, warned = place(rec, [cloud(LIDAR, "os_lidar")])
    assert placement.frame_id == "floor" and not warned
    assert placement.poses["/points"][2, 3] == pytest.approx(1.2, abs=0.02)
    (line,) = placement.lines()
    assert "1.20 m above the floor, tilted 25 deg down" in line
    assert "/tf_static's root os_sensor is the sensor's own frame, with no floor at z = 0" in line


def test_tf_root_with_the_floor_at_zero_is_kept():
    """A robot's base_footprint (the LiDAR 1.2 m above it, the floor at z = 0) is a frame to track in."""
    base_t_lidar = camera_pose(LIDAR)
    base_t_lidar[:2, 3] = 0.1  # the footprint's origin beside the sensor, on the floor
    rec = FakeRecording([tf("base_footprint", "lidar", base_t_lidar)])
    placement, _ = place(rec, [cloud(LIDAR, "lidar")])
    assert placement.frame_id == "base_footprint"
    np.testing.assert_allclose(placement.poses["/points"], base_t_lidar, atol=1e-9)
    assert placement.lines() == ["sensor lidar: 1.20 m above the floor, tilted 25 deg down (from /tf_static)"]


def test_tf_world_root_and_a_second_sensor():
    side = ToFCamera.pico_monstar((0.1, 4.9, 2.5), (1.9, 1.6, 0.0), (160, 130))
    rec = FakeRecording([tf("world", "cam0", camera_pose(CAM)), tf("world", "cam1", camera_pose(side))])
    frames = [cloud(CAM, "cam0", topic="/a"), cloud(side, "cam1", topic="/b")]
    placement, warned = place(rec, frames)
    assert placement.frame_id == "world" and not warned
    assert placement.lines() == ["sensor cam0: 2.50 m above the floor, tilted 44 deg down (from /tf_static)",
                                 "sensor cam1: 2.50 m above the floor, tilted 34 deg down (from /tf_static)"]
    # Without the world, the second sensor goes through /tf_static to the main one, the floor under the first.
    rec = FakeRecording([tf("cam0", "cam1", np.linalg.inv(camera_pose(CAM)) @ camera_pose(side))])
    placement, _ = place(rec, frames)
    assert placement.frame_id == "floor"
    assert placement.poses["/b"][2, 3] == pytest.approx(2.5, abs=0.02)
    assert placement.lines()[1].startswith("sensor cam1: 2.50 m above the floor, tilted 34 deg down "
                                           "(from /tf_static to cam0)")


def test_world_without_a_floor_at_zero_says_so_and_implausible_heights_warn():
    world_t_cam = camera_pose(CAM)
    world_t_cam[2, 3] = -1.0  # a world whose z = 0 is 3.5 m above the floor: the sensor "below" it
    ext = Extrinsics("map", {"frames": world_t_cam})
    placement, warned = place(FakeRecording(), [cloud(CAM, "frames")], extrinsics=ext)
    assert placement.lines() == ["sensor frames: -1.00 m above z = 0 of frame map, tilted 44 deg down "
                                 "(from the extrinsics file)"]
    assert warned == ["sensor frames: 1.00 m below z = 0 of frame map: the floor is above the sensor; check the "
                      "sensor poses"]
    with pytest.raises(PlacementError, match="--up is for finding the floor"):
        place(FakeRecording(), [cloud(CAM, "frames")], extrinsics=ext, up="-y")


def test_sensor_on_the_floor_warns():
    low = SpinningLidar((3.0, 2.5, 0.07), np.eye(3), columns=512, elevations_deg=tuple(np.linspace(-45, 45, 32)))
    placement, warned = place(FakeRecording(), [cloud(low, "lidar")])
    assert placement.poses["/points"][2, 3] == pytest.approx(0.07, abs=0.02)
    (warning,) = warned
    assert warning.startswith("sensor lidar: only 0.0") and warning.endswith("above the floor (lower than 0.1 m); "
                                                                            "check --up")


def test_up_axis_for_a_sensor_hung_upside_down():
    hung = SpinningLidar((3.0, 2.5, 2.6), Rotation.from_euler("x", 180, degrees=True).as_matrix(), columns=512,
                         elevations_deg=tuple(np.linspace(-45, 45, 32)))
    placement, _ = place(FakeRecording(), [cloud(hung, "lidar")], up="-z")
    assert placement.poses["/points"][2, 3] == pytest.approx(2.6, abs=0.02)
    assert placement.lines()[0].endswith("as given (--up))")


def test_floor_found_in_a_later_frame_names_the_files():
    files = [f"scans/scan_{i:02d}.npy" for i in range(10)]
    frames = [cloud(CAM, "scans", 0.1 * i, source=files[i], floor=i >= 3) for i in range(10)]
    rec = FakeRecording(path="scans")
    placement, warned = place(rec, frames[:1], more=iter(frames[1:]))
    assert warned == [f"{files[0]}, {files[1]}, {files[2]}: no floor plane; the floor is the one in {files[3]}"]
    assert placement.poses["/points"][2, 3] == pytest.approx(2.5, abs=0.01)
    assert placement.lines()[0].startswith("sensor scans: 2.50 m above the floor, tilted 44 deg down (floor found in "
                                           f"its cloud, in {files[3]}")
    # Other topics' frames in between are passed over; ten clouds without a floor end the search.
    empty = [cloud(CAM, "scans", 0.1 * i, source=files[i], floor=False) for i in range(10)]
    other = Frame(np.zeros((5, 3), np.float32), 0.05, "x", "/other")
    with pytest.raises(PlacementError, match=rf"^{files[0]} and the next 9 frames: no floor plane found to align "
                                             r"the frame \(no floor below .*\); give the sensor's up axis \(--up"):
        place(rec, empty[:1], more=iter([other, *empty[1:], frames[5]]))


def test_bag_frames_without_a_floor_are_counted():
    frames = [cloud(CAM, "cam", 0.1 * i, floor=False) for i in range(3)]
    with pytest.raises(PlacementError, match=r"^rec.mcap \[/points\], its first 3 clouds: no floor plane found"):
        place(FakeRecording(), frames[:1], more=iter(frames[1:]))
