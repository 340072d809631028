"""Identical robots: the passing-lanes scenario, and two identical Turtlebots keeping their identities."""

from __future__ import annotations

import numpy as np
import pytest

from rptrack import Tracker, TrackerConfig
from rptrack.sim import ground_truth, iter_frames
from rptrack.sim.scenarios import make_scenario, passing_lanes


def test_lanes_pass_head_on_at_their_separation():
    """Neighbours drive opposite ways and meet in the middle of the lanes, ``separation`` apart, twice a lap."""
    a, b = passing_lanes(separation=0.55, count=2, length=1.4)
    t = np.linspace(0.0, 2 * a.total_time, 4000)
    pa, pb = a(t), b(t)
    gap = np.linalg.norm(pa[:, :2] - pb[:, :2], axis=1)
    assert gap.min() >= 0.55 - 1e-6 and gap.min() <= 0.56
    closest = t[np.r_[False, (gap[1:-1] < gap[:-2]) & (gap[1:-1] <= gap[2:]), False]]
    assert len(closest) >= 3  # met going, coming back, and again on the next lap


def test_two_identical_turtlebots_passing_keep_their_identities():
    sc = make_scenario("tof_turtlebot_pass", duration=16.0, seed=0)
    models = sc.models
    assert models[0].dims.tolist() == models[1].dims.tolist()  # only motion tells them apart
    tracker = Tracker(models, TrackerConfig(), viewpoints=[c.position for c in sc.cameras])
    for points, stamp in iter_frames(sc):
        tracker.process(points, stamp)
    for m in models:
        poses = tracker.smoothed(m.name)
        at = np.array([p.stamp for p in poses])
        est = np.array([p.position for p in poses])
        dist = np.stack([np.linalg.norm(est - ground_truth(sc, at, robot=j)[:, 1:4], axis=1) for j in range(2)])
        mine = int(np.argmin(dist[:, 0]))
        assert len(poses) > 60
        assert (dist[mine] < 0.1).all(), (m.name, dist[mine].max())  # on one robot from start to end


def test_a_fleet_on_the_command_line_names_its_robots():
    from rptrack.models import parse_models

    fleet = parse_models(["turtlebot:3", "pepper", "bot=0.5,0.4,0.3:2"])
    assert [m.name for m in fleet] == ["turtlebot_1", "turtlebot_2", "turtlebot_3", "pepper", "bot_1", "bot_2"]
    assert all(m.dims.tolist() == [0.36, 0.354, 0.354] for m in fleet[:3])
    assert fleet[-1].dims.tolist() == [0.5, 0.4, 0.3]
    for bad, why in ((["turtlebot:0"], "1 to 64"), (["turtlebot", "turtlebot"], "given twice"),
                     (["turtlebot:2", "turtlebot_1=pepper"], "turtlebot_1 is given twice")):
        with pytest.raises(ValueError, match=why):
            parse_models(bad)


def test_track_writes_one_trajectory_per_fleet_robot(tmp_path):
    from typer.testing import CliRunner

    from rptrack.cli import app
    from rptrack.sim.bag import write_bag

    write_bag(make_scenario("tof_turtlebot_pass", duration=6.0, seed=0), tmp_path / "rec", "mcap")
    res = CliRunner().invoke(app, ["track", str(tmp_path / "rec"), "--all-topics", "--model", "turtlebot:2",
                                   "--out", str(tmp_path / "est.tum")])
    assert res.exit_code == 0, res.output
    for name in ("turtlebot_1", "turtlebot_2"):
        assert f"{name}: " in res.output
        assert (tmp_path / f"est_{name}.tum").is_file()


def test_a_model_in_centimetres_is_refused():
    from rptrack.models import parse_model

    with pytest.raises(ValueError, match="centimetres"):
        parse_model("36,35.4,35.4")
    with pytest.raises(ValueError, match="metres"):
        parse_model("bot=0.5,0.4,0.001")
    assert parse_model("crazyflie").height == pytest.approx(0.029)


