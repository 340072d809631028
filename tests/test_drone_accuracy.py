"""Drone accuracy (issue 11): per-axis motion and measurement noise, a drone lifted off the floor, its
model-aware centre along the view, and a simulated take-off's error bound."""

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from rptrack import TrackerConfig
from rptrack.pipeline.model_fit import near_face_noise, place_model
from rptrack.tracking.estimate import RobotEstimator
from rptrack.tracking.motion import MotionConfig, MotionFilter, cv_transition
from rptrack.types import Cluster, RobotModel


def test_the_transition_has_one_acceleration_noise_per_axis():
    dt = 0.5
    _, q = cv_transition(dt, (1.0, 4.0, 9.0), 3)
    # Q = [[dt^3/3 D, dt^2/2 D], [dt^2/2 D, dt D]], D = diag(1, 4, 9): by hand, dt^3/3 = 1/24, dt^2/2 = 1/8.
    assert q[0, 0] == pytest.approx(1 / 24) and q[1, 1] == pytest.approx(4 / 24) and q[2, 2] == pytest.approx(9 / 24)
    assert q[0, 3] == pytest.approx(1 / 8) and q[1, 4] == pytest.approx(4 / 8) and q[2, 5] == pytest.approx(9 / 8)
    assert q[5, 5] == pytest.approx(4.5) and q[3, 3] == pytest.approx(0.5)
    assert q[0, 1] == 0 and q[0, 4] == 0 and q[2, 3] == 0  # no coupling between axes
    # One value is every axis's.
    np.testing.assert_allclose(cv_transition(dt, 4.0, 3)[1], cv_transition(dt, (4.0, 4.0, 4.0), 3)[1])


@pytest.mark.parametrize("flying", [False, True])
def test_a_flying_robot_predicts_with_its_vertical_acceleration_noise(flying):
    cfg = MotionConfig(accel_std=0.3, vertical_accel_std=1.0, init_velocity_std=1.0)
    f = MotionFilter(cfg, flying=flying)
    f.update(0.0, [0.0, 0.0, 1.0], 0.02)
    _, _, p = f.predict(0.1)
    # P = F P0 F^T + Q: position variance s^2 + dt^2 v0^2 + q dt^3 / 3, by hand.
    base = 0.02**2 + 0.1**2 * 1.0
    assert p[0, 0] == pytest.approx(base + 0.09 * 0.001 / 3)
    assert p[2, 2] == pytest.approx(base + (1.0 if flying else 0.09) * 0.001 / 3)
    assert p[5, 5] == pytest.approx(1.0 + (1.0 if flying else 0.09) * 0.1)
    assert p[3, 3] == pytest.approx(1.0 + 0.09 * 0.1)


def test_the_flying_switch_applies_from_the_next_prediction():
    f = MotionFilter(MotionConfig(accel_std=0.3, vertical_accel_std=2.0))
    f.update(0.0, [0.0, 0.0, 0.0], 0.02)
    ground = f.predict(1.0)[2][2, 2]
    f.flying = True
    assert f.predict(1.0)[2][2, 2] == pytest.approx(ground + (4.0 - 0.09) / 3)
    # Without a vertical_accel_std a flying robot keeps accel_std.
    g = MotionFilter(MotionConfig(accel_std=0.3), flying=True)
    g.update(0.0, [0.0, 0.0, 0.0], 0.02)
    assert g.predict(1.0)[2][2, 2] == pytest.approx(ground)


def test_a_measurement_noise_per_axis_and_a_covariance_weigh_each_axis():
    f = MotionFilter(MotionConfig())
    f.update(0.0, [0.0, 0.0, 0.0], [0.01, 0.02, 0.03])
    np.testing.assert_allclose(np.diag(f.history[-1].covariance)[:3], [1e-4, 4e-4, 9e-4])
    # Same stamp (no prediction): the posterior of two Gaussians, per axis, by hand.
    cov = np.diag([0.0, 0.0, 3e-4])
    step = f.update(0.0, [0.01, 0.01, 0.01], [0.01, 0.01, 0.01], cov)  # well inside the gate
    assert step.accepted
    np.testing.assert_allclose(step.position, 0.01 * np.array([1e-4 / 2e-4, 4e-4 / 5e-4, 9e-4 / 13e-4]), rtol=1e-9)
    np.testing.assert_allclose(np.diag(step.covariance)[:3], [0.5e-4, 4e-4 * 1e-4 / 5e-4, 9e-4 * 4e-4 / 13e-4],
                               rtol=1e-9)
    with pytest.raises(ValueError):
        f.update(0.1, [0.0, 0.0, 0.0], [0.01, 0.0, 0.01])
    with pytest.raises(ValueError):
        f.update(0.1, [0.0, 0.0, 0.0], 0.01, np.eye(2))


