"""The shape search's clustering (rptrack.tracking.search.search_clusters): cheaper, with the same winners.

It boxes only the components that could be a missing robot. What it leaves out must fit every missing
model at least ``search_max_error + search_margin`` badly (checked on random boxes against the tracks' own
error), and what it keeps must be the whole-cloud clustering's clusters, box for box (checked on simulated
frames of a furnished room, against the cluster detector run with every point foreground).
"""

from __future__ import annotations

import math

import numpy as np

from rptrack import RobotModel, Tracker, TrackerConfig
from rptrack.pipeline.clusters import ClusterDetection
from rptrack.sim import iter_frames, turtlebot_scenario
from rptrack.tracking.search import ShapeSearch, search_clusters, too_large_from
from rptrack.tracking.tracks import shape_error
from rptrack.types import Cluster

TURTLEBOT = RobotModel("turtlebot", 0.36, 0.354, 0.354)


def test_a_box_from_the_limit_on_fits_the_model_badly():
    rng = np.random.default_rng(5)
    for dims in [(0.36, 0.354, 0.354), (0.6, 0.4, 1.2), (0.5, 0.5, 0.2), (0.45, 0.45, 0.3)]:
        threshold = 0.35
        limit = too_large_from(dims, threshold)
        assert math.isfinite(limit) and limit > max(dims)
        # Boxes whose longest side is at least the limit, of every shape: thin poles, flat plates, cubes.
        longest = limit * (1.0 + rng.exponential(0.5, 20_000))
        others = longest[:, None] * rng.uniform(0.0, 1.0, (20_000, 2)) ** rng.choice([0.3, 1.0, 3.0], (20_000, 1))
        boxes = np.column_stack([longest, others])
        rng.permuted(boxes, axis=1, out=boxes)
        floor = boxes + np.column_stack([np.zeros((20_000, 2)), rng.uniform(0, 0.5, 20_000)])
        err = shape_error(boxes, floor, np.asarray(dims), 0.05)
        assert err.min() >= threshold
    # The bound leaves out what matters: for a Turtlebot anything with a side over about 0.65 m (a wall, a table).
    assert too_large_from((0.36, 0.354, 0.354), 0.35) < 0.7
    # A model whose error stays low for some boxes of any size has no such side: nothing is left out for it.
    assert too_large_from((0.3, 0.3, 0.3), 2.0) == math.inf


def _key(c):
    return (*np.round(c.center, 6), *np.round(c.dims, 6), round(c.yaw, 6), c.n_points)


def test_the_search_keeps_every_cluster_that_could_be_the_robot_box_for_box():
    cfg = TrackerConfig()
    tracker = Tracker([TURTLEBOT], cfg)
    scenario = turtlebot_scenario("static", duration=1.0, seed=1)
    threshold = cfg.tracking.search_max_error + cfg.tracking.search_margin
    seen = 0
    for points, stamp in iter_frames(scenario):
        tracker.process(points, stamp)
        ng = tracker.last_no_ground
        full = ClusterDetection(cfg.clusters).process(ng, np.ones(len(ng), bool), stamp)
        got = search_clusters(tracker.clusters.last.points, cfg.clusters, cfg.tracking, [TURTLEBOT], stamp)
        full_keys = [_key(c) for c in full]
        got_keys = [_key(c) for c in got]
        # A subset of the whole clustering, in its order, with the same boxes ...
        assert got_keys == [k for k in full_keys if k in set(got_keys)]
        # ... holding every cluster that could win or make a winner ambiguous, and none of the sparse ones.
        for c in full:
            err = shape_error(c.dims, c.dims, TURTLEBOT.dims, cfg.tracking.min_box_dim)
            if c.n_points >= cfg.tracking.sparse_points and err < threshold:
                assert _key(c) in got_keys
        assert all(c.n_points >= cfg.tracking.sparse_points for c in got)
        assert len(got) < len(full)  # the room's walls and furniture are left out
        seen += 1
    assert seen >= 4
    assert tracker.search.adopted == 1  # the standing robot was found by its shape



def _box(x, dims, n=200):
    return Cluster(center=np.array([x, 1.0, 0.18]), dims=np.array(dims, float), yaw=0.0, n_points=n)


def _search_run(frames):
    """Frame by frame, whether the shape search adopts the robot (default profile's search settings)."""
    search = ShapeSearch(TrackerConfig(profile="default").tracking)
    return ["turtlebot" in search.step(frame, [TURTLEBOT], [], 0.2 * k) for k, frame in enumerate(frames)]


def test_one_frame_in_which_nothing_fits_does_not_end_a_standing_robots_run():
    """A second camera's stray point widens the robot's box for a frame: nothing fits the model then, and
    the candidate waits (that frame is no win); a second such frame ends it, as does an ambiguous one."""
    robot, widened = _box(1.2, (0.39, 0.38, 0.31)), _box(1.2, (0.53, 0.39, 0.33))
    assert _search_run([[robot], [robot], [widened], [robot]]) == [False, False, False, True]
    assert _search_run([[robot], [widened], [widened], [robot], [robot]]) == [False] * 5
    twin = _box(2.5, (0.38, 0.37, 0.32))  # a robot-sized box beside it: ambiguous, the run ends
    assert _search_run([[robot], [robot], [robot, twin], [robot]]) == [False] * 4
