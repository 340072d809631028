"""The simulator must be right before it can judge the tracker: exact ray hits, the stated noise, real
occlusion, paths that do what their names say, and recordings that repeat with their seed."""

import inspect

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from rptrack.sim import (
    Box,
    Cylinder,
    Plane,
    Robot,
    Room,
    Scenario,
    ToFCamera,
    box_robot_scenario,
    corner_camera,
    ground_truth,
    iter_frames,
    nearest_hits,
    simulate,
    square_path,
    static_path,
    turtlebot_scenario,
)
from rptrack.sim.paths import wrap_angle


def unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


# --- geometry ------------------------------------------------------------------------------------------


def test_ray_axis_aligned_box_distances():
    box = Box.from_bounds((1, -1, -1), (3, 1, 1))
    dirs = unit([[1, 0, 0], [1, 0.25, 0], [0, 1, 0], [-1, 0, 0], [1, 1.5, 0]])
    t = box.intersect((0, 0, 0), dirs)
    assert t[0] == pytest.approx(1.0)
    assert t[1] == pytest.approx(np.hypot(1, 0.25))  # enters the x = 1 face at y = 0.25
    assert np.isinf(t[2]) and np.isinf(t[3])  # beside it, pointing away
    assert np.isinf(t[4])  # passes the x = 1 face at y = 1.5, outside
    # From inside, a ray meets the face it leaves through.
    assert box.intersect((2, 0, 0), unit([[1, 0, 0]]))[0] == pytest.approx(1.0)


def test_ray_yawed_box_uses_its_rotation():
    box = Box((2, 0, 0), (2, 1, 1), yaw=np.pi / 2)  # long side along world y after the yaw
    assert box.intersect((0, 0, 0), unit([[1, 0, 0]]))[0] == pytest.approx(1.5)
    assert box.intersect((2, -5, 0), unit([[0, 1, 0]]))[0] == pytest.approx(4.0)
    box45 = Box((3, 0, 0), (1, 1, 1), yaw=np.pi / 4)  # a diamond: the corner faces the ray
    assert box45.intersect((0, 0, 0), unit([[1, 0, 0]]))[0] == pytest.approx(3 - np.sqrt(0.5))


def test_ray_cylinder_distances():
    cyl = Cylinder((3, 0, 0.5), radius=0.5, height=1.0)
    origins = np.array([[0, 0, 0.5], [0, 0.3, 0.5], [3, 0, 5], [0, 0, 1.2], [0, 0, 2], [3, 0, 0.5]])
    dirs = unit([[1, 0, 0], [1, 0, 0], [0, 0, -1], [1, 0, 0], [3, 0, -1], [0, 1, 0]])
    t = cyl.intersect(origins, dirs)
    assert t[0] == pytest.approx(2.5)
    assert t[1] == pytest.approx(3 - np.sqrt(0.25 - 0.09))  # chord at 0.3 m off the axis
    assert t[2] == pytest.approx(4.0)  # top cap
    assert np.isinf(t[3])  # over the top
    assert t[4] == pytest.approx(np.sqrt(10))  # above the side at x = 2.5, lands on the cap at x = 3
    assert t[5] == pytest.approx(0.5)  # from the axis out through the side


def test_plane_hits_only_in_front():
    plane = Plane((0, 0, 0), (0, 0, 1))
    t = plane.intersect((0, 0, 2), unit([[0, 0, -1], [0, 0, 1], [1, 0, 0], [1, 0, -1]]))
    assert t[0] == pytest.approx(2.0) and np.isinf(t[1]) and np.isinf(t[2])
    assert t[3] == pytest.approx(2 * np.sqrt(2))