def _box_points(center, dims, spacing=0.02):
    """The surface-filling grid of points of an axis-aligned box (a robot's body as a sensor sees it)."""
    axes = [np.arange(-d / 2, d / 2 + 1e-9, spacing) for d in dims]
    g = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    return g + np.asarray(center)


def test_a_merged_cluster_of_two_model_boxes_is_split_into_both():
    from rptrack import _core
    from rptrack.tracking.fleet import split_cluster
    from rptrack.types import Cluster

    dims = (0.36, 0.354, 0.354)
    a, b = np.array([1.0, 1.0, 0.177]), np.array([1.45, 1.0, 0.177])  # 0.45 m apart: 9 cm between the bodies
    pts = np.vstack([_box_points(a, dims), _box_points(b, dims)]).astype(np.float32)
    center, box_dims, yaw = _core.yaw_box(pts)
    merged = Cluster(center=np.asarray(center, np.float64), dims=np.asarray(box_dims, np.float64), yaw=float(yaw),
                     n_points=len(pts))
    assert merged.dims.max() > 0.8  # one cluster of both robots
    # The tracks' predictions lie 6 cm off the true centres, towards each other.
    seeds = np.array([a + [0.06, 0.02, 0], b - [0.06, 0.02, 0]])
    parts = split_cluster(pts, merged, seeds, "pca")
    for part, truth in zip(parts, (a, b), strict=True):
        assert part is not None
        assert np.linalg.norm(part.center[:2] - truth[:2]) < 0.01
        assert sorted(part.dims[:2]) == pytest.approx(sorted(dims[:2]), abs=0.03)
        assert part.n_points == len(pts) // 2


def test_the_split_kernel_refuses_bad_input():
    from rptrack import _core

    pts = np.zeros((4, 3), np.float32)
    seeds = np.zeros((2, 3), np.float32)
    with pytest.raises(ValueError, match="seeds"):
        _core.split_cluster(pts, [0, 0, 0], [1, 1, 1], 0.0, 0.1, np.zeros((0, 3), np.float32))
    with pytest.raises(ValueError, match="margin"):
        _core.split_cluster(pts, [0, 0, 0], [1, 1, 1], 0.0, -1.0, seeds)
    with pytest.raises(ValueError, match="center"):
        _core.split_cluster(pts, [np.nan, 0, 0], [1, 1, 1], 0.0, 0.1, seeds)
    with pytest.raises(ValueError, match="seeds"):
        _core.split_cluster(pts, [0, 0, 0], [1, 1, 1], 0.0, 0.1, np.full((1, 3), np.inf, np.float32))


def _track_fleet(sc, starts=None):
    tracker = Tracker(sc.models, TrackerConfig(), viewpoints=[c.position for c in sc.cameras], starts=starts)
    live = {m.name: [] for m in sc.models}
    for points, stamp in iter_frames(sc):
        for pose in tracker.process(points, stamp):
            live[pose.robot].append(pose)
    return tracker, live


def _nearest_robot(sc, poses):
    at = np.array([p.stamp for p in poses])
    est = np.array([p.position for p in poses])
    return np.stack([np.linalg.norm(est - ground_truth(sc, at, robot=j)[:, 1:4], axis=1)
                     for j in range(len(sc.models))])


def test_a_pass_at_half_a_metre_keeps_identities_live_and_offline():
    """Two identical Turtlebots passing head-on 0.5 m apart (their clusters merge), named by where they start:
    every live and every offline pose lies on its own robot, and the merged frames were split."""
    sc = make_scenario("tof_turtlebot_pass", duration=16.0, seed=0, separation=0.5)
    starts = {m.name: tuple(ground_truth(sc, np.array([0.0]), robot=j)[0, 1:3]) for j, m in enumerate(sc.models)}
    starts = dict(zip(starts, list(starts.values())[::-1], strict=True))  # names the other way round than robots
    tracker, live = _track_fleet(sc, starts)
    for j, m in enumerate(sc.models):
        own = 1 - j
        for kind, poses in (("live", live[m.name]), ("offline", tracker.smoothed(m.name))):
            dist = _nearest_robot(sc, poses)
            assert len(poses) > 60, (m.name, kind, len(poses))
            assert (dist[own] < 0.1).all(), (m.name, kind, dist[own].max())
        assert any(p.extra.get("split") for p in live[m.name])  # the merge was split, not skipped


