"""Whole-pipeline behaviour on simulated recordings with known ground truth."""

from __future__ import annotations

import numpy as np
import pytest

from rptrack import RobotModel, Tracker, TrackerConfig
from rptrack.eval import evaluate
from rptrack.sim import ground_truth, simulate, turtlebot_scenario

TURTLEBOT = RobotModel("turtlebot", 0.36, 0.354, 0.354)
# The robot moves 1 s in, is foreground once clear of where it stood (~0.7 s at 0.25 m/s), and its track
# is valid after being seen for 2 s: the first pose is due about 3.7 s in.
FIRST_POSE_BY = 4.5


def run(recording, profile="default", models=(TURTLEBOT,)):
    tracker = Tracker(list(models), TrackerConfig(profile=profile))
    rows = []
    for points, stamp in recording.frames:
        for pose in tracker.process(points, stamp):
            rows.append([pose.stamp, *pose.position, pose.yaw])
    return np.array(rows).reshape(-1, 5), tracker


@pytest.fixture(scope="module")
def square():
    return simulate(turtlebot_scenario("square", duration=30.0, seed=3))


@pytest.mark.parametrize("profile", ["paper", "default"])
def test_square_is_tracked_in_almost_every_frame_within_3cm(square, profile):
    est, _ = run(square, profile)
    assert len(est) and est[0, 0] <= FIRST_POSE_BY, "first pose too late"
    after = square.stamps >= FIRST_POSE_BY
    acc = evaluate(est, square.ground_truth, tolerance=1e-6, gt_mask=after & square.visible)
    assert acc.tracked_fraction >= 0.95, acc.summary()
    assert acc.max <= 0.15, acc.summary()
    if profile == "default":
        # The default profile puts a robot standing on the floor at floor height + half its height: 3-D.
        assert acc.rmse <= 0.03, acc.summary()
        assert abs(acc.mean_offset[2]) <= 0.01, acc.summary()
    else:
        # The reference publishes the centre of the visible part above its 0.15 m floor cut, which sits
        # about 9 cm high; its horizontal error is what the paper's figures compare.
        assert acc.rmse_xy <= 0.03, acc.summary()
        assert 0.05 <= acc.mean_offset[2] <= 0.11, acc.summary()


def test_robot_that_stops_for_12_s_stays_reported_in_place():
    rec = simulate(turtlebot_scenario("stop_and_go", stop_duration=12.0, duration=26.0, seed=4))
    est, _ = run(rec)
    moving = rec.scenario.path.moving(rec.stamps)
    stopped = ~moving & (rec.stamps > 2.0)
    # The stop: the longest run of stationary frames after the start.
    idx = np.flatnonzero(stopped)
    runs = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
    stop = max(runs, key=len)
    assert len(stop) * 0.2 >= 11.5
    # The stop starts before the track's 2 s validation is over: judge the frames once poses are due.
    stop = stop[rec.stamps[stop] >= FIRST_POSE_BY]
    assert len(stop) * 0.2 >= 10.0
    acc = evaluate(est, rec.ground_truth[stop], tolerance=1e-6)
    assert acc.tracked_fraction >= 0.95, acc.summary()
    assert acc.rmse_xy <= 0.03, acc.summary()
    # Reported where it stands, not drifting: the spread of the reported positions is small.
    held = est[np.isin(est[:, 0], rec.stamps[stop])]
    assert np.ptp(held[:, 1]) < 0.05 and np.ptp(held[:, 2]) < 0.05
    # And it is still tracked when it drives on.
    after = rec.stamps > rec.stamps[stop[-1]] + 1.0
    acc_after = evaluate(est, rec.ground_truth[after], tolerance=1e-6)
    assert acc_after.tracked_fraction >= 0.95, acc_after.summary()


def test_robot_leaving_the_view_is_not_reported_and_is_reacquired_within_3_s():
    rec = simulate(turtlebot_scenario("leave_reenter", away_duration=8.0, duration=46.0, seed=5))
    est, _ = run(rec)
    reported = np.isin(rec.stamps, est[:, 0])
    unseen = rec.robot_points == 0
    assert unseen.sum() >= 50, "the scenario must take the robot out of view"
    assert not (reported & unseen).any(), "a pose was reported while the robot was out of view"
    # The first frame where it is visible again after being away, and the first pose after that.
    gone = np.flatnonzero(unseen)
    back = gone[-1] + 1
    assert rec.visible[back:].any()
    back = back + int(np.argmax(rec.visible[back:]))
    later = est[est[:, 0] >= rec.stamps[back]]
    assert len(later), "never re-acquired"
    assert later[0, 0] - rec.stamps[back] <= 3.0
    acc = evaluate(later, rec.ground_truth, tolerance=1e-6)
    assert acc.rmse_xy <= 0.04, acc.summary()


def test_static_scene_yields_no_pose_in_the_paper_profile_and_the_robot_by_its_shape_in_default():
    """A robot that never moves: the paper's method only finds what moves; the default profile's shape
    search finds it (one robot-shaped cluster, unambiguous) and reports it in place every frame."""
    scenario = turtlebot_scenario("static", duration=20.0, seed=6)
    rec = simulate(scenario)
    est, tracker = run(rec, profile="paper")
    assert len(est) == 0
    assert tracker.frames == len(rec)
    est, tracker = run(rec)
    truth = ground_truth(scenario, est[:, 0])
    assert len(est) >= len(rec) - 3
    assert np.abs(est[:, 1:3] - truth[:, 1:3]).max() < 0.03


