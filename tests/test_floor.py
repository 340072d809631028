"""The floor under a sensor with no pose, whatever its mounting: simulated rooms with known sensor poses
(walls, a ceiling, furniture), the up-axis override, and real scans from ../shared/realdata."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rptrack.sensors.floor import FloorNotFound, find_floor, floor_alignment, floor_at_zero, parse_up
from rptrack.sensors.transforms import apply
from rptrack.sim import RosetteLidar, SpinningLidar, ToFCamera
from rptrack.sim.bag import camera_pose
from rptrack.sim.scene import Room

REALDATA = Path(__file__).parents[1].parent / "shared" / "realdata"
ROOM = Room()  # 6 x 5 x 2.8 m, walls, ceiling, a door, a table, a cabinet and a chair


def capture(sensor) -> tuple[np.ndarray, np.ndarray]:
    """The sensor's cloud in its own frame and its true world_T_sensor."""
    return sensor.capture(ROOM.objects, np.random.default_rng(0), frame="sensor"), camera_pose(sensor)


def true_tilt(world_t_sensor: np.ndarray, forward: int) -> float:
    """Degrees the sensor axis ``forward`` (0 x, 2 z) points below the horizontal."""
    return float(np.degrees(np.arcsin(-world_t_sensor[2, :3][forward])))


def camera(position, tilt_deg, yaw_deg, roll_deg=0.0, size=(160, 130)) -> ToFCamera:
    """A pico Monstar at ``position`` looking along ``yaw`` and ``tilt`` degrees down, rolled about its axis."""
    t, y = np.radians(tilt_deg), np.radians(yaw_deg)
    forward = np.array([np.cos(y) * np.cos(t), np.sin(y) * np.cos(t), -np.sin(t)])
    cam = ToFCamera.pico_monstar(position, np.asarray(position) + forward, size)
    return ToFCamera(cam.position, cam.rotation @ Rotation.from_euler("z", roll_deg, degrees=True).as_matrix(),
                     width=size[0], height=size[1])


def assert_found(floor, world_t_sensor, forward: int):
    up_true = world_t_sensor[:3, :3].T @ [0.0, 0.0, 1.0]
    assert floor.height == pytest.approx(world_t_sensor[2, 3], abs=0.02)
    assert np.degrees(np.arccos(np.clip(floor.normal @ up_true, -1, 1))) < 1.0
    assert floor.tilt == pytest.approx(true_tilt(world_t_sensor, forward), abs=1.0)


@pytest.mark.parametrize(("position", "tilt", "yaw"), [
    ((0.1, 0.1, 2.5), 44.5, 45.0),  # the corner camera of the demo
    ((0.1, 2.5, 2.5), 35.0, 0.0),  # high on the west wall, looking at the east wall and the cabinet
    ((5.9, 4.9, 1.2), 15.0, -140.0),  # low in the north-east corner, the ceiling and two walls in view
    ((3.0, 0.2, 2.7), 65.0, 90.0),  # under the ceiling, steeply down
])
def test_camera_optical_frame_found_without_a_frame_id(position, tilt, yaw):
    """An optical frame (z forward, y down) whose id says nothing: the floor, not a wall or the ceiling."""
    pts, world_t_sensor = capture(camera(position, tilt, yaw))
    floor = find_floor(pts)
    assert floor.mounting.name.startswith("camera optical frame")
    assert_found(floor, world_t_sensor, forward=2)
    # In the aligned frame the floor is z = 0 and the ceiling 2.8 m up; the sensor is above the origin.
    floor_t_sensor = floor_alignment(pts)
    world = apply(floor_t_sensor, pts).astype(np.float64)
    assert abs(np.median(world[np.abs(world[:, 2]) < 0.05, 2])) < 0.005
    assert world[:, 2].min() > -0.1 and world[:, 2].max() < 2.85
    np.testing.assert_allclose(floor_t_sensor[:2, 3], [0, 0], atol=1e-9)
    assert floor_t_sensor[2, 3] == pytest.approx(position[2], abs=0.02)