@settings(max_examples=200, deadline=None)
@example(size=(1.0, 1.0, 0.1), yaw=0.0, direction=(0.21875, 5.960464477539063e-08, 0.05), radius=0.21875)
@example(size=(1.0, 1.0, 1.0), yaw=0.0, direction=(1.0, 1.0, 1.0), radius=0.5)  # through corner and rim
@given(
    size=st.tuples(*[st.floats(0.1, 2.0)] * 3),
    yaw=st.floats(-np.pi, np.pi),
    direction=st.tuples(*[st.floats(-1, 1)] * 3).filter(lambda v: np.linalg.norm(v) > 0.1),
    radius=st.floats(0.05, 1.0),
)
def test_hits_lie_on_the_surface(size, yaw, direction, radius):
    """A ray aimed at a solid's centre from outside lands on its surface, nearer than the centre."""
    center = np.array([0.3, -0.2, 0.5])
    d = unit(direction)
    origin = center - 6 * d
    box = Box(tuple(center), size, yaw)
    t = box.intersect(origin, d[None])[0]
    assert t < 6
    local = ((origin + t * d) - center) @ box.rotation
    assert np.max(np.abs(local) / (np.asarray(size) / 2)) == pytest.approx(1.0, abs=1e-9)
    cyl = Cylinder(tuple(center), radius, size[2])
    t = cyl.intersect(origin, d[None])[0]
    p = origin + t * d - center
    on_side = np.isclose(np.hypot(p[0], p[1]), radius) and abs(p[2]) <= size[2] / 2 + 1e-9
    on_cap = np.isclose(abs(p[2]), size[2] / 2) and np.hypot(p[0], p[1]) <= radius + 1e-9
    assert t < 6 and (on_side or on_cap)


def test_nearest_hit_is_the_occluder():
    near, far = Box.from_bounds((1, -1, -1), (2, 1, 1)), Box.from_bounds((5, -1, -1), (6, 1, 1))
    dist, ids = nearest_hits([far, near], (0, 0, 0), unit([[1, 0, 0], [0, 1, 0]]))
    assert dist[0] == pytest.approx(1.0) and ids[0] == 1
    assert np.isinf(dist[1]) and ids[1] == -1


# --- camera ---------------------------------------------------------------------------------------------


def down_camera(**kwargs):
    kwargs.setdefault("width", 176)
    kwargs.setdefault("height", 144)
    return ToFCamera.looking_at((0, 0, 2), (0, 0, 0), **kwargs)


def test_camera_down_sees_floor_with_stated_noise():
    floor = Plane((0, 0, 0), (0, 0, 1))
    cam = down_camera()
    pts = cam.capture([floor], np.random.default_rng(1)).astype(np.float64)
    assert len(pts) == cam.n_pixels  # every pixel returns, all in range
    # Noise is along the ray: recover each point's range error and divide by the stated sigma.
    ray = pts - cam.origin
    cos = -ray[:, 2] / np.linalg.norm(ray, axis=1)
    true_range = 2.0 / cos
    err = -pts[:, 2] / cos
    z_score = err / (0.005 * true_range + 0.005)
    assert abs(np.mean(pts[:, 2])) < 1e-3
    assert np.std(z_score) == pytest.approx(1.0, abs=0.03)
    centre = np.hypot(pts[:, 0], pts[:, 1]) < 0.2
    assert np.std(pts[centre, 2]) == pytest.approx(0.005 * 2 + 0.005, rel=0.15)
    # The footprint follows the field of view: 100 x 85 degrees from 2 m.
    assert np.max(np.abs(pts[:, 0])) == pytest.approx(2 * np.tan(np.radians(50)), rel=0.03)
    assert np.max(np.abs(pts[:, 1])) == pytest.approx(2 * np.tan(np.radians(42.5)), rel=0.03)


def test_camera_without_noise_is_exact_and_float32():
    cam = down_camera(noise_rel=0.0, noise_abs=0.0)
    pts = cam.capture([Box.from_bounds((-9, -9, -1), (9, 9, 0))], rng=0)
    assert pts.dtype == np.float32 and pts.shape == (cam.n_pixels, 3)
    assert np.max(np.abs(pts[:, 2])) < 1e-5


