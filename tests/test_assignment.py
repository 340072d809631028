"""Global assignment: the matching kernel against brute force, and the tracker's use of it."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rptrack.config import TrackingConfig
from rptrack.tracking.assignment import min_cost_matching
from rptrack.tracking.tracks import TrackManager, _deferred_acceptance
from rptrack.types import Cluster, RobotModel


def brute_force(cost: np.ndarray, limit) -> float:
    """The best total weight sum(limit - cost) over every partial one-to-one matching of allowed pairs."""
    n, m = cost.shape
    lim = np.broadcast_to(np.asarray(limit, dtype=float), cost.shape)
    best = 0.0
    for k in range(1, min(n, m) + 1):
        for rows in itertools.combinations(range(n), k):
            for cols in itertools.permutations(range(m), k):
                pairs = list(zip(rows, cols, strict=True))
                if all(cost[r, c] < lim[r, c] for r, c in pairs):
                    best = max(best, sum(lim[r, c] - cost[r, c] for r, c in pairs))
    return best


@settings(max_examples=150, deadline=None)
@given(st.integers(1, 4), st.integers(1, 4), st.data())
def test_matching_is_optimal_and_one_to_one(n, m, data):
    values = data.draw(st.lists(st.floats(0, 1, allow_nan=False), min_size=n * m, max_size=n * m))
    cost = np.array(values).reshape(n, m)
    pairs = min_cost_matching(cost, 0.5)
    rows = [r for r, _ in pairs]
    cols = [c for _, c in pairs]
    assert len(set(rows)) == len(rows) and len(set(cols)) == len(cols)
    assert all(cost[r, c] < 0.5 for r, c in pairs)
    total = sum(0.5 - cost[r, c] for r, c in pairs)
    assert math.isclose(total, brute_force(cost, 0.5), abs_tol=1e-9)


@settings(max_examples=100, deadline=None)
@given(st.integers(1, 4), st.integers(1, 4), st.data())
def test_matching_with_a_limit_per_column_is_optimal(n, m, data):
    values = data.draw(st.lists(st.floats(0, 1.5, allow_nan=False), min_size=n * m, max_size=n * m))
    limits = np.array(data.draw(st.lists(st.sampled_from([0.5, 1.5]), min_size=m, max_size=m)))
    cost = np.array(values).reshape(n, m)
    pairs = min_cost_matching(cost, limits[None, :])
    assert all(cost[r, c] < limits[c] for r, c in pairs)
    total = sum(limits[c] - cost[r, c] for r, c in pairs)
    assert math.isclose(total, brute_force(cost, limits[None, :]), abs_tol=1e-9)


def test_matching_respects_allowed_and_non_finite():
    cost = np.array([[0.1, np.nan], [np.inf, 0.2]])
    assert min_cost_matching(cost, 0.5) == [(0, 0), (1, 1)]
    assert min_cost_matching(cost, 0.5, allowed=[[False, True], [True, True]]) == [(1, 1)]
    assert min_cost_matching(np.zeros((0, 3)), 0.5) == []


def test_global_differs_from_stable_matching_where_the_sum_is_better():
    # Cluster 0 is nearest track 0, but taking it pushes cluster 1 onto a poor track (0.45): stable
    # matching does that (0.1 + 0.45), the global one gives 0.2 + 0.15.
    err = np.array([[0.1, 0.2], [0.15, 0.45]])
    allowed = err < 0.5
    assert _deferred_acceptance(err, allowed, [0, 1]) == [0, 1]  # holder per track
    assert min_cost_matching(err, 0.5, allowed) == [(0, 1), (1, 0)]


class _StubTrack:
    def __init__(self, tid, errors):
        self.id, self.errors, self.valid = tid, errors, True

    def mean_model_error(self, model, last=None, views=None):  # as Track.mean_model_error
        return self.errors[model.name]


A, B = RobotModel("a", 0.4, 0.4, 0.4), RobotModel("b", 1.2, 0.5, 0.4)


def test_global_selection_minimises_the_summed_model_error():
    t1 = _StubTrack(1, {"a": 0.10, "b": 0.15})
    t2 = _StubTrack(2, {"a": 0.20, "b": 0.45})
    greedy = TrackManager(TrackingConfig(assignment="stable"))
    greedy.tracks = [t1, t2]
    assert {k: v.id for k, v in greedy._select([A, B]).items()} == {"a": 1, "b": 2}
    glob = TrackManager(TrackingConfig(assignment="global"))
    glob.tracks = [t1, t2]
    assert {k: v.id for k, v in glob._select([A, B]).items()} == {"a": 2, "b": 1}


def test_global_selection_keeps_the_robot_on_its_track_between_near_equal_ones():
    t1 = _StubTrack(1, {"a": 0.12})
    t2 = _StubTrack(2, {"a": 0.10})
    mgr = TrackManager(TrackingConfig(assignment="global", keep_bonus=0.05))
    mgr.tracks = [t1, t2]
    mgr.selected = {"a": t1}
    assert mgr._select([A])["a"] is t1  # 0.12 - 0.05 beats 0.10
    t2.errors["a"] = 0.05
    assert mgr._select([A])["a"] is t2  # clearly better: the identity moves
    t1.errors["a"] = 0.6
    mgr.selected = {}
    assert mgr._select([A])["a"] is t2


def _box(x, y, dims, n=200):
    return Cluster(center=np.array([x, y, dims[2] / 2]), dims=np.array(dims, float), yaw=0.0, n_points=n)


def test_two_robots_crossing_keep_their_tracks():
    """A small and a long robot drive past each other 0.45 m apart; each keeps its track and identity."""
    small, big = (0.36, 0.35, 0.35), (0.48, 0.43, 1.2)
    for assignment in ("stable", "global"):
        mgr = TrackManager(TrackingConfig(assignment=assignment, validation_time=0.5))
        models = [RobotModel("small", *small), RobotModel("big", *big)]
        ids = {}
        for k in range(60):
            t = 0.1 * k
            x = -1.5 + 0.05 * k
            found = mgr.update([_box(x, 0.0, small), _box(-x, 0.45, big)], t, models)
            for name, (track, cluster) in found.items():
                ids.setdefault(name, track.id)
                assert track.id == ids[name], (assignment, name, k)
                want_x = x if name == "small" else -x
                assert abs(cluster.center[0] - want_x) < 1e-9
        assert set(ids) == {"small", "big"}


@pytest.mark.parametrize("weight, follows", [(0.0, "person"), (1.0, "robot")])
def test_after_a_split_the_robot_track_follows_the_robot_shaped_cluster(weight, follows):
    """A person walked past the robot; in the frame they split, the person's half is nearer the track."""
    pepper = RobotModel("pepper", 0.43, 0.48, 1.21)
    mgr = TrackManager(TrackingConfig(assignment="global", validation_time=0.5, robot_shape_weight=weight))
    for k in range(10):
        mgr.update([_box(0.0, 0.0, (0.43, 0.48, 1.21))], 0.1 * k, [pepper])
    robot_track = mgr.selected["pepper"]
    person, robot = _box(0.02, 0.0, (0.5, 0.4, 1.45)), _box(-0.38, 0.0, (0.42, 0.46, 1.2))
    found = mgr.update([person, robot], 1.0, [pepper])
    track, cluster = found["pepper"]
    assert track is robot_track
    assert cluster.center[0] == pytest.approx(0.02 if follows == "person" else -0.38)