def test_identical_robots_without_starts_are_named_in_the_order_found():
    from rptrack.cli_fleet import naming_line
    from rptrack.models import parse_models

    # Both stand in view at the start and are seen together by the shape search: turtlebot_1 is the one further
    # west (robot 0 starts at x = 1.0 m, robot 1 at x = 2.4 m), and each name stays on its robot.
    sc = make_scenario("tof_turtlebot_pass", duration=14.0, seed=0, separation=0.5)
    tracker, _live = _track_fleet(sc)
    for j, m in enumerate(sc.models):
        poses = tracker.smoothed(m.name)
        assert (_nearest_robot(sc, poses)[j] < 0.1).all(), m.name
    assert "order the tracker first saw them" in naming_line(parse_models(["turtlebot:2"]), {})
    assert naming_line(parse_models(["turtlebot", "pepper"]), {}) is None


def test_starts_are_checked():
    from rptrack.cli_fleet import parse_start_at
    from rptrack.models import parse_models

    models = parse_models(["turtlebot:2"])
    assert parse_start_at(["turtlebot_1=1.5,-0.25"]) == {"turtlebot_1": (1.5, -0.25)}
    for bad in (["turtlebot_1=1"], ["turtlebot_1"], ["=1,2"], ["turtlebot_1=a,b"], ["turtlebot_1=nan,1"]):
        with pytest.raises(ValueError, match="NAME=X,Y"):
            parse_start_at(bad)
    with pytest.raises(ValueError, match="twice"):
        parse_start_at(["turtlebot_1=1,2", "turtlebot_1=2,3"])
    with pytest.raises(ValueError, match="not a tracked robot"):
        Tracker(models, starts={"turtlebot_3": (1.0, 2.0)})
    with pytest.raises(ValueError, match="two finite numbers"):
        Tracker(models, starts={"turtlebot_1": (1.0, np.inf)})


def test_track_names_and_writes_three_trajectories(tmp_path):
    from typer.testing import CliRunner

    from rptrack.cli import app
    from rptrack.sim.bag import write_bag

    write_bag(make_scenario("tof_three_turtlebots_pass", duration=5.0, seed=0), tmp_path / "rec", "mcap")
    res = CliRunner().invoke(app, ["track", str(tmp_path / "rec"), "--all-topics", "--model", "turtlebot:3",
                                   "--start-at", "turtlebot_3=1.0,1.15", "--out", str(tmp_path / "est.tum")])
    assert res.exit_code == 0, res.output
    assert "identical robots turtlebot_1, turtlebot_2, turtlebot_3: turtlebot_3 by --start-at" in res.output
    for name in ("turtlebot_1", "turtlebot_2", "turtlebot_3"):
        rows = np.loadtxt(tmp_path / f"est_{name}.tum", ndmin=2)
        assert len(rows) > 10, name
    # turtlebot_3 is the robot told: the one on the southern lane (y = 1.15 m) from its first pose to its last
    assert np.abs(np.loadtxt(tmp_path / "est_turtlebot_3.tum", ndmin=2)[:, 2] - 1.15).max() < 0.1
    res = CliRunner().invoke(app, ["track", str(tmp_path / "rec"), "--model", "turtlebot:3",
                                   "--start-at", "robot=1,2"])
    assert res.exit_code == 2 and "not a tracked robot" in res.output