@pytest.mark.parametrize("block_first", [False, True])
def test_occluded_points_are_not_seen(block_first):
    wall = Box.from_bounds((5, -5, -1), (5.1, 5, 3))
    block = Box.from_bounds((2, -0.3, 0.7), (2.5, 0.3, 1.3))
    cam = ToFCamera.looking_at((0, 0, 1), (5, 0, 1), width=176, height=144, noise_rel=0, noise_abs=0,
                               max_range=10)
    objects = [block, wall] if block_first else [wall, block]
    pts, ids = cam.capture(objects, rng=0, return_ids=True)
    ids = 1 - ids if block_first else ids  # 0: wall, 1: block
    on_wall = pts[ids == 0]
    # The block's front face (x = 2, half-size 0.3) shadows |y|, |z - 1| < 0.75 on the wall at x = 5.
    in_shadow = (np.abs(on_wall[:, 1]) < 0.7) & (np.abs(on_wall[:, 2] - 1) < 0.7)
    assert not np.any(in_shadow)
    assert np.sum(np.abs(on_wall[:, 1]) > 0.8) > 100
    assert np.allclose(pts[ids == 1][:, 0], 2.0, atol=1e-4)
    # Without the block the same pixels see the wall.
    free = cam.capture([wall], rng=0)
    assert np.any((np.abs(free[:, 1]) < 0.7) & (np.abs(free[:, 2] - 1) < 0.7))


def test_camera_cast_matches_brute_force_nearest_hits():
    """The camera skips rays that cannot reach small objects; that must not change a single hit."""
    cam = corner_camera((176, 144))
    objects = [*Room().objects, Robot.turtlebot().at(1.7, 1.7, 0.0), Robot.box().at(2.5, 2.0, 0.7)]
    hits = cam.cast(objects)
    dist, ids = nearest_hits(objects, cam.origin, cam.rays_world)
    assert np.array_equal(hits.ids, ids) and np.array_equal(hits.dist, dist)
    assert np.sum(ids == len(objects) - 2) > 40 and np.sum(ids == len(objects) - 1) > 40
    # Casting the static part first and the robots on top of it gives the same result.
    chained = cam.cast(objects[-2:], base=cam.cast(objects[:-2]))
    assert np.array_equal(chained.ids, ids) and np.array_equal(chained.dist, dist)


def test_room_door_is_an_opening():
    walls = [s for s in Room().objects if s.name.startswith("wall")]
    dirs = unit([[0, -1, 0]])
    through_door = [w.intersect((3.55, 1.0, 1.0), dirs)[0] for w in walls]
    beside_door = [w.intersect((1.5, 1.0, 1.0), dirs)[0] for w in walls]
    above_door = [w.intersect((3.55, 1.0, 2.3), dirs)[0] for w in walls]
    assert np.all(np.isinf(through_door))
    assert min(beside_door) == pytest.approx(1.0) and min(above_door) == pytest.approx(1.0)


def test_dropout_fraction():
    floor = [Plane()]
    full = len(down_camera().capture(floor, rng=0))
    kept = len(down_camera(dropout=0.3).capture(floor, rng=0))
    assert kept / full == pytest.approx(0.7, abs=0.015)


def test_range_limits():
    floor = [Plane()]
    assert len(down_camera(max_range=1.9).capture(floor, rng=0)) == 0
    pts = down_camera(max_range=2.5, noise_rel=0, noise_abs=0).capture(floor, rng=0)
    assert 0 < len(pts) < 176 * 144
    assert np.max(np.linalg.norm(pts - np.array([0, 0, 2]), axis=1)) <= 2.5 + 1e-5


def test_sensor_frame_matches_world_frame():
    cam = corner_camera((176, 144))
    objects = Room().objects
    world = cam.capture(objects, rng=5)
    sensor = cam.capture(objects, rng=5, frame="sensor")
    assert np.allclose(cam.to_sensor(world), sensor, atol=1e-4)
    assert np.all(sensor[:, 2] > 0)  # optical frame: z forward