def test_a_drone_sliver_is_completed_along_the_view_only():
    """A few points of a drone: their rectangle's yaw is random; the missing part lies behind them."""
    center, dims, model = np.zeros(3), np.array([0.02, 0.02, 0.04]), np.array([0.18, 0.18, 0.04])
    yaw, view = math.radians(30.0), np.array([1.0, 0.0, 0.0])
    # Along the box's axes: 0.08 (a1 - a2) with a1 = (cos 30, sin 30), a2 = (-sin 30, cos 30), by hand.
    c, s = math.cos(yaw), math.sin(yaw)
    np.testing.assert_allclose(place_model(center, dims, yaw, model, view), [0.08 * (c + s), 0.08 * (s - c), 0.0],
                               atol=1e-12)
    # Along the view: the sideways 2.9 cm is gone, the depth behind the points kept.
    np.testing.assert_allclose(place_model(center, dims, yaw, model, view, along_view=True), [0.08 * (c + s), 0, 0],
                               atol=1e-12)


def _on_floor(center, dims, model, cut=0.02, contact=0.1):
    """As Tracker._on_floor on a level floor at z = 0 cut at ``cut``."""
    return None if center[2] - 0.5 * dims[2] > cut + contact else 0.5 * model.height


def _measure(model, center, dims, estimator=None):
    est = estimator or RobotEstimator(model, TrackerConfig(profile="default"))
    cluster = Cluster(center=np.array(center, float), dims=np.array(dims, float), yaw=0.0, n_points=200)
    return est, est.measure(0.0, cluster, 1, _on_floor, [np.array([-3.0, 0.0, 1.5])])


def test_a_drone_lifting_off_is_in_the_air_not_on_the_floor():
    x500 = RobotModel("x500", 0.5, 0.5, 0.3)
    # 6 cm up: bottom above the cut by 4 cm, top 6 cm above the standing model's; before, z = 0.15 (floor).
    _, pose = _measure(x500, [0.0, 0.0, 0.21], [0.5, 0.5, 0.3])
    # In the air; its seen top (the box spans the model's height) moved down by the range noise along the view
    # (test_a_drones_near_faces_are_moved_back_by_the_noise_where_its_seen_box_spans_the_model), 0.84 cm.
    ray = np.array([3.0, 0.0, 0.21 - 1.5])
    sigma = 0.005 * np.linalg.norm(ray) + 0.005  # the default ToF noise
    assert pose.position[2] == pytest.approx(0.21 - sigma * 1.29 / np.linalg.norm(ray))
    assert math.isnan(pose.yaw)  # in the air: no heading
    _, standing = _measure(x500, [0.0, 0.0, 0.16], [0.5, 0.5, 0.28])
    assert standing.position[2] == pytest.approx(0.15)


def test_a_ground_robots_noisy_partial_box_stays_on_the_floor():
    # A ToF camera's Turtlebot: 80 % of its height seen, its top 3.4 cm above it, its bottom 10 cm up.
    bot = RobotModel("bot", 0.35, 0.35, 0.355)
    est, pose = _measure(bot, [0.0, 0.0, 0.247], [0.32, 0.15, 0.283])
    assert pose.position[2] == pytest.approx(0.1775) and not est.flown


