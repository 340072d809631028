"""The default profile's pose estimation on simulated recordings: model-aware centre, heading, motion filter."""

from __future__ import annotations

import numpy as np
import pytest

from rptrack import Tracker, TrackerConfig
from rptrack.sim import ground_truth, iter_frames
from rptrack.sim.paths import PATHS
from rptrack.sim.recording import Scenario, corner_camera
from rptrack.sim.scene import Robot, Room
from rptrack.tracking.estimate import RobotEstimator
from rptrack.types import Cluster, RobotModel

CART = (0.7, 0.4, 0.3)


def cart_scenario(path: str) -> Scenario:
    """A 0.7 x 0.4 m cart seen by a ToF camera 1 m high in the lab's corner: the far side is hidden when it
    drives toward and away from the camera."""
    cam = corner_camera(resolution=(176, 144), position=(0.1, 0.1, 1.0), target=(1.9, 1.9, 0.1))
    return Scenario(room=Room(), cameras=[cam], robot=Robot.box(CART, "cart"), path=PATHS[path](), rate_hz=5.0,
                    duration=24.0, seed=1, name=f"cart_{path}")


def track(sc: Scenario, **overrides):
    tracker = Tracker([sc.robot.model], TrackerConfig(**overrides), viewpoints=[c.position for c in sc.cameras])
    for points, stamp in iter_frames(sc):
        tracker.process(points, stamp)
    return tracker


def errors(sc, poses, live: bool = False):
    """Horizontal RMSE (m) and heading RMSE (deg) over the poses with a heading.

    Offline, a pose has no heading only before the robot first drove: those poses come first, and the first
    heading comes at most 0.8 s after the truth started to move. Live, the first frames after each gap have
    none either (at most a tenth of the poses).
    """
    at = np.array([p.stamp for p in poses])
    gt = ground_truth(sc, at)
    d = np.array([p.position for p in poses]) - gt[:, 1:4]
    yaw = np.array([p.yaw for p in poses])
    seen = np.isfinite(yaw)
    if live:
        assert np.count_nonzero(~seen) <= len(poses) // 10, np.flatnonzero(~seen)
    else:
        first = int(np.argmax(seen))
        assert seen[first:].all(), np.flatnonzero(~seen)
        moved = np.linalg.norm(gt[:, 1:3] - gt[0, 1:3], axis=1) > 0.02
        start = at[int(np.argmax(moved))] if moved.any() else at[-1]
        assert at[first] <= max(start, at[0]) + 0.8, (at[first], start)
    e = np.angle(np.exp(1j * (yaw[seen] - gt[seen, 4])))
    return np.sqrt(np.mean(np.sum(d[:, :2] ** 2, axis=1))), np.degrees(np.sqrt(np.mean(e**2)))


@pytest.fixture(scope="module")
def forward_backward():
    sc = cart_scenario("forward_backward")
    return sc, track(sc), track(sc, refine={"centring": "box"})


def toward_sensor(sc, poses) -> float:
    """Mean horizontal error along the direction from the robot to the camera (> 0: pulled toward it)."""
    at = np.array([p.stamp for p in poses])
    gt = ground_truth(sc, at)
    ray = np.asarray(sc.cameras[0].position)[:2] - gt[:, 1:3]
    ray /= np.linalg.norm(ray, axis=1, keepdims=True)
    d = np.array([p.position for p in poses])[:, :2] - gt[:, 1:3]
    return float(np.mean(np.sum(d * ray, axis=1)))


def test_model_centring_removes_the_pull_toward_the_sensor(forward_backward):
    sc, model, box = forward_backward
    err_model, _ = errors(sc, model.smoothed("cart"))
    err_box, _ = errors(sc, box.smoothed("cart"))
    assert len(model.smoothed("cart")) > 80
    assert err_model < 0.04 and err_model < 0.8 * err_box, (err_model, err_box)
    pull_model, pull_box = toward_sensor(sc, model.smoothed("cart")), toward_sensor(sc, box.smoothed("cart"))
    # What remains (about 3 cm) is range noise on the near face, which widens the seen box toward the camera.
    assert pull_box > 0.03 and abs(pull_model) < 0.75 * pull_box, (pull_model, pull_box)


def test_heading_of_a_rectangular_robot_driving_forward_and_backward(forward_backward):
    # It backs up on the way back: the heading is not the motion direction then, and must not flip.
    sc, model, _ = forward_backward
    _, yaw_rms = errors(sc, model.smoothed("cart"))
    assert yaw_rms < 5.0
    assert model.estimators["cart"].heading.box_trusted