def test_replayed_recording_restarts_when_stamps_go_back(square):
    tracker = Tracker([TURTLEBOT], TrackerConfig())
    frames = square.frames[:60]
    counts = []
    for _ in range(2):
        n = 0
        for points, stamp in frames:
            n += len(tracker.process(points, stamp))
        counts.append(n)
    assert counts[0] > 20
    assert counts[1] == counts[0], "the second pass must start from scratch and track the same"


def test_bad_input_is_refused_clearly_and_non_finite_points_are_dropped():
    tracker = Tracker([TURTLEBOT])
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        tracker.process(np.zeros((10, 2), np.float32), 0.0)
    with pytest.raises(ValueError, match="stamp"):
        tracker.process(np.zeros((10, 3), np.float32), float("nan"))
    assert tracker.process(np.zeros((0, 3), np.float32), 0.0) == []
    pts = np.random.default_rng(0).uniform(0, 3, (500, 4)).astype(np.float64)
    pts[::7, 1] = np.nan
    pts[::11, 2] = np.inf
    assert tracker.process(pts, 0.2) == []  # xyz + an extra column, converted and cleaned
    with pytest.raises(ValueError, match="at least one"):
        Tracker([])
    with pytest.raises(ValueError, match="unique"):
        Tracker([TURTLEBOT, TURTLEBOT])


@pytest.mark.parametrize("profile", ["paper", "default"])
def test_non_finite_rows_never_reach_the_kernels(square, profile):
    """The kernels refuse NaN/inf coordinates (a ValueError naming the argument); the tracker drops such
    rows first, on every path (input voxel grid and outlier filter on), so holes in a recording change
    nothing: the poses equal those of the clean frames."""
    config = {"profile": profile, "ground": {"input_voxel": 0.02, "outlier_radius": 0.1}}
    rng = np.random.default_rng(4)
    clean, holey = Tracker([TURTLEBOT], TrackerConfig(**config)), Tracker([TURTLEBOT], TrackerConfig(**config))
    n_poses = 0
    for points, stamp in square.frames[:40]:
        dirty = np.array(points, np.float32)
        rows = rng.choice(len(dirty), len(dirty) // 10, replace=False)
        dirty[rows, rng.integers(0, 3, len(rows))] = rng.choice([np.nan, np.inf, -np.inf], len(rows))
        dirty = np.vstack([dirty, np.full((5, 3), np.nan, np.float32)])
        keep = np.isfinite(dirty).all(axis=1)
        want = clean.process(dirty[keep], stamp)
        got = holey.process(dirty, stamp)
        assert [(p.stamp, *p.position) for p in got] == [(p.stamp, *p.position) for p in want]
        n_poses += len(got)
    assert n_poses > 5


def test_background_model_stays_bounded_over_a_long_recording():
    """Ten simulated minutes at a low resolution: the model's size settles instead of growing."""
    from rptrack.sim import iter_frames

    scenario = turtlebot_scenario("circle", duration=600.0, resolution=(48, 40), seed=7, rate_hz=2.0)
    tracker = Tracker([TURTLEBOT])
    sizes = []
    for points, stamp in iter_frames(scenario):
        tracker.process(points, stamp)
        sizes.append(len(tracker.background))
    sizes = np.array(sizes)
    minute = len(sizes) // 10
    assert sizes[-1] <= 1.3 * sizes[minute:2 * minute].max() + 20
    assert sizes[-minute:].max() <= 1.3 * sizes[minute:2 * minute].max() + 20


def test_background_on_voxels_gives_each_point_its_voxels_answer(square):
    """With ``background.on_voxels`` (default profile) the model matches the cluster stage's voxels: every
    no-ground point's foreground flag is its voxel's, and the clusters are grown on exactly the voxels and
    flags that voxelising the points with that mask gives."""
    from rptrack import _core

    tracker = Tracker([TURTLEBOT], TrackerConfig(profile="default"))
    assert tracker.config.background.on_voxels
    moving = 0
    for points, stamp in square.frames[:60]:
        prepared = tracker.prepare(points, stamp)
        vox, vox_fg = prepared.voxels
        want_vox, slot = _core.voxel_downsample_slots(prepared.no_ground, tracker.config.clusters.voxel)
        np.testing.assert_array_equal(vox, want_vox)
        np.testing.assert_array_equal(prepared.foreground, vox_fg[slot])
        labelled = _core.voxel_downsample_labeled(prepared.no_ground, prepared.foreground,
                                                  tracker.config.clusters.voxel)
        np.testing.assert_array_equal(labelled[0], vox)
        np.testing.assert_array_equal(labelled[1], vox_fg)
        tracker.finish(prepared)
        np.testing.assert_array_equal(tracker.clusters.last.points, vox)
        moving += int(vox_fg.any())
    assert moving > 20  # the robot drove: foreground in most frames
    paper = Tracker([TURTLEBOT], TrackerConfig(profile="paper"))
    assert paper.prepare(*square.frames[0]).voxels is None