def _validated(cfg: TrackingConfig, model: RobotModel, dims, n=200):
    mgr = TrackManager(cfg)
    for k in range(10):
        mgr.update([_box(0.03 * k, 0.0, dims, n)], 0.1 * k, [model])
    return mgr


def test_a_robot_track_takes_no_wall_grown_from_it_and_no_stray_points():
    """The robot leaves through a door: region growing runs into the wall beside it, then only stray points
    are left. Neither carries the robot's track away; it stays where the robot was last seen."""
    bot = RobotModel("bot", 0.36, 0.35, 0.35)
    cfg = TrackingConfig(assignment="global", validation_time=0.5, robot_shape_weight=1.0,
                         robot_max_shape_error=0.8, robot_min_point_share=0.1)
    mgr = _validated(cfg, bot, (0.36, 0.35, 0.35))
    track = mgr.selected["bot"]
    last = track.center.copy()
    wall = Cluster(center=np.array([0.6, 0.1, 0.75]), dims=np.array([1.3, 0.02, 1.5]), yaw=0.0, n_points=900)
    found = mgr.update([wall], 1.0, [bot], refind=lambda t: wall)
    assert "bot" not in found and mgr.tracks[0] is track
    np.testing.assert_allclose(track.center, last)
    stray = _box(0.4, 0.05, (0.0, 0.0, 0.0), n=3)
    found = mgr.update([stray], 1.1, [bot], refind=lambda t: stray)
    assert "bot" not in found and track.last_update == 1.1  # kept alive, not moved
    np.testing.assert_allclose(track.center, last)
    # The reference takes both.
    ref = _validated(TrackingConfig(validation_time=0.5), bot, (0.36, 0.35, 0.35))
    found = ref.update([wall], 1.0, [bot], refind=lambda t: wall)
    assert found["bot"][1] is wall


def _robot_and_box(t: float, robot_visible: bool = True, box_x: float = 0.6) -> list[Cluster]:
    """A Turtlebot at the origin and a robot-sized object (a 0.45 x 0.40 x 0.30 m crate) ``box_x`` beside it."""
    crate = Cluster(center=np.array([box_x, 0.0, 0.15]), dims=np.array([0.45, 0.40, 0.30]), yaw=0.0, n_points=200,
                    stamp=t)
    bot = Cluster(center=np.array([0.0, 0.0, 0.18]), dims=np.array([0.36, 0.354, 0.354]), yaw=0.0, n_points=200,
                  stamp=t)
    return [crate, bot] if robot_visible else [crate]