def test_square_path_heading_and_smoothing():
    sc = cart_scenario("square")
    tracker = track(sc)
    est = tracker.estimators["cart"]
    forward = [m.pose for m in est.measured]
    smoothed = tracker.smoothed("cart")  # also at the frames the offline fill found the robot in
    at = {p.stamp for p in forward}
    assert at <= {p.stamp for p in smoothed}
    err_fwd, _ = errors(sc, forward, live=True)
    err_s, yaw_rms = errors(sc, smoothed)
    err_same, _ = errors(sc, [p for p in smoothed if p.stamp in at])
    assert err_same <= err_fwd and err_s < 0.03
    assert yaw_rms < 5.0  # full heading, not modulo 180: the direction of motion decided the side
    assert all(p.velocity is not None and p.velocity.shape == (3,) for p in smoothed)


def test_paper_profile_publishes_raw_boxes():
    """No filter, no velocity, no smoothing and the box's own yaw (tests/test_paper_profile.py pins the values)."""
    sc = cart_scenario("square")
    tracker = track(sc, profile="paper")
    poses = tracker.smoothed("cart")
    assert poses and all(p.velocity is None for p in poses)
    assert [p.yaw for p in poses] == [m.box_yaw for m in tracker.estimators["cart"].measured]


def _cluster(x, y, n=200, z=0.2, yaw=0.0):
    return Cluster(center=np.array([x, y, z]), dims=np.array([0.36, 0.35, 0.35]), yaw=yaw, n_points=n)


def floor_at_zero(center, dims, model):
    """The tracker's floor rule with the floor at z = 0 and 0.1 m of contact: the centre height of a robot
    whose box reaches down to the floor, None for one in the air."""
    return 0.5 * model.height if center[2] - 0.5 * dims[2] <= 0.1 else None


def test_a_jump_is_gated_and_a_real_move_restarts_the_filter():
    model = RobotModel("r", 0.36, 0.35, 0.35)
    est = RobotEstimator(model, TrackerConfig())
    no_floor = lambda *a: None  # noqa: E731
    for k in range(30):
        est.measure(0.1 * k, _cluster(0.03 * k, 0.0), 0, no_floor)
    pose = est.measure(3.0, _cluster(0.9 + 0.8, 0.0), 0, no_floor)  # a merge with a person: 0.8 m off
    assert not pose.extra["accepted"]
    assert abs(pose.position[0] - 0.9) < 0.02  # the prediction is published, not the jump
    rejects = [est.measure(3.0 + 0.1 * k, _cluster(3.0, 0.0), 0, no_floor) for k in range(1, 8)]
    assert any(p.extra["segment"] == 1 for p in rejects)  # it stays there: the filter restarts on it
    assert abs(rejects[-1].position[0] - 3.0) < 0.02


def test_a_robot_seen_only_from_above_is_matched_as_if_it_stood_on_the_floor():
    """A spinning LiDAR 0.55 m high sees only the top of a Turtlebot driving close by: the flat box matches
    the model only when extended down to the floor (the reference loses the robot there)."""
    from rptrack.sim import make_scenario

    sc = make_scenario("spinning_turtlebot_circle", duration=16)
    default = track(sc)
    paper = track(sc, profile="paper")
    n_default, n_paper = len(default.smoothed("turtlebot")), len(paper.smoothed("turtlebot"))
    assert n_default > 0.8 * sc.n_frames and n_paper < 0.1 * sc.n_frames, (n_default, n_paper)
    err, _ = errors(sc, default.smoothed("turtlebot"))
    assert err < 0.06
    # Its height comes from the model laid against the seen top, not from the flat box of the top.
    poses = default.smoothed("turtlebot")
    z = np.array([p.position[2] for p in poses]) - ground_truth(sc, [p.stamp for p in poses])[:, 3]
    assert np.sqrt(np.mean(z**2)) < 0.05


def test_floor_extended_dims_count_with_the_better_fit():
    from rptrack.tracking.tracks import Track

    model = RobotModel("r", 0.36, 0.35, 0.35)
    top = Cluster(center=np.array([0, 0, 0.34]), dims=np.array([0.36, 0.35, 0.02]), yaw=0.0, n_points=50)
    plain = Track.start(0, top, 0.0, 8)
    assert plain.mean_model_error(model) > 0.5
    top.floor_dims = np.array([0.36, 0.35, 0.35])
    extended = Track.start(1, top, 0.0, 8)
    assert extended.mean_model_error(model) < 0.05


def test_live_heading_is_held_while_a_round_robot_stands_still():
    """Live, frames without a heading (a round robot standing) keep the last one: the filter must not run on
    with its last turn rate."""
    model = RobotModel("r", 0.36, 0.35, 0.35)
    est = RobotEstimator(model, TrackerConfig(), history=False)
    t, x, y = 0.0, 0.0, 0.0
    for k in range(40):  # drive along a gentle left curve, then stop for 10 s
        t = 0.2 * k
        heading = 0.02 * k
        x, y = x + 0.05 * np.cos(heading), y + 0.05 * np.sin(heading)
        pose = est.measure(t, _cluster(x, y), 0, floor_at_zero)
    moving_yaw = pose.yaw
    assert abs(moving_yaw - heading) < 0.1
    yaws = [est.measure(t + 0.2 * k, _cluster(x, y), 0, floor_at_zero).yaw for k in range(1, 50)]
    assert max(abs(y - moving_yaw) for y in yaws[10:]) < 1e-9  # held once the robot has clearly stopped
    assert est.measured == []  # history=False keeps nothing