def test_the_offline_fill_never_takes_a_box_holding_another_robot():
    """A robot looked for offline where it was last measured, in a frame where the other robot of its model
    was measured close beside it: a box holding the other robot's centre is refused (the smoothed trajectory
    would blend the two), though it is shaped like the robot and lies near its place; its own box is taken."""
    from rptrack.models import parse_models
    from rptrack.tracking.fill import TrajectoryFill
    from rptrack.types import Cluster

    models = parse_models(["turtlebot:2"])

    def box(x, dims=(0.36, 0.354, 0.354)):
        return Cluster(center=np.array([x, 1.0, 0.177]), dims=np.asarray(dims, np.float64), yaw=0.0, n_points=150)

    cloud = np.zeros((1, 3), np.float32)
    for grown, taken in ((box(1.1, (0.42, 0.36, 0.354)), False), (box(1.02), True)):
        fill = TrajectoryFill(models, TrackerConfig(), lambda cloud, last, stamp, model, g=grown: g)
        fill.frame(0, 0.0, cloud, {"turtlebot_1": (box(1.0), 0), "turtlebot_2": (box(1.6), 1)})
        fill.frame(1, 0.2, cloud, {"turtlebot_2": (box(1.3), 1)})  # turtlebot_1 not measured: filled?
        assert (1 in fill.measured["turtlebot_1"]) is taken


def test_the_gate_and_the_ambiguity_rule_by_hand():
    from rptrack.tracking import fleet

    # A prediction 0.1 m std on every axis: a cluster 0.1 m off along x is one standard deviation away, widened
    # by the gate's floor (0.12 m over the whole gate).
    floor = fleet.GATE_FLOOR**2 / fleet.GATE
    d2 = fleet.mahalanobis2([[0.1, 0.0, 0.0], [0.0, 0.0, 0.0]], [0.0, 0.0, 0.0], 0.01 * np.eye(3))
    assert d2 == pytest.approx([0.01 / (0.01 + floor), 0.0])
    # A covariance coupling x and y (the solve) against its diagonal (the per-axis division) and by hand.
    cov = np.array([[0.02, 0.01, 0.0], [0.01, 0.02, 0.0], [0.0, 0.0, 0.03]])
    pts = np.array([[0.1, -0.1, 0.05], [0.2, 0.1, 0.0]])
    c = cov + floor * np.eye(3)
    assert fleet.mahalanobis2(pts, np.zeros(3), cov) == pytest.approx([p @ np.linalg.inv(c) @ p for p in pts])
    diag = np.diag(np.diagonal(cov))
    assert fleet.mahalanobis2(pts, np.zeros(3), diag) == pytest.approx(
        [sum(p[k] ** 2 / (cov[k, k] + floor) for k in range(3)) for p in pts])
    # Matched to cluster 0 at d2 = 1: a rival at 2.5 (within AMBIGUITY = 2) makes it ambiguous unless another
    # robot took the rival; one at 5 does not; one outside the gate never does.
    assert fleet.ambiguous(np.array([1.0, 2.5, np.inf]), 0, set())
    assert not fleet.ambiguous(np.array([1.0, 2.5, np.inf]), 0, {1})
    assert not fleet.ambiguous(np.array([1.0, 5.0]), 0, set())
    assert not fleet.ambiguous(np.array([1.0, fleet.GATE + 0.5]), 0, set())


def test_a_robot_found_again_gets_its_own_name():
    from rptrack.models import parse_models
    from rptrack.tracking import fleet
    from rptrack.types import Cluster

    a, b, pepper = parse_models(["turtlebot:2", "pepper"])
    assert fleet.fleet_names([a, b, pepper]) == {a.name, b.name}
    seen = {a.name: np.array([1.0, 1.0, 0.2]), b.name: np.array([3.0, 1.0, 0.2])}
    here = Cluster(center=np.array([2.8, 1.1, 0.2]), dims=np.array(a.dims), yaw=0.0, n_points=100)
    assert fleet.nearest_identity(here, a, [a, b], seen, {}) is b  # 0.22 m from where b was last seen
    assert fleet.nearest_identity(here, a, [a, b], {}, {b.name: (2.9, 1.0)}) is b  # ... or from b's start
    assert fleet.nearest_identity(here, a, [a, b], {}, {}) is a  # neither: the search's own choice
    assert fleet.nearest_identity(here, pepper, [a, b, pepper], seen, {}) is pepper  # not of the fleet
