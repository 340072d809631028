"""The model fit (pipeline.shape_fit, rust/fit.rs): known poses recovered from simulated views, outliers,
a face seen head-on, robots that only their model bounds, and the whole pipeline's pull toward the sensor."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rptrack import Tracker, TrackerConfig, _core
from rptrack.pipeline.shape_fit import ShapeFit, ShapeTrust, fit_shape, noise_of, range_noise
from rptrack.sim import ground_truth, iter_frames
from rptrack.sim.camera import ToFCamera
from rptrack.sim.meshes import box_mesh
from rptrack.sim.paths import PATHS
from rptrack.sim.recording import Scenario, corner_camera
from rptrack.sim.scene import Robot, Room
from rptrack.tracking import motion
from rptrack.types import Cluster, RobotModel

CART = RobotModel("cart", 0.7, 0.4, 0.3)
ROUND = RobotModel("round", 0.354, 0.354, 0.354, shape="cylinder")


def seen(robot: Robot, pose, cameras, seed: int = 0) -> np.ndarray:
    """The points the ``cameras`` return on ``robot`` standing at ``pose`` (x, y, yaw), range noise included."""
    x, y, yaw = pose
    shape = robot.at(x, y, yaw)
    rng = np.random.default_rng(seed)
    return np.concatenate([c.scan([shape], rng).points for c in cameras]).astype(np.float32)


def camera_at(position, target=(2.0, 1.5, 0.15)) -> ToFCamera:
    return ToFCamera.pico_monstar(position, target, (176, 144))


def fit(points, model, start, yaw, cameras, free_z=False, config=None):
    cfg = config or TrackerConfig(refine={"centring": "fit"})
    return fit_shape(points, model, model.dims, start, yaw, [c.position for c in cameras], free_z, cfg)


@pytest.mark.parametrize("views", [[(0.3, 0.2, 1.2)], [(0.3, 0.2, 1.2), (3.8, 3.2, 1.2)]],
                         ids=["one_side", "two_sides"])
def test_a_box_robot_is_found_where_it_stands(views):
    cams = [camera_at(v) for v in views]
    truth = (2.0, 1.5, 0.35)
    pts = seen(Robot.box(CART.dims, "cart"), truth, cams)
    got = fit(pts, CART, (2.04, 1.47, 0.15), 0.40, cams)
    assert got is not None
    assert np.hypot(got.position[0] - 2.0, got.position[1] - 1.5) < 0.003, got.position
    assert abs(got.yaw - 0.35) < math.radians(1.0)
    assert got.position[2] == pytest.approx(0.15)  # on the floor: its height is not fitted
    # Its noise says how well it measured: millimetres here, positive.
    assert 0 < got.position_var < 0.003**2


def test_twenty_percent_outliers_do_not_pull_the_fit():
    cams = [camera_at((0.3, 0.2, 1.2))]
    truth = (2.0, 1.5, -0.2)
    pts = seen(Robot.box(CART.dims, "cart"), truth, cams, seed=3)
    rng = np.random.default_rng(4)
    stray = np.array([2.0, 1.5, 0.15]) + rng.uniform(-0.6, 0.6, (len(pts) // 4, 3))  # a fifth of all points
    got = fit(np.concatenate([pts, stray.astype(np.float32)]), CART, (1.97, 1.52, 0.15), -0.15, cams)
    assert got is not None
    assert np.hypot(got.position[0] - 2.0, got.position[1] - 1.5) < 0.004, got.position
    assert abs(got.yaw + 0.2) < math.radians(1.0)
    assert got.inliers < 0.9 * got.n_points


def test_a_round_robot_is_centred_on_its_axis_not_toward_the_sensor():
    cams = [camera_at((0.3, 0.2, 1.2))]
    pts = seen(Robot.turtlebot(), (2.5, 2.0, 0.0), cams)
    # The box of what is seen is the front half of the cylinder: its centre lies toward the camera.
    seen_centre = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    got = fit(pts, ROUND, (seen_centre[0], seen_centre[1], 0.177), 0.0, cams)
    assert np.hypot(got.position[0] - 2.5, got.position[1] - 2.0) < 0.004, got.position
    assert got.yaw == 0.0  # a cylinder's yaw is held
    assert got.covariance[3, 3] == 0.0


def test_a_face_seen_head_on_does_not_move_along_the_face():
    # The camera looks straight at the cart's -x face: only the face's edges say where it lies along y.
    cams = [camera_at((0.2, 1.5, 0.15), target=(2.0, 1.5, 0.15))]
    pts = seen(Robot.box(CART.dims, "cart"), (2.0, 1.5, 0.0), cams)
    got = fit(pts, CART, (2.02, 1.505, 0.15), 0.0, cams)
    assert abs(got.position[0] - 2.0) < 0.003
    assert abs(got.position[1] - 1.505) < 0.006, got.position  # no drift along the unseen axis


def test_a_drone_in_the_air_gets_its_height_fitted():
    drone = RobotModel("drone", 0.3, 0.3, 0.1)
    cams = [camera_at((0.3, 0.2, 2.0), target=(2.0, 1.5, 1.0))]
    shape = Robot.box(drone.dims, "drone").posed(2.0, 1.5, 1.2, 0.3)
    pts = cams[0].scan([shape], np.random.default_rng(0)).points.astype(np.float32)
    got = fit(pts, drone, (2.02, 1.48, 1.22), 0.3, cams, free_z=True)
    assert np.linalg.norm(got.position - [2.0, 1.5, 1.2]) < 0.004, got.position


def test_no_fit_from_too_few_points_or_points_away_from_the_model():
    cams = [camera_at((0.3, 0.2, 1.2))]
    assert fit(np.zeros((5, 3), np.float32) + [2.0, 1.5, 0.15], CART, (2.0, 1.5, 0.15), 0.0, cams) is None
    far = np.random.default_rng(0).uniform(-3, 3, (200, 3)).astype(np.float32) + [8.0, 8.0, 0.0]
    assert fit(far, CART, (2.0, 1.5, 0.15), 0.0, cams) is None


def test_the_noise_model_follows_the_sensor_kind():
    assert noise_of(TrackerConfig(refine={"sensor": "tof"})) == (0.005, 0.005)
    assert noise_of(TrackerConfig(refine={"sensor": "lidar"})) == (0.0, 0.02)
    assert noise_of(TrackerConfig(refine={"sensor": "lidar", "noise_abs": 0.03})) == (0.0, 0.03)
    # A ToF camera's noise is the one its flying-pixel filter is configured with: one setting for both.
    assert noise_of(TrackerConfig(input={"noise_rel": 0.01, "noise_abs": 0.002})) == (0.01, 0.002)
    # At a point: from the nearest viewpoint (3 m and 5 m away), or from the origin without any (5 m).
    tof = TrackerConfig(refine={"sensor": "tof"})
    views = np.array([[0.0, 0.0, 0.0], [3.0, 4.0, 3.0]])
    assert range_noise(tof, (3.0, 4.0, 0.0), views) == pytest.approx(0.005 * 3.0 + 0.005)
    assert range_noise(tof, (3.0, 4.0, 0.0), None) == pytest.approx(0.005 * 5.0 + 0.005)
    assert range_noise(tof, (3.0, 4.0, 0.0), np.zeros((0, 3))) == pytest.approx(0.005 * 5.0 + 0.005)


def test_the_fit_variance_replaces_the_point_count_rule_in_the_filter_noise():
    cfg = motion.MotionConfig(base_std=0.01, point_std=0.1, fit_std=0.6)
    # sqrt(0.01^2 + 0.002^2 + (0.6 * 0.05)^2) and, without a fit, sqrt(0.01^2 + 0.1^2 / 400 + ...)
    assert motion.measurement_std(400, 0.05, cfg, fit_var=0.002**2) == pytest.approx(
        math.sqrt(1e-4 + 4e-6 + 0.03**2))
    assert motion.measurement_std(400, 0.05, cfg) == pytest.approx(math.sqrt(1e-4 + 0.01 / 400 + 0.03**2))


def _fit_with(normalized: float) -> ShapeFit:
    return ShapeFit(np.zeros(3), 0.0, np.zeros((4, 4)), 0.01, normalized, 100, 100)


def test_a_robot_its_model_only_bounds_keeps_the_model_aware_box():
    trust = ShapeTrust(1.0)
    assert all(trust.use(_fit_with(0.6)) for _ in range(10))
    assert not trust.use(_fit_with(2.5))  # one bad frame (a merge) is not used ...
    assert trust.use(_fit_with(0.6))  # ... and does not change what the robot is
    bounded = ShapeTrust(1.0)
    assert not any(bounded.use(_fit_with(1.7)) for _ in range(10))


def test_a_humanoid_in_its_box_is_not_fitted():
    # Pepper's box model bounds it; the fit's residuals show it, and the box is not laid on its torso.
    from rptrack.sim.robots import pepper

    robot = pepper()
    cams = [camera_at((0.3, 0.2, 1.5), target=(2.0, 1.5, 0.6))]
    pts = cams[0].scan([robot.at(2.0, 1.5, 0.0)], np.random.default_rng(0)).points.astype(np.float32)
    model = robot.model
    got = fit(pts, model, (2.0, 1.5, model.height / 2), 0.0, cams)
    assert got is not None and got.normalized_rms > 1.2, got


@pytest.mark.parametrize("bad", [
    dict(shape="sphere"), dict(dims=(0.0, 1.0, 1.0)), dict(start=(0.0, math.nan, 0.0, 0.0)),
    dict(points=np.array([[0.0, math.nan, 0.0]], np.float32)), dict(noise_rel=0.0, noise_abs=0.0),
    dict(viewpoints=np.array([[math.inf, 0.0, 0.0]])),
])
def test_bad_arguments_are_value_errors(bad):
    args = dict(points=np.zeros((3, 3), np.float32), shape="box", dims=(1.0, 1.0, 1.0), start=(0.0, 0.0, 0.0, 0.0),
                viewpoints=np.zeros((0, 3)))
    extra = {k: bad.pop(k) for k in ("noise_rel", "noise_abs") if k in bad}
    args.update(bad)
    with pytest.raises(ValueError):
        _core.fit_pose(args["points"], args["shape"], args["dims"], args["start"], args["viewpoints"], **extra)


def _cart_recording() -> Scenario:
    cam = corner_camera(resolution=(176, 144), position=(0.1, 0.1, 1.0), target=(1.9, 1.9, 0.1))
    return Scenario(room=Room(), cameras=[cam], robot=Robot.box(CART.dims, "cart"), path=PATHS["square"](),
                    rate_hz=5.0, duration=16.0, seed=2, name="cart_square")


def _toward_sensor(sc, poses) -> tuple[float, float]:
    """RMSE (m) and the mean horizontal error along the direction to the camera (> 0: toward it)."""
    at = np.array([p.stamp for p in poses])
    gt = ground_truth(sc, at)
    d = np.array([p.position for p in poses]) - gt[:, 1:4]
    ray = np.asarray(sc.cameras[0].position)[:2] - gt[:, 1:3]
    ray /= np.linalg.norm(ray, axis=1, keepdims=True)
    return float(np.sqrt(np.mean(np.sum(d**2, axis=1)))), float(np.mean(np.sum(d[:, :2] * ray, axis=1)))


def test_the_fit_removes_the_pull_toward_the_sensor_on_a_recording():
    sc = _cart_recording()
    runs = {}
    for centring in ("model", "fit"):
        tracker = Tracker([sc.robot.model], TrackerConfig(refine={"centring": centring}),
                          viewpoints=[c.position for c in sc.cameras])
        live = []
        for points, stamp in iter_frames(sc):
            live += tracker.process(points, stamp)
        runs[centring] = (_toward_sensor(sc, tracker.smoothed("cart")), _toward_sensor(sc, live))
    (rmse, pull), (live_rmse, _) = runs["fit"]
    (rmse_model, pull_model), _ = runs["model"]
    assert rmse < 0.01 and live_rmse < 0.015, runs
    assert abs(pull) < 0.003 < pull_model, runs  # the model-aware box alone sits toward the camera
    assert rmse < 0.6 * rmse_model, runs


@pytest.mark.parametrize("scenario,kind", [("tof_turtlebot_square", "tof"), ("spinning_turtlebot_circle", "lidar")])
def test_the_sensor_kind_of_the_noise_model_comes_from_the_recording(tmp_path, scenario, kind):
    from rptrack.offline import track_recording
    from rptrack.sim.bag import write_bag
    from rptrack.sim.scenarios import make_scenario

    sc = make_scenario(scenario, duration=1.0)
    write_bag(sc, tmp_path / "rec", organised=True)
    cfg = TrackerConfig()
    summary = track_recording(tmp_path / "rec", [sc.robot.model], tmp_path / "out.tum", config=cfg, velocity=None)
    assert summary.sensor_kind == kind
    assert cfg.refine.sensor == "auto"  # the caller's configuration is left as it was, for its next recording


@pytest.mark.parametrize("views", [[(0.3, 0.2, 1.2)], [(0.3, 0.2, 1.2), (3.8, 3.2, 1.2)]],
                         ids=["one_side", "two_sides"])
def test_a_mesh_cube_gives_the_box_answer(views):
    cams = [camera_at(v) for v in views]
    pts = seen(Robot.box(CART.dims, "cart"), (2.0, 1.5, 0.35), cams, seed=7)
    mesh_model = RobotModel.from_triangles("cart", *box_mesh(CART.dims))
    assert mesh_model.shape == "mesh" and np.allclose(mesh_model.dims, CART.dims)
    box = fit(pts, CART, (2.04, 1.47, 0.15), 0.40, cams)
    mesh = fit(pts, mesh_model, (2.04, 1.47, 0.15), 0.40, cams)
    assert mesh is not None
    np.testing.assert_allclose(mesh.position, box.position, atol=0.001)
    assert abs(math.remainder(mesh.yaw - box.yaw, math.pi)) < math.radians(0.2)  # a box mesh is symmetric
    assert np.hypot(mesh.position[0] - 2.0, mesh.position[1] - 1.5) < 0.003


def test_a_mesh_whose_length_lies_across_the_box_axis_keeps_the_box_axis_convention():
    # The seen box's yaw axis carries the cart's width: the mesh is turned by 90 degrees to start from it,
    # and its yaw is reported back along the box's axis.
    cams = [camera_at((0.3, 0.2, 1.2))]
    pts = seen(Robot.box(CART.dims, "cart"), (2.0, 1.5, 0.35), cams, seed=8)
    mesh_model = RobotModel.from_triangles("cart", *box_mesh(CART.dims))
    across = (CART.width, CART.length, CART.height)
    got = fit_shape(pts, mesh_model, across, (2.03, 1.48, 0.15), 0.35 + math.pi / 2 + 0.03,
                    [c.position for c in cams], False, TrackerConfig(refine={"centring": "fit"}))
    assert np.hypot(got.position[0] - 2.0, got.position[1] - 1.5) < 0.003
    assert abs(math.remainder(got.yaw - (0.35 + math.pi / 2), 2 * math.pi)) < math.radians(1.0)


def test_a_mesh_is_refused_with_another_shape_and_needed_for_the_mesh_shape():
    v, t = box_mesh((1, 1, 1))
    m = _core.Mesh(v, t)
    args = (np.zeros((3, 3), np.float32), (1.0, 1.0, 1.0), (0.0, 0.0, 0.0, 0.0), np.zeros((0, 3)))
    with pytest.raises(ValueError, match="use shape 'mesh'"):
        _core.fit_pose(args[0], "box", *args[1:], mesh=m)
    with pytest.raises(ValueError, match="needs its mesh"):
        _core.fit_pose(args[0], "mesh", *args[1:])
    with pytest.raises(ValueError):
        RobotModel("x", 1, 1, 1, shape="mesh")


def test_a_humanoid_with_its_own_mesh_is_fitted_where_it_stands():
    # Its box only bounds it (see above); its mesh is its surface, and the fit finds it.
    from rptrack.sim.meshes import robot_mesh
    from rptrack.sim.robots import pepper

    robot = pepper()
    model = RobotModel.from_triangles("pepper", *robot_mesh(robot))
    np.testing.assert_allclose(model.dims, robot.extents, atol=1e-9)  # the mesh's box is the robot's
    cams = [camera_at((0.3, 0.2, 1.5), target=(2.0, 1.5, 0.6))]
    pts = cams[0].scan([robot.at(2.0, 1.5, 0.3)], np.random.default_rng(0)).points.astype(np.float32)
    got = fit(pts, model, (2.03, 1.47, model.height / 2), 0.35, cams)
    assert got is not None and got.normalized_rms < 1.0
    assert np.hypot(got.position[0] - 2.0, got.position[1] - 1.5) < 0.005, got.position
    assert abs(got.yaw - 0.3) < math.radians(2.0)


def test_the_run_summary_says_how_often_the_fit_was_used_and_why_not(tmp_path):
    from rptrack.offline import track_recording
    from rptrack.sim.bag import write_bag
    from rptrack.sim.scenarios import make_scenario

    for scenario, robot in (("tof_cart_square", "cart"), ("tof_pepper_person", "pepper")):
        sc = make_scenario(scenario, duration=4.0)
        write_bag(sc, tmp_path / scenario)
        summary = track_recording(tmp_path / scenario, [sc.robot.model], tmp_path / f"{robot}.tum", velocity=None)
        line = summary.fit[robot]
        assert line in "\n".join(summary.lines())
        if robot == "cart":  # a box robot is its box
            assert "model fit (box) used for 100%" in line and "only bounds" not in line, line
        else:  # Pepper's box only bounds it: set aside, and the line says what to do
            assert "used for 0%" in line and "--model NAME=robot.stl" in line, line


def test_a_mesh_fit_started_a_quarter_turn_off_finds_the_robots_heading():
    # A nearly square robot's box axis says nothing of its heading: the mesh fit tries four quarter turns.
    from rptrack.sim.meshes import robot_mesh
    from rptrack.sim.robots import pepper

    robot = pepper()
    model = RobotModel.from_triangles("pepper", *robot_mesh(robot))
    cams = [camera_at((0.3, 0.2, 1.5), target=(2.0, 1.5, 0.6))]
    pts = cams[0].scan([robot.at(2.0, 1.5, 0.3)], np.random.default_rng(1)).points.astype(np.float32)
    got = fit(pts, model, (2.02, 1.48, model.height / 2), 0.3 + math.pi / 2 + 0.1, cams)
    assert abs(math.remainder(got.axis_yaw - 0.3, 2 * math.pi)) < math.radians(3.0), math.degrees(got.axis_yaw)
    assert np.hypot(got.position[0] - 2.0, got.position[1] - 1.5) < 0.005


def test_noise_that_hides_a_thin_robots_shape_keeps_its_fit_out():
    # Half the smallest extent against two noise widths: a Tello's 4.3 cm box under a LiDAR's 2 cm (2.15 cm
    # against 4 cm) cannot be told from what lies inside it; a ToF camera's 5.5 mm at 1 m can (0.0215 > 0.011).
    from rptrack.pipeline.shape_fit import noise_hides_shape
    from rptrack.sim.meshes import box_mesh

    tello = RobotModel("tello", 0.176, 0.17, 0.043)
    assert noise_hides_shape(tello, 0.02)
    assert not noise_hides_shape(tello, 0.0055)
    # Every ground robot is at least 10 noise widths thick: a cart under a ToF camera at 6 m, a round one under
    # a LiDAR.
    assert not noise_hides_shape(CART, 0.005 * 6 + 0.005)
    assert not noise_hides_shape(ROUND, 0.02)
    # A mesh is the robot's own surface, whatever the noise.
    assert not noise_hides_shape(RobotModel.from_triangles("tello", *box_mesh((0.176, 0.17, 0.043))), 0.02)


def _thin_box_cluster(sensor, sigma, seed=0):
    """A cluster of returns on a Tello-sized box in the air at the origin, seen from ``sensor``."""
    rng = np.random.default_rng(seed)
    half = np.array([0.088, 0.085, 0.0215])
    d = rng.uniform(-1, 1, (80, 3)) * half - sensor
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    t = np.max(np.minimum((-half - sensor) / d, (half - sensor) / d), axis=1)
    pts = (sensor + (t + rng.normal(0.0, sigma, 80))[:, None] * d).astype(np.float32)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    return Cluster(center=0.5 * (lo + hi), dims=hi - lo, yaw=0.0, n_points=len(pts), points=pts)


@pytest.mark.parametrize("noise_abs,fitted", [(0.02, False), (0.004, True)])
def test_a_drone_in_the_air_is_fitted_only_where_the_noise_shows_its_shape(noise_abs, fitted):
    from rptrack.tracking.estimate import RobotEstimator

    tello = RobotModel("tello", 0.176, 0.17, 0.043)
    sensor = np.array([-4.0, 0.3, 1.0])
    cfg = TrackerConfig(profile="default", refine={"sensor": "lidar", "noise_abs": noise_abs})
    est = RobotEstimator(tello, cfg)
    cluster = _thin_box_cluster(sensor, noise_abs)
    pose = est.measure(0.0, cluster, 1, lambda *a: None, [sensor])
    assert ("fit" in pose.extra) == fitted
    assert cluster.points is None  # let go either way
    line = est.shape_trust.line("box")
    assert ("not made for 1 measurements" in line and "--model NAME=robot.stl" in line) != fitted, line


def _answer(x, cost, inliers=100):
    """A ``_core.fit_pose`` answer at (x, 0, 0, 0) with a unit covariance of 1e-6 and the given cost."""
    return (np.array([x, 0.0, 0.0, 0.0]), np.eye(4) * 1e-6, 0.01, 0.6, 0.0, inliers, 5, True, cost)


def test_the_lowest_of_five_starts_wins_and_the_as_good_ones_widen_its_covariance():
    from rptrack.pipeline.shape_fit import SPREAD_COST, SPREAD_STEP_SIGMAS, _with_spread

    starts = []
    # Started 2 noise widths (0.02 m) off along +x, -x, +y, -y: a lower answer at x = 0.01, one as good (within
    # SPREAD_COST of it) at -0.03, one far worse, one with too few inliers (not counted even at the lowest cost).
    answers = iter([_answer(0.01, 9.0), _answer(-0.03, 9.0 + 0.9 * SPREAD_COST), _answer(0.05, 30.0),
                    _answer(0.2, 1.0, inliers=90)])

    def fit_from(four):
        starts.extend(four)
        return [next(answers) for _ in four]

    best = _with_spread(_answer(0.0, 10.0), fit_from, np.zeros(4), 0.01)
    step = SPREAD_STEP_SIGMAS * 0.01
    assert starts == [(step, 0.0, 0.0, 0.0), (-step, 0.0, 0.0, 0.0), (0.0, step, 0.0, 0.0), (0.0, -step, 0.0, 0.0)]
    assert best[0][0] == 0.01 and best[8] == 9.0
    # About x = 0.01: itself (0), the first answer (-0.01, cost 10 within 2 of 9) and -0.03 (-0.04); by hand.
    assert best[1][0, 0] == pytest.approx(1e-6 + (0.0 + 0.01**2 + 0.04**2) / 3)
    assert best[1][1, 1] == pytest.approx(1e-6) and best[1][3, 3] == pytest.approx(1e-6)


def test_fit_poses_gives_each_starts_own_answer_whatever_the_threads():
    """The starts of one fit run in parallel (``_core.fit_poses``); each answer is the one ``fit_pose`` gives
    from that start, bit for bit, with one thread or several."""
    cams = [camera_at((0.3, 0.2, 1.2))]
    pts = seen(Robot.box(CART.dims, "cart"), (2.0, 1.5, 0.4), cams)
    views = np.array([c.position for c in cams])
    starts = [(2.03, 1.47, CART.height / 2, 0.35), (1.98, 1.55, CART.height / 2, 0.3), (2.1, 1.4, 0.2, 1.2),
              (9.0, 9.0, 0.2, 0.0)]
    singles = [_core.fit_pose(pts, "box", tuple(CART.dims), s, views) for s in starts]
    assert singles[-1] is None and all(r is not None for r in singles[:-1])  # nothing near the last start
    try:
        for threads in (1, 2, 3):
            _core.set_threads(threads)
            many = _core.fit_poses(pts, "box", tuple(CART.dims), starts, views)
            assert len(many) == len(starts) and many[-1] is None
            for one, other in zip(singles[:-1], many[:-1], strict=True):
                np.testing.assert_array_equal(one[0], other[0])
                np.testing.assert_array_equal(one[1], other[1])
                assert one[2:] == other[2:]
    finally:
        _core.set_threads(0)


def test_a_box_model_is_fitted_from_its_one_start():
    """A box has one basin about its seen faces: it is not started again (a mesh is), and gets what one fit gives."""
    cams = [camera_at((0.3, 0.2, 1.2))]
    pts = seen(Robot.box(CART.dims, "cart"), (2.0, 1.5, 0.4), cams)
    start = (2.03, 1.47, CART.height / 2)
    got = fit(pts, CART, start, 0.35, cams)
    single = _core.fit_pose(pts, "box", tuple(CART.dims), (*start, 0.35), np.array([c.position for c in cams]),
                            free=(True, True, False, True))
    np.testing.assert_allclose(got.position[:2], single[0][:2], atol=2e-4)
    np.testing.assert_allclose(got.covariance[:2, :2], single[1][:2, :2], atol=(2e-4) ** 2)