def test_rolled_camera_and_the_aligned_frame_looks_along_x():
    pts, world_t_sensor = capture(camera((0.1, 0.1, 2.3), 40.0, 30.0, roll_deg=6.0))
    floor = find_floor(pts)
    assert_found(floor, world_t_sensor, forward=2)
    assert abs(floor.roll) == pytest.approx(6.0, abs=1.0)
    # x of the floor frame is the optical axis projected on the floor: yaw 30 deg in the world.
    floor_t_sensor = floor_alignment(pts)
    x_world = world_t_sensor[:3, :3] @ np.linalg.inv(floor_t_sensor)[:3, 0]
    assert np.degrees(np.arctan2(x_world[1], x_world[0])) == pytest.approx(30.0, abs=1.0)


@pytest.mark.parametrize(("position", "pitch", "roll"), [
    ((3.0, 2.5, 1.2), 25.0, 3.0),
    ((1.0, 1.0, 0.4), -10.0, 0.0),  # low, tilted up: the floor close by, the ceiling far
    ((1.5, 1.0, 2.2), 40.0, -4.0),
])
def test_tilted_spinning_lidar(position, pitch, roll):
    rot = Rotation.from_euler("ZYX", [30.0, pitch, roll], degrees=True).as_matrix()
    pts, world_t_sensor = capture(SpinningLidar(position, rot, columns=512))
    floor = find_floor(pts)
    assert floor.mounting.name.startswith("upright")
    assert_found(floor, world_t_sensor, forward=0)
    assert floor.tilt == pytest.approx(pitch, abs=1.0)


def test_livox_looking_down_from_a_corner():
    pts, world_t_sensor = capture(RosetteLidar.avia((0.2, 0.3, 2.6), (3.5, 3.0, 0.0)))
    floor = find_floor(pts)
    assert_found(floor, world_t_sensor, forward=0)


WIDE = tuple(np.linspace(-45.0, 45.0, 32))  # an OS0-like 90-degree spinning LiDAR


def test_up_axis_override_for_a_lidar_hung_upside_down():
    """Under the ceiling, upside down, a LiDAR sees the ceiling 20 cm 'below' it as an upright one sees a
    floor close under it: the search takes that; the stated up axis finds the real floor 2.6 m below."""
    rot = Rotation.from_euler("ZYX", [20.0, 0.0, 180.0], degrees=True).as_matrix()
    pts, world_t_sensor = capture(SpinningLidar((3.0, 2.5, 2.6), rot, columns=512, elevations_deg=WIDE))
    guessed = find_floor(pts)
    assert guessed.height == pytest.approx(0.2, abs=0.03)  # the ceiling
    floor = find_floor(pts, up="-z")
    assert_found(floor, world_t_sensor, forward=0)
    assert floor.mounting.name == "as given (--up)"
    # An up axis along which everything lies above the sensor (a camera sees nothing behind it).
    pts, _ = capture(camera((0.1, 2.5, 1.5), 0.0, 0.0))
    with pytest.raises(FloorNotFound, match=r"no floor below the sensor along up axis z: the level plane is "
                                            r"5\.90 m above it \(a ceiling\?\); is the up axis right"):
        find_floor(pts, up="z")


def test_up_axis_override_for_a_camera_on_its_side():
    """A camera turned 90 degrees about its optical axis, between the north and the south wall: the search
    takes the south wall for a level camera's floor (a level camera in a 5 m high hall sees the same); its
    stated up axis, -x, finds the real floor."""
    pts, world_t_sensor = capture(camera((0.1, 2.5, 2.0), 40.0, 0.0, roll_deg=90.0))
    np.testing.assert_allclose(world_t_sensor[:3, :3].T @ [0, 0, 1],
                               [-np.cos(np.radians(40)), 0, -np.sin(np.radians(40))], atol=1e-6)
    assert find_floor(pts).height == pytest.approx(2.5, abs=0.02)  # a side wall
    floor = find_floor(pts, up="-x")
    assert_found(floor, world_t_sensor, forward=2)


def test_parse_up():
    np.testing.assert_array_equal(parse_up("-y"), [0, -1, 0])
    np.testing.assert_array_equal(parse_up("Z"), [0, 0, 1])
    assert parse_up(None) is None
    for bad in ("w", "", "xy", [0, 0, 0], [1, 2]):
        with pytest.raises(ValueError, match="up axis"):
            parse_up(bad)


def test_no_floor_in_view():
    """A camera looking up at the ceiling sees no floor: an error saying so, not a wall taken for it."""
    pts, _ = capture(camera((3.0, 2.5, 1.2), -60.0, 30.0))
    with pytest.raises(FloorNotFound, match="no floor below the sensor"):
        find_floor(pts)
    assert floor_alignment(pts) is None
    with pytest.raises(FloorNotFound, match="too few points"):
        find_floor(np.zeros((10, 3), np.float32))