def test_a_drone_that_has_flown_is_in_the_air_once_its_bottom_is_off_the_floor():
    """A sparse LiDAR often misses a climbing drone's top: its bottom decides once it has flown."""
    x500 = RobotModel("x500", 0.5, 0.5, 0.3)
    est, _ = _measure(x500, [0.0, 0.0, 0.21], [0.5, 0.5, 0.3])
    assert est.flown and est.filter.flying
    # Top under-sampled (0.39 - 0.245), bottom 12.7 cm up: the model hung from the top would stand.
    _, pose = _measure(x500, [0.0, 0.0, 0.2675], [0.5, 0.5, 0.245], est)
    assert pose.extra["raw_position"][2] > 0.2
    fresh, _ = _measure(x500, [0.0, 0.0, 0.2675], [0.5, 0.5, 0.245])
    assert not fresh.flown  # before any flight the same box is a robot seen from above, standing


def test_partial_view_noise_grows_along_what_a_drone_box_misses():
    tello = RobotModel("tello", 0.18, 0.17, 0.043)
    est, pose = _measure(tello, [0.0, 0.0, 1.0], [0.18, 0.02, 0.04])
    assert est.flown
    std = np.asarray(pose.extra["std"])
    # Its height measured directly: never noisier than horizontally (where, without a steady share of its box
    # error, the std is the returns' alone too: test_a_drones_placed_box_counts_its_partial_view_per_axis_only).
    assert std.shape == (3,) and std[2] <= std[0]
    p = est.filter.history[-1].covariance
    # Missing 15 cm across (y), nothing along x: y's variance holds that missing extent, x's does not; both
    # hold the floor of two range-noise widths (the seen faces are noisy extremes): the default ToF noise,
    # 0.5 % of the 3.04 m range + 5 mm.
    floor = (2.0 * (0.005 * math.hypot(3.0, 0.5) + 0.005)) ** 2
    assert p[1, 1] == pytest.approx(std[1] ** 2 + 0.15**2 + floor, rel=1e-6)
    assert p[0, 0] == pytest.approx(std[0] ** 2 + floor, rel=1e-6)


def test_a_drones_placed_box_counts_its_partial_view_per_axis_only():
    """A Tello in the air seen 2 of 17 cm across, 200 returns: its isotropic noise is the returns' alone,
    sqrt(0.01^2 + 0.1^2 / 200) (the partial view is in the covariance along the axis it misses, test above);
    the same box of a ground robot on the floor keeps a sixth of its box error on every axis, and a drone's
    box that suddenly fits far worse than usual (a merge) still counts that excess fully."""
    tello = RobotModel("tello", 0.18, 0.17, 0.043)
    est, pose = _measure(tello, [0.0, 0.0, 1.0], [0.18, 0.02, 0.04])
    assert est.flown
    assert np.asarray(pose.extra["std"])[0] == pytest.approx(math.hypot(0.01, 0.1 / math.sqrt(200.0)), rel=1e-9)
    bot = RobotModel("bot", 0.18, 0.17, 0.043)
    ground, gpose = _measure(bot, [0.0, 0.0, 0.0215], [0.18, 0.02, 0.043])
    assert not ground.flown
    assert float(np.atleast_1d(gpose.extra["std"])[0]) > 2.0 * math.hypot(0.01, 0.1 / math.sqrt(200.0))
    _, merged = _measure(tello, [0.0, 0.0, 1.0], [0.6, 0.5, 0.3], est)
    assert np.asarray(merged.extra["std"])[0] > 0.1


def test_a_drones_near_faces_are_moved_back_by_the_noise_where_its_seen_box_spans_the_model():
    """View along x, model 50 cm deep. Seen 54 cm: the surplus is noise, its near face (x = -0.27) moved back
    by 2 cm to -0.25, the box still spans the model (52 cm) and is centred at +0.01. Seen exactly 50 cm: the
    near face at -0.23 leaves 2 cm to lay behind: +0.02. Seen 40 cm (short): the missing part is laid behind
    its near face as before, +0.05, nothing moved back."""
    view, model = np.array([1.0, 0.0, 0.0]), np.array([0.5, 0.3, 0.1])

    def placed(dims):
        return place_model(np.zeros(3), np.array(dims), 0.0, model, view, near_noise=0.02)

    np.testing.assert_allclose(placed([0.54, 0.3, 0.1]), [0.01, 0, 0], atol=1e-12)
    np.testing.assert_allclose(placed([0.5, 0.3, 0.1]), [0.02, 0, 0], atol=1e-12)
    np.testing.assert_allclose(placed([0.4, 0.3, 0.1]), [0.05, 0, 0], atol=1e-12)
    assert place_model(np.zeros(3), np.array([0.4, 0.3, 0.1]), 0.0, model, view)[0] == pytest.approx(0.05)
    # Across the view (y, seen 20 of 30 cm) nothing moves: no face there is turned to the sensor.
    np.testing.assert_allclose(placed([0.5, 0.2, 0.1]), [0.02, 0.0, 0.0], atol=1e-12)