def test_the_robot_shape_bonus_never_moves_a_cluster_off_its_own_track():
    """Hand-computed margins (limit minus cost). The crate's model error against the Turtlebot is 0.297 and
    its continuous error against the robot's track 0.427 (0 against its own). On the robot's column its
    margin is 0.5 - 0.427 + 1.0 * (1 - 0.297) = 0.776; alone, that beat the 0.5 of its own track and the
    crate took the robot's track. Its own track's margin is raised by the same bonus, to 1.203."""
    from rptrack.tracking.errors import continuous_error, static_error

    bot = RobotModel("turtlebot", 0.36, 0.354, 0.354)
    crate_dims, crate_c = np.array([0.45, 0.40, 0.30]), np.array([0.6, 0.0, 0.15])
    shape = float(static_error(crate_dims, bot.dims))
    err = float(continuous_error(crate_dims, crate_c, bot.dims, np.array([0.0, 0.0, 0.18])))
    assert shape == pytest.approx(0.297, abs=1e-3) and err == pytest.approx(0.427, abs=1e-3)
    cfg = TrackingConfig(assignment="global", validation_time=0.5, robot_shape_weight=1.0, robot_max_shape_error=0.8)
    mgr = TrackManager(cfg)
    for k in range(10):
        mgr.update(_robot_and_box(0.1 * k), 0.1 * k, [bot])
    track = mgr.selected["turtlebot"]
    frame = _robot_and_box(1.0, robot_visible=False)
    errs = np.array([[err if t is track else 0.0 for t in mgr.tracks]])
    allowed = np.ones_like(errs, dtype=bool)
    cost, limits = mgr._robot_shape_cost(errs, allowed, frame, [bot])
    margins = (limits - cost)[0]
    col = mgr.tracks.index(track)
    assert margins[col] == pytest.approx(0.5 - err + (1 - shape))
    assert margins[1 - col] == pytest.approx(0.5 + (1 - shape))
    assert min_cost_matching(cost, limits, allowed) == [(0, 1 - col)]


@pytest.mark.parametrize("weight, wins", [(1.0, "robot"), (0.0, "odd")])
def test_the_robot_shape_bonus_still_picks_the_robot_among_clusters_near_its_track(weight, wins):
    """Two new clusters near the robot's track: an odd-shaped one where the robot was (continuous error
    0.13, model error 0.23) and a robot-shaped one 0.45 m away (0.19, 0). With the shape weight the robot's
    track takes the robot-shaped one (margin 0.5 - 0.19 + 1 against 0.5 - 0.13 + 0.77), without it the nearer."""
    bot = RobotModel("turtlebot", 0.36, 0.354, 0.354)
    cfg = TrackingConfig(assignment="global", validation_time=0.5, robot_shape_weight=weight)
    mgr = TrackManager(cfg)
    for k in range(10):
        mgr.update([_box(0.0, 0.0, (0.36, 0.354, 0.354))], 0.1 * k, [bot])
    odd, robot = _box(0.0, 0.0, (0.42, 0.30, 0.354)), _box(-0.45, 0.0, (0.36, 0.354, 0.354))
    found = mgr.update([odd, robot], 1.0, [bot])
    assert found["turtlebot"][1] is (robot if wins == "robot" else odd)


@pytest.mark.parametrize("profile", ["paper", "default"])
def test_an_occluded_robot_is_never_replaced_by_a_robot_sized_object_beside_it(profile):
    """The robot is missed for 1 s (occluded) while a crate 0.6 m away stays in view: nothing is published
    for the robot meanwhile, the crate keeps its own track, and the robot's track resumes on the robot.
    In the default profile re-finding is also given the crate (a crop around the robot's last box that grew
    into it) and must not take it; the paper profile re-finds whatever the crop holds, as the reference."""
    from rptrack import TrackerConfig

    bot = RobotModel("turtlebot", 0.36, 0.354, 0.354)
    mgr = TrackManager(TrackerConfig(profile=profile).tracking)
    t = 0.0
    for _ in range(30):
        mgr.update(_robot_and_box(t), t, [bot])
        t += 0.1
    robot_track = mgr.selected["turtlebot"]
    crate_track = next(tr for tr in mgr.tracks if tr is not robot_track)
    for k in range(20):
        visible = k >= 10
        refind = None if profile == "paper" else (lambda tr, t=t: _robot_and_box(t)[0])
        found = mgr.update(_robot_and_box(t, visible), t, [bot], refind=refind)
        if not visible:
            assert "turtlebot" not in found, (profile, k)
            assert crate_track.updated and crate_track.center[0] == pytest.approx(0.6)
        else:
            track, cluster = found["turtlebot"]
            assert track is robot_track and cluster.center[0] == pytest.approx(0.0)
        np.testing.assert_allclose(robot_track.center, [0.0, 0.0, 0.18])
        t += 0.1