def test_camera_rejects_bad_rotation():
    with pytest.raises(ValueError):
        ToFCamera((0, 0, 0), np.ones((3, 3)))


def test_room_points_stay_inside_the_room():
    cam = corner_camera((176, 144))
    pts = cam.capture(Room().objects, rng=0)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    assert np.all(lo > -0.1) and np.all(hi < np.array([6.1, 5.1, 2.9]))
    assert np.mean(np.abs(pts[:, 2]) < 0.05) > 0.3  # mostly floor


# --- paths ----------------------------------------------------------------------------------------------


def test_square_path_reaches_its_corners_and_faces_forward():
    path = square_path(center=(1.7, 1.7), side=1.0, speed=0.25, initial_wait=1.0, turn_rate=1.0)
    corners = [(2.2, 1.2), (2.2, 2.2), (1.2, 2.2), (1.2, 1.2)]
    side_time, turn_time = 4.0, np.pi / 2
    assert np.allclose(path(0.0), (1.2, 1.2, 0.0))
    assert np.allclose(path(0.99), (1.2, 1.2, 0.0))  # standing before it starts
    assert path.period == pytest.approx(4 * (side_time + turn_time))
    for k, corner in enumerate(corners):
        arrive = 1.0 + (k + 1) * side_time + k * turn_time
        assert np.allclose(path(arrive)[:2], corner)
        assert np.allclose(path(arrive + turn_time)[:2], corner)  # turns on the spot
        assert abs(wrap_angle(path(arrive + turn_time)[2] - (k + 1) * np.pi / 2)) < 1e-9
    t = np.linspace(1.0, 60.0, 5000)
    xyyaw = path(t)
    assert np.allclose(np.max(np.abs(xyyaw[:, :2] - 1.7), axis=1), 0.5)  # always on the perimeter
    v = np.gradient(xyyaw[:, :2], t, axis=0)
    speed = np.linalg.norm(v, axis=1)
    driving = (speed > 0.2) & np.r_[True, (np.diff(xyyaw[:, 2]) == 0)]
    heading = np.arctan2(v[driving, 1], v[driving, 0])
    assert np.max(np.abs(wrap_angle(heading - xyyaw[driving, 2]))) < 1e-3
    assert np.max(speed) == pytest.approx(0.25, rel=0.01)


def test_stop_and_go_stands_still_for_the_stop():
    sc = turtlebot_scenario("stop_and_go", stop_duration=12.0)
    gt = simulate(sc).ground_truth
    still = np.r_[False, np.all(np.diff(gt[:, 1:], axis=0) == 0, axis=1)]
    still[gt[:, 0] <= sc.path.initial_wait] = False
    runs, start = [], None
    for i, s in enumerate(still):
        if s and start is None:
            start = i - 1
        if not s and start is not None:
            runs.append((start, i - 1))
            start = None
    longest = max(runs, key=lambda r: r[1] - r[0])
    assert gt[longest[1], 0] - gt[longest[0], 0] == pytest.approx(12.0, abs=1 / sc.rate_hz + 1e-9)
    assert np.allclose(gt[longest[0], 1:3], (1.7, 1.2))  # halfway along the first side
    assert longest[0] > 5 and longest[1] < len(gt) - 5  # moves before and after
    assert not sc.path.moving(gt[longest[0], 0] + 6.0)
    assert sc.path.moving(gt[longest[1], 0] + 1.0)


def test_static_path_never_moves():
    path = static_path(2.0, 1.5, 0.4)
    t = np.linspace(0, 100, 50)
    assert np.allclose(path(t), (2.0, 1.5, 0.4)) and not np.any(path.moving(t))