def test_a_drones_top_seen_from_above_is_moved_back_by_the_noise_where_its_seen_box_spans_the_height():
    """View 30 degrees down along x, model 50 x 30 x 10 cm, noise 2 cm. Seen 12 cm tall: its top moved down by
    2 cm * sin 30 = 1 cm, 11 cm still span the height: centred 0.5 cm lower; the near face along x by 2 cm *
    cos 30 (the model's depth behind it). Seen 8 cm tall (short): the missing 2 cm laid below as before
    (30 degrees is past full_shift_angle), 1 cm lower, nothing moved back."""
    c, s = math.cos(math.radians(30.0)), math.sin(math.radians(30.0))
    view, model = np.array([c, 0.0, -s]), np.array([0.5, 0.3, 0.1])

    def placed(height):
        return place_model(np.zeros(3), np.array([0.5, 0.3, height]), 0.0, model, view, near_noise=0.02)

    np.testing.assert_allclose(placed(0.12), [0.02 * c, 0.0, -0.005], atol=1e-12)
    np.testing.assert_allclose(placed(0.08), [0.02 * c, 0.0, -0.01], atol=1e-12)
    # Without the noise nothing moves the complete top.
    np.testing.assert_allclose(place_model(np.zeros(3), np.array([0.5, 0.3, 0.12]), 0.0, model, view),
                               [0.0, 0.0, 0.0], atol=1e-12)


def test_a_drone_in_the_air_is_placed_from_its_noise_corrected_near_face():
    """A Tello seen from (-3, 0, 1.5), 19 x 18 cm: its near face (x = -0.095) moved back by one range-noise
    width at 3.04 m times the view's horizontal cosine, the model's 18 cm laid behind it, by hand. Seen 10 cm
    deep (short; its 17 cm width then along x): the model from the near face as before, +0.035."""
    tello = RobotModel("tello", 0.18, 0.17, 0.04)
    rng = math.hypot(3.0, 0.5)
    sigma = 0.005 * rng + 0.005  # the default ToF noise
    assert near_face_noise(sigma) == pytest.approx(sigma)
    # Its top (seen 4 cm tall: the model's height) moved down by sigma * 0.5 / rng, which then leaves that much
    # of the height to lay below it, at 0.5 / rng / sin 20 deg of it (full_shift_angle).
    down = sigma * 0.5 / rng
    z = 1.0 - 0.5 * down * (1.0 + 0.5 / rng / math.sin(math.radians(20.0)))
    est, pose = _measure(tello, [0.0, 0.0, 1.0], [0.19, 0.18, 0.04])
    assert est.flown
    np.testing.assert_allclose(pose.extra["raw_position"], [-0.005 + sigma * 3.0 / rng, 0.0, z], atol=1e-9)
    _, short = _measure(tello, [0.0, 0.0, 1.0], [0.10, 0.17, 0.04])
    np.testing.assert_allclose(short.extra["raw_position"], [0.035, 0.0, z], atol=1e-9)


