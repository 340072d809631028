"""Offline completion (rptrack.tracking.fill): every frame in which the robot is seen, from the first on.

Simulated recordings with known ground truth. A robot standing in view when the recording starts is part of
the first frame's background; live, it is reported only after it drives off and its track is validated.
Offline, the frames before are filled from its first measurement backward; nothing is invented where the
robot is not seen, nor on a robot-sized box standing beside it.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rptrack import RobotModel, Tracker, TrackerConfig
from rptrack.sim import ground_truth, iter_frames, turtlebot_scenario
from rptrack.sim.distractors import MovedObject
from rptrack.sim.shapes import Box

TURTLEBOT = RobotModel("turtlebot", 0.36, 0.354, 0.354)
PERIOD = 0.2  # s: the simulated ToF camera's 5 Hz


def _run(scenario, config: TrackerConfig | None = None):
    frames = list(iter_frames(scenario, info=True))
    tracker = Tracker([TURTLEBOT], config or TrackerConfig())
    live = []
    for f in frames:
        live += tracker.process(f.points, f.stamp)
    stamps = np.array([f.stamp for f in frames])
    visible = np.array([bool(f.visible_robots[0]) for f in frames])
    return tracker, live, stamps, visible


def _covered(poses, stamps) -> np.ndarray:
    at = np.array([p.stamp for p in poses])
    if not len(at):
        return np.zeros(len(stamps), bool)
    return np.min(np.abs(stamps[:, None] - at[None, :]), axis=1) <= 0.5 * PERIOD + 1e-9


def _errors(scenario, poses) -> np.ndarray:
    at = np.array([p.stamp for p in poses])
    truth = ground_truth(scenario, at)[:, 1:4]
    return np.linalg.norm(np.array([p.position for p in poses]) - truth, axis=1)


@pytest.fixture(scope="module")
def standing_start():
    """A Turtlebot that stands 4 s before driving its square, and a robot-sized crate 0.6 m from its start."""
    scenario = turtlebot_scenario("square", duration=9.0, seed=4, initial_wait=4.0)
    start = ground_truth(scenario, np.array([0.0]))[0, 1:3]
    crate = MovedObject((Box.from_bounds((-0.18, -0.177, 0.0), (0.18, 0.177, 0.354), "crate"),),
                        start=(start[0], start[1] - 0.6, 0.0), end=(start[0], start[1] - 0.6, 0.0),
                        t_move=1e9, name="crate")
    scenario = dataclasses.replace(scenario, distractors=(crate,))
    return scenario, _run(scenario)


def test_a_robot_standing_from_the_start_is_reported_offline_from_its_first_visible_frame(standing_start):
    scenario, (tracker, live, stamps, visible) = standing_start
    first_visible = stamps[np.argmax(visible)]
    smoothed = tracker.smoothed("turtlebot")
    # Live: nothing while it stands (the first cloud is the background), poses once it drove off.
    assert live and live[0].stamp > 4.0
    # Offline: from the first visible frame, and every visible frame after it.
    assert smoothed[0].stamp - first_visible <= 0.3
    assert _covered(smoothed, stamps)[visible].mean() >= 0.97
    assert tracker.fill.filled["turtlebot"] >= 4.0 / PERIOD - 2
    # Where it was: the filled poses are as accurate as the tracked ones (no drift to the crate).
    err = _errors(scenario, smoothed)
    assert err.max() < 0.06 and np.sqrt(np.mean(err**2)) < 0.03


def test_no_pose_on_the_robot_sized_crate(standing_start):
    """While both stand, the crate is as robot-like as the robot: neither is reported live; offline every
    pose lies on the robot, none on the crate."""
    scenario, (tracker, live, _, _) = standing_start
    crate_xy = np.array(scenario.distractors[0].start[:2])
    for poses in (live, tracker.smoothed("turtlebot")):
        xy = np.array([p.position[:2] for p in poses])
        assert np.min(np.linalg.norm(xy - crate_xy, axis=1)) > 0.4
    assert all(p.stamp > 4.0 for p in live)


def test_the_paper_profile_does_not_fill(standing_start):
    scenario, _ = standing_start
    tracker, live, _, _ = _run(scenario, TrackerConfig(profile="paper"))
    assert tracker.fill is None


def test_no_pose_while_the_robot_is_out_of_view():
    """The robot leaves through the door and comes back: the fill never crosses the time it is unseen."""
    scenario = turtlebot_scenario("leave_reenter", seed=2)
    tracker, live, stamps, visible = _run(scenario)
    smoothed = tracker.smoothed("turtlebot")
    assert smoothed
    at = np.array([p.stamp for p in smoothed])
    unseen = stamps[~visible]
    # Every pose lies within half a period of a frame in which the robot is visible.
    seen_stamps = stamps[visible]
    assert np.all(np.min(np.abs(at[:, None] - seen_stamps[None, :]), axis=1) <= 0.5 * PERIOD + 1e-9)
    assert len(unseen) > 5  # the scenario does take it out of view
    assert _errors(scenario, smoothed).max() < 0.15


def test_memory_is_bounded_by_the_fill_span():
    """Only the clouds of the last fill_span seconds are kept, however long the run."""
    scenario = turtlebot_scenario("static", duration=8.0, seed=1)  # never moves: without the shape search
    cfg = TrackerConfig(tracking={"fill_span": 1.0, "shape_search": False})  # never reported, never filled
    tracker, live, stamps, _ = _run(scenario, cfg)
    assert not live and not tracker.smoothed("turtlebot")
    kept = [item[1] for item in tracker.fill._store]
    assert kept and max(kept) - min(kept) <= 1.0 + 1e-9


def test_a_robot_that_never_moves_is_found_by_its_shape():
    """Live: reported once the shape search held a clear winner for search_frames frames; offline from the
    first frame; every pose on the robot."""
    scenario = turtlebot_scenario("static", duration=6.0, seed=1)
    tracker, live, stamps, visible = _run(scenario)
    frames = TrackerConfig().tracking.search_frames
    assert live and live[0].stamp <= stamps[frames - 1] + 1e-9
    assert visible.all() and _covered(live, stamps)[frames - 1:].all()  # then every frame, standing still
    smoothed = tracker.smoothed("turtlebot")
    assert _covered(smoothed, stamps)[visible].mean() == 1.0
    assert _errors(scenario, smoothed).max() < 0.05
    assert tracker.search.adopted == 1