def test_leave_reenter_loses_and_regains_the_robot():
    rec = simulate(turtlebot_scenario("leave_reenter"))
    vis = rec.visible
    first_lost = np.argmin(vis)
    assert vis[0] and not vis[first_lost]
    assert np.any(vis[first_lost:])  # comes back
    back = first_lost + np.argmax(vis[first_lost:])
    assert rec.ground_truth[back, 0] - rec.ground_truth[first_lost, 0] > 8.0  # away for a while
    assert np.all(rec.robot_points[~vis] <= 20)
    # While it is away it is through the door, behind the wall (y < 0), or on its way there.
    assert np.all(rec.ground_truth[~vis, 2] < 0.2)


@pytest.mark.parametrize("path", ["square", "circle", "stop_and_go", "static"])
@pytest.mark.parametrize("shape", ["cylinder", "box"])
def test_presets_keep_the_robot_in_view(path, shape):
    rec = simulate(turtlebot_scenario(path, shape=shape))
    assert len(rec) == rec.scenario.n_frames > 20
    assert rec.visible.all() and rec.robot_points.min() > 40
    cam = rec.scenario.cameras[0]
    distance = np.linalg.norm(rec.ground_truth[:, 1:4] - cam.origin, axis=1)
    assert distance.min() > 2.0 and distance.max() < 4.5


# --- recordings -----------------------------------------------------------------------------------------


def test_recording_shapes_and_ground_truth():
    sc = turtlebot_scenario("square", duration=6.0, start_stamp=1000.0)
    rec = simulate(sc)
    assert len(rec.frames) == 30 and rec.ground_truth.shape == (30, 5)
    assert np.allclose(np.diff(rec.stamps), 0.2) and rec.stamps[0] == 1000.0
    for (points, stamp), row in zip(rec.frames, rec.ground_truth, strict=True):
        assert points.dtype == np.float32 and points.ndim == 2 and points.shape[1] == 3
        assert stamp == row[0]
    assert np.allclose(rec.ground_truth[:, 3], 0.354 / 2)
    assert np.allclose(rec.ground_truth, ground_truth(sc))


def test_robot_points_lie_on_the_robot():
    rec = simulate(box_robot_scenario("circle", duration=8.0))
    assert rec.scenario.robot.dims == (0.36, 0.354, 0.354)
    for (points, _), mask, gt in zip(rec.frames, rec.robot_masks, rec.ground_truth, strict=True):
        robot = points[mask].astype(np.float64)
        assert len(robot) > 40
        reach = np.linalg.norm((0.36, 0.354, 0.354)) / 2 + 0.05
        assert np.max(np.linalg.norm(robot - gt[1:4], axis=1)) < reach
        assert np.min(np.linalg.norm(points[~mask] - gt[1:4], axis=1)) > 0.17  # nothing else is there


def test_same_seed_same_frames():
    a = simulate(turtlebot_scenario("circle", duration=3.0, seed=3))
    b = simulate(turtlebot_scenario("circle", duration=3.0, seed=3))
    c = simulate(turtlebot_scenario("circle", duration=3.0, seed=4))
    assert all(np.array_equal(p, q) for (p, _), (q, _) in zip(a.frames, b.frames, strict=True))
    assert not np.array_equal(a.frames[0][0], c.frames[0][0])
    streamed = iter_frames(turtlebot_scenario("circle", duration=3.0, seed=3))
    assert inspect.isgenerator(streamed)
    assert all(np.array_equal(p, q) and s == t for (p, s), (q, t) in zip(a.frames, streamed, strict=True))


def test_two_cameras_merge_into_one_frame():
    one = simulate(turtlebot_scenario("static", duration=1.0))
    two = simulate(turtlebot_scenario("static", duration=1.0, n_cameras=2))
    assert len(two.frames[0][0]) > len(one.frames[0][0]) and two.robot_points[0] > one.robot_points[0]


def test_scenario_validates():
    with pytest.raises(ValueError):
        Scenario(cameras=[])
    with pytest.raises(ValueError):
        turtlebot_scenario("zigzag")