def test_a_ground_robot_merged_with_something_taller_stays_on_the_floor():
    """A person passing Pepper: a 1.52 m box whose bottom (14 cm up) the person's legs hid, its top too high
    for Pepper hung from it to stand. A robot that stood on the floor keeps that floor; one never seen
    standing is taken as in the air, as before."""
    pepper = RobotModel("pepper", 0.425, 0.48, 1.21)
    est, first = _measure(pepper, [0.0, 0.0, 0.62], [0.4, 0.4, 1.15])
    assert first.position[2] == pytest.approx(0.605)
    _, merged = _measure(pepper, [0.0, 0.0, 0.9], [0.9, 0.36, 1.52], est)
    assert merged.position[2] == pytest.approx(0.605) and not est.flown and not est.filter.flying
    fresh, _ = _measure(pepper, [0.0, 0.0, 0.9], [0.9, 0.36, 1.52])
    assert fresh.flown
    # Only clearly taller than the model: 1.40 m (under 1.21 + 20 %) is left to the floor tests as before.
    est2, _ = _measure(pepper, [0.0, 0.0, 0.62], [0.4, 0.4, 1.15])
    _measure(pepper, [0.0, 0.0, 0.84], [0.4, 0.4, 1.40], est2)
    assert est2.flown


def test_a_simulated_x500_take_off_stays_within_5_cm():
    """The X500's first 8 s (standing, then a slow climb): before, held on the floor up to 10 cm up
    (max 10.3 cm, 3.3 cm RMSE offline); now 2.7 cm and 1.5 cm."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benches"))
    from bench_accuracy import run
    from rptrack.sim.scenarios import make_scenario

    (r,), _, _ = run(make_scenario("avia_x500_flight", duration=8), "default")
    assert r["tracked_offline"] > 0.97
    assert r["max_offline"] < 0.05, r["max_offline"]
    assert r["rmse_offline"] < 0.02, r["rmse_offline"]


def test_a_simulated_x500_is_not_pulled_toward_the_sensor():
    """20 s of the X500 flight under the Avia, its box model (placed, not fitted: its residuals are a bounding
    box's): the mean horizontal offset toward the sensor was +7.0 mm (complete-looking views, 13 mm toward the
    sensor, all but exact in the filter)."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benches"))
    from bench_accuracy import run
    from rptrack.sim.scenarios import make_scenario

    (r,), _, _ = run(make_scenario("avia_x500_flight", duration=20), "default")
    assert abs(r["toward_offline"]) < 0.003, r["toward_offline"]
    assert r["rmse_offline"] < 0.02, r["rmse_offline"]


def test_a_ground_robots_fit_has_its_prior_replaced_by_its_starts_noise_too():
    """A Tello standing on the floor, seen on its prop discs' tops: its fit measured y to 1 cm, x not at all
    (the prior's 10 cm); the filter gets its start's noise on x instead (base 1 cm, 10 cm per point over 200
    points: 0.0122 m), the points' information on y with it, and z (held: the floor's) stays exact."""
    from rptrack.pipeline.shape_fit import ShapeFit
    from rptrack.tracking.estimate import FIT_PRIOR_POSITION

    tello = RobotModel("tello", 0.18, 0.17, 0.04)
    est = RobotEstimator(tello, TrackerConfig(profile="default"))
    p = 1.0 / FIT_PRIOR_POSITION**2
    cov = np.zeros((4, 4))
    cov[0, 0], cov[1, 1], cov[3, 3] = 1.0 / p, 1.0 / (1e4 + p), 0.01
    fit = ShapeFit(np.array([0.0, 0.0, 0.02]), 0.0, cov, 0.01, 0.6, 200, 200)
    cluster = Cluster(center=np.array([0.0, 0.0, 0.02]), dims=np.array([0.18, 0.17, 0.04]), yaw=0.0, n_points=200)
    _, out = est._noise(cluster, cluster.dims, 0.0, None, fit, False, 0.02)
    start_var = 0.01**2 + 0.1**2 / 200
    assert out[0, 0] == pytest.approx(start_var, rel=1e-6)
    assert out[1, 1] == pytest.approx(1.0 / (1e4 + 1.0 / start_var), rel=1e-6)
    assert out[2, 2] < 1e-9


def test_a_fits_prior_is_replaced_by_its_starts_noise():
    from rptrack.tracking.estimate import FIT_PRIOR_POSITION, _start_for_prior

    p = 1.0 / FIT_PRIOR_POSITION**2
    # The points measured x to 1 cm; y and z only the prior held (10 cm about the start): by hand.
    cov = np.diag([1.0 / (1e4 + p), 1.0 / p, 1.0 / p])
    out = _start_for_prior(cov, 0.02**2)
    np.testing.assert_allclose(np.diag(out), [1.0 / (1e4 + 2500.0), 0.02**2, 0.02**2], rtol=1e-9)
    assert np.allclose(out, np.diag(np.diag(out)))