def test_a_heading_is_never_guessed_before_the_robot_moves():
    """A round robot standing with its box's axis at 57 degrees, then driving north: no heading while it
    stands (the box's axis says nothing), none in the first moving frames either (the filter's first
    velocities are two positions apart), then the direction it drives."""
    model = RobotModel("r", 0.36, 0.35, 0.35)
    est = RobotEstimator(model, TrackerConfig(), history=False)
    standing = [est.measure(0.2 * k, _cluster(1.0, 1.0, yaw=1.0), 0, floor_at_zero).yaw for k in range(10)]
    assert all(np.isnan(y) for y in standing)
    driving = [est.measure(2.0 + 0.2 * k, _cluster(1.0, 1.0 + 0.05 * k, yaw=1.0), 0, floor_at_zero).yaw
               for k in range(1, 20)]
    assert np.isnan(driving[0])  # one step is no evidence
    seen = np.isfinite(driving)
    assert seen[6:].all()
    assert np.abs(np.array(driving)[seen] - np.pi / 2).max() < np.radians(3)


def test_the_first_live_heading_of_a_simulated_drive_waits_for_steady_motion():
    """Live (forward filter, no history) on a simulated Turtlebot starting a square: the first pose used to
    publish its box's axis, 60 degrees off while the robot drove straight; now the first poses carry no
    heading, and every heading published on the first side is within a few degrees of the truth."""
    from rptrack.sim import make_scenario

    sc = make_scenario("tof_turtlebot_square", duration=5.0, seed=0)
    tracker = Tracker(sc.models, TrackerConfig(), viewpoints=[c.position for c in sc.cameras], history=False)
    poses = [p for points, stamp in iter_frames(sc) for p in tracker.process(points, stamp)]
    assert len(poses) > 8
    yaw = np.array([p.yaw for p in poses])
    truth = ground_truth(sc, [p.stamp for p in poses])[:, 4]
    # The first poses (the robot found standing, then starting off) have no heading; once one is
    # published, every later pose has one.
    seen = np.isfinite(yaw)
    assert np.isnan(yaw[0]) and seen.any() and seen[np.argmax(seen):].all() and seen.sum() > 8
    assert np.degrees(np.abs(np.angle(np.exp(1j * (yaw[seen] - truth[seen]))))).max() < 6.0


def test_a_drone_in_the_air_has_no_heading_in_its_files(tmp_path):
    """A Tello flying east: its box says nothing about its yaw and it need not face where it flies, so every
    pose, live and smoothed, has no heading: the identity quaternion in the TUM file, which says so in its
    header, and nan in the velocity file (where its direction of travel is)."""
    from rptrack.io.tum import TumWriter, read_comments, read_tum
    from rptrack.io.velocity import read_velocities, write_velocities

    model = RobotModel("tello", 0.176, 0.17, 0.043)
    est = RobotEstimator(model, TrackerConfig())
    drone = [Cluster(center=np.array([0.04 * k, 0.0, 1.2]), dims=np.array([0.17, 0.17, 0.04]), yaw=0.3,
                     n_points=40) for k in range(30)]
    live = [est.measure(0.1 * k, c, 0, floor_at_zero) for k, c in enumerate(drone)]
    smoothed = est.smoothed()
    assert all(np.isnan(p.yaw) for p in live + smoothed)
    assert np.allclose([p.velocity[0] for p in smoothed[5:-5]], 0.4, atol=0.05)  # flying east at 0.4 m/s
    with TumWriter(tmp_path / "d.tum", title="drone") as w:
        for p in live:
            w.write(p)
    rows = read_tum(tmp_path / "d.tum")
    assert len(rows) == 30 and (rows[:, 4:] == [0, 0, 0, 1]).all()
    header = " ".join(read_comments(tmp_path / "d.tum"))
    assert "identity quaternion 0 0 0 1 where the heading was not observed" in header
    assert "heading not observed in 30 of 30 poses" in (tmp_path / "d.tum").read_text()
    write_velocities(tmp_path / "d.velocity.csv", "csv", "tello", smoothed)
    vel = read_velocities(tmp_path / "d.velocity.csv")
    assert np.isnan(vel[:, 8]).all() and np.allclose(vel[5:-5, 4], 0.4, atol=0.05)
    # The same drone standing on the floor before take-off is a ground robot that has not moved yet.
    assert np.isnan(est.measure(5.0, Cluster(center=np.array([0, 0, 0.02]), dims=np.array([0.17, 0.17, 0.04]),
                                             yaw=0.3, n_points=40), 0, floor_at_zero).yaw)