def test_floor_at_zero_in_a_world_frame():
    pts, world_t_sensor = capture(camera((0.1, 0.1, 2.5), 44.5, 45.0))
    assert floor_at_zero(apply(world_t_sensor, pts))
    lifted = world_t_sensor.copy()
    lifted[2, 3] += 0.5
    assert not floor_at_zero(apply(lifted, pts))  # the floor at z = 0.5
    assert not floor_at_zero(pts)  # the sensor's own frame


# Real scans: (file, height range m, tilt range deg) of the sensors that see a floor, read off the clouds
# (the floor plane's points, the ceiling and walls around it); Kinect floors bend by a few cm with range.
REAL_FLOORS = [
    ("nebula_pcd/vlp32_1713492677464078412.pcd", (0.26, 0.35), (-3, 3)),  # Velodyne VLP-32 on a low mount
    ("nebula_pcd/qt64_1673401196087570870.pcd", (0.80, 0.90), (-6, 0)),  # Hesai QT64 on a desk
    ("nebula_pcd/qt128_1730273789174759609.pcd", (0.05, 0.15), (-3, 3)),  # Hesai QT128 on the floor
    ("nebula_pcd/xt16_1732848128093928016.pcd", (0.72, 0.85), (-3, 3)),  # Hesai XT16
    ("nebula_pcd/vls128_1585897255376374245.pcd", (1.90, 2.20), (-3, 3)),  # Velodyne VLS-128 on a car: the road
    ("pcl_testdata/five_people.pcd", (1.20, 1.45), (3, 8)),  # Kinect (optical frame), five people on the floor
    ("pcl_testdata/office1.pcd", (1.30, 1.50), (-3, 3)),  # Kinect, an office
    ("pcl_testdata/grabber_sequences/frame_20121214T142255.814212.pcd", (0.60, 0.80), (40, 50)),  # Kinect
    ("pointcloudset_test_mcap/test.mcap", (0.72, 0.82), (-3, 3)),  # Ouster OS1-64, level, the floor far off
]


def real_cloud(rel: str):
    from rptrack.io import open_recording

    path = REALDATA / rel
    if not path.exists():
        pytest.skip(f"{path} is not here")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with open_recording(path) as rec:
            return next(iter(rec))


@pytest.mark.parametrize(("rel", "height", "tilt"), REAL_FLOORS, ids=[Path(r[0]).stem[:12] for r in REAL_FLOORS])
def test_real_scans_floor(rel, height, tilt):
    frame = real_cloud(rel)
    floor = find_floor(frame.points)
    assert height[0] <= floor.height <= height[1], floor
    assert tilt[0] <= floor.tilt <= tilt[1], floor
    camera_frame = rel.startswith("pcl_testdata")  # Kinect clouds are in the optical frame
    assert floor.mounting.name.startswith("camera optical frame" if camera_frame else "upright")


@pytest.mark.parametrize("rel", ["nebula_pcd/40p_1673400149711850138.pcd", "nebula_pcd/64_1673403880898440686.pcd"])
def test_real_scans_without_a_visible_floor(rel):
    """Pandar 40P and 64 on a desk among desks: the floor is hidden; nothing else is taken for it."""
    with pytest.raises(FloorNotFound, match="no floor below the sensor"):
        find_floor(real_cloud(rel).points)


def test_tracker_ground_plane_waits_for_a_frame_with_a_floor():
    """In a z-up frame, a first frame of walls and furniture only (the floor cut away) gives no ground plane
    (its lowest plane is a wall's foot); the next frame with the floor gives it."""
    from rptrack.config import GroundConfig
    from rptrack.pipeline.ground import GroundRemoval

    pts, world_t_sensor = capture(camera((0.1, 0.1, 2.5), 44.5, 45.0))
    world = apply(world_t_sensor, pts)
    walls = np.ascontiguousarray(world[world[:, 2] > 0.05])
    ground = GroundRemoval(GroundConfig())
    assert ground.process(walls) is walls and ground.plane is None and ground.rejected == 1
    kept = ground.process(world)
    normal, offset = ground.plane
    assert normal[2] > 0.999 and abs(offset) < 0.02
    assert len(kept) < 0.6 * len(world) and kept[:, 2].min() > 0.1