def _ray_points(half, sensor, n, sigma, rng):
    """Returns of a box (centre 0, half extents ``half``) seen from ``sensor``, range noise ``sigma`` along each ray."""
    lo, hi = -half, half
    d = rng.uniform(-1, 1, (n, 3)) * half - sensor
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    t = np.max(np.minimum((lo - sensor) / d, (hi - sensor) / d), axis=1)
    return (sensor + (t + rng.normal(0.0, sigma, n))[:, None] * d).astype(np.float32)


def _toward(model, sensor, sigma=0.02, n=60, trials=120):
    """The mean offset (m) of the fitted centre toward ``sensor`` over noisy views of ``model``'s box."""
    from rptrack import _core

    rng = np.random.default_rng(3)
    half = 0.5 * np.asarray(model.dims, np.float64)
    out = []
    for _ in range(trials):
        pts = _ray_points(half, sensor, n, sigma, rng)
        start = (*rng.normal(0.0, 0.015, 3), 0.0)
        res = _core.fit_pose(pts, model.shape, tuple(float(v) for v in model.dims), start, sensor[None, :],
                             free=(True, True, True, True), noise_rel=0.0, noise_abs=sigma,
                             mesh=model.mesh.surface if model.shape == "mesh" else None)
        if res is not None:
            out.append(np.asarray(res[0][:3]))
    assert len(out) > 0.9 * trials
    u = sensor / np.linalg.norm(sensor)
    return float(np.mean(np.asarray(out) @ u))


@pytest.mark.parametrize("height", [-1.0, 1.0])
def test_a_thin_mesh_under_lidar_noise_is_fitted_where_it_is_not_toward_the_sensor(height):
    # A Tello-sized mesh (4 cm tall) seen from 1 m below or above, 4 m off, with 2 cm of range noise: a point the
    # noise pushed behind its top face lies nearer a side face, so matching the nearest seen face pulled the fit
    # 1.5 cm toward the sensor; matching the face its ray enters does not.
    from rptrack.sim.meshes import box_mesh

    model = RobotModel.from_triangles("tello", *box_mesh((0.18, 0.17, 0.04)))
    assert abs(_toward(model, np.array([-4.0, 0.3, height]))) < 0.004


def test_a_simulated_tello_box_keeps_its_model_aware_placement_not_the_fit():
    """20 s of the Tello flight under the Avia, its 4.3 cm box model: the noise (2 cm) hides whether the Tello is
    its box's surface, so the fit is not used (shape_fit.noise_hides_shape). Fitted, it was 2.42 cm RMSE, 3.8 mm
    toward the sensor, 5.5 cm at most; placed, 1.63 cm, 0.7 mm, 3.6 cm."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benches"))
    from bench_accuracy import run
    from rptrack.sim.scenarios import make_scenario

    (r,), _, _ = run(make_scenario("avia_tello_flight", duration=20), "default")
    assert r["rmse_offline"] < 0.019, r["rmse_offline"]
    assert abs(r["toward_offline"]) < 0.003, r["toward_offline"]
    assert r["max_offline"] < 0.05, r["max_offline"]


def test_a_simulated_tello_mesh_is_fitted_from_its_best_start():
    """20 s of the Tello flight under the Avia, its own mesh as its model: one start left the fit in the minimum
    nearest the model-aware box (1.83 cm RMSE, 5.3 mm toward the sensor, 5.2 cm at most); the best of five
    (shape_fit._with_spread) 1.53 cm, 2.3 mm, 4.1 cm."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benches"))
    from bench_accuracy import run, scenario_set

    (r,), _, _ = run(scenario_set()["avia_tello_flight+mesh"][0](20.0, 0), "default")
    assert r["rmse_offline"] < 0.017, r["rmse_offline"]
    assert abs(r["toward_offline"]) < 0.003, r["toward_offline"]
    assert r["max_offline"] < 0.046, r["max_offline"]
