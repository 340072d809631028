"""Partial views (issue 10, item 3): the visible part of a model, the part error, the model part of a merged
cluster, and a round robot seen only as a few LiDAR slices at 4-6 m, tracked without a pose on its static twin."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from rptrack import Tracker, TrackerConfig
from rptrack.pipeline.clusters import model_part
from rptrack.sim import ground_truth, iter_frames
from rptrack.sim.paths import static_path
from rptrack.sim.scenarios import make_scenario
from rptrack.sim.scene import Actor, Robot
from rptrack.tracking.errors import static_error
from rptrack.tracking.partial import PartHistory, PartViews, cluster_shape_error
from rptrack.types import Cluster, RobotModel

ROUND = RobotModel("turtlebot", 0.354, 0.354, 0.354, shape="cylinder")
CART = RobotModel("cart", 0.6, 0.4, 0.3)


def test_round_robot_seen_level_shows_its_near_half():
    """A sensor level with the robot's centre, 5 m away: the arc facing it, to 70 degrees from the view (20
    degrees off edge-on; the tangent points lie at 88): across the view 2 r sin 70, along it r (1 - cos 70);
    its height. At 0.3 m the tangent points (acos(r/d) = 54 degrees) end the arc."""
    r = 0.177
    views = PartViews([[0.0, 0.0, 0.5 * 0.354]])  # level with the model's centre: the top face is not seen
    arc = math.radians(70.0)
    ext = views.extents(ROUND, [[5.0, 0.0, 0.177]], [0.3])[0]
    assert ext == pytest.approx([2 * r * math.sin(arc), r * (1 - math.cos(arc)), 0.354], abs=1e-9)
    near = views.extents(ROUND, [[0.3, 0.0, 0.177]], [0.3])[0]
    q = r / 0.3
    assert near == pytest.approx([2 * r * math.sqrt(1 - q * q), r * (1 - q), 0.354], abs=1e-9)


def test_a_sensor_looking_down_sees_the_whole_footprint():
    views = PartViews([[0.0, 0.0, 2.5]])  # a ToF camera in a corner, 2 m away: 40 degrees down
    assert views.extents(ROUND, [[2.0, 0.0, 0.177]], [0.0])[0] == pytest.approx([0.354, 0.354, 0.354])
    assert views.extents(CART, [[2.0, 0.0, 0.15]], [0.0])[0] == pytest.approx([0.6, 0.4, 0.3])


def test_a_box_seen_head_on_hides_its_depth_and_at_45_degrees_shows_both_sides():
    views = PartViews([[0.0, 0.0, 0.15]])
    head_on = views.extents(CART, [[4.0, 0.0, 0.15]], [math.pi / 2])[0]  # length across the view
    assert head_on == pytest.approx([0.6, 0.0, 0.3], abs=1e-9)
    corner = views.extents(CART, [[4.0, 0.0, 0.15]], [math.pi / 4])[0]
    assert corner == pytest.approx([0.6, 0.4, 0.3])
    # 10 degrees off head-on: the face along the view shows sin(10)/sin(20) of the depth.
    oblique = views.extents(CART, [[4.0, 0.0, 0.15]], [math.pi / 2 - math.radians(10)])[0]
    assert oblique[1] == pytest.approx(0.4 * math.sin(math.radians(10)) / math.sin(math.radians(20)))


def test_a_side_slice_fits_the_visible_part_far_better_than_the_whole_model():
    """The far Turtlebot's typical box (0.31 x 0.13, 0.33 high down to the floor): 0.6 against the whole model,
    the static error against its visible part (computed here directly) with the part error."""
    views = PartViews([[0.0, 0.0, 0.177]])
    center = [[5.0, 0.0, 0.18]]
    dims = np.array([[0.31, 0.13, 0.29]])
    floor = np.array([[0.31, 0.13, 0.33]])
    whole = float(np.min([static_error(dims[0], ROUND.dims), static_error(floor[0], ROUND.dims)]))
    seen = views.extents(ROUND, center, [0.0])[0]
    part = float(views.error(ROUND, floor, center, [0.0])[0])
    assert whole > 0.55
    assert part == pytest.approx(float(static_error(floor[0], seen)), abs=1e-12)
    assert part < 0.1
    c = Cluster(center=np.array(center[0]), dims=dims[0], yaw=0.0, n_points=40, floor_dims=floor[0])
    assert cluster_shape_error(c, ROUND, views=views) == pytest.approx(part)
    assert cluster_shape_error(c, ROUND) == pytest.approx(whole)


@pytest.mark.parametrize("dims", [(0.05, 0.03, 0.66),   # a table leg: taller than the robot
                                  (0.8, 0.1, 0.3),      # a piece of wall: longer
                                  (0.42, 0.3, 0.3)])    # wider than the model by more than the tolerance
def test_what_exceeds_the_model_is_no_part_of_it(dims):
    views = PartViews([[0.0, 0.0, 0.177]])
    d = np.array([dims])
    assert not views.inside(ROUND, d)[0]
    assert views.error(ROUND, d, [[5.0, 0.0, 0.2]], [0.0])[0] == math.inf


def test_partial_views_refuse_bad_input():
    with pytest.raises(ValueError):
        PartViews(np.zeros((0, 3)))
    with pytest.raises(ValueError):
        PartViews([[0.0, 0.0, math.nan]])
    with pytest.raises(ValueError):
        PartViews([[0.0, 0.0, 1.0]], tolerance=-0.1)


def _arc(center, r=0.177, rings=(0.1, 0.2, 0.3), n=30):
    """Points on the near half (toward -x) of a round robot's side, one row per ring height."""
    a = np.linspace(math.pi / 2, 3 * math.pi / 2, n)
    return np.array([[center[0] + r * math.cos(t), center[1] + r * math.sin(t), z] for z in rings for t in a],
                    np.float32)


def test_model_part_leaves_out_a_neighbour_that_rises_above_the_model():
    """A robot passing 12 cm from a table leg: one region-growing cluster; the model part keeps the robot only."""
    robot = _arc((4.0, 0.0))
    leg = np.array([[4.0 - 0.177 - 0.04, 0.30, z] for z in np.arange(0.05, 0.7, 0.05)], np.float32)  # beside it
    cloud = np.vstack([robot, leg])
    box = Cluster(center=np.array([4.0, 0.0, 0.177]), dims=np.array([0.454, 0.454, 0.454]), yaw=0.0, n_points=0)
    part = model_part(cloud, box, top=0.404, gap=0.05, radius=0.2, method="min_area", stamp=1.0)
    assert part is not None and part.n_points == len(robot)
    assert part.dims[2] == pytest.approx(0.2, abs=1e-6)
    assert part.points.shape == (len(robot), 3)


def test_model_part_of_a_wall_or_a_chair_is_nothing():
    """Cropped to the model's box, a wall (or a chair's side) would look like a robot's part: everything in the
    crop stands under points above the model's height, so nothing is left."""
    ys, zs = np.meshgrid(np.arange(-1.0, 1.0, 0.03), np.arange(0.05, 1.5, 0.05))
    wall = np.column_stack([np.full(ys.size, 4.0), ys.ravel(), zs.ravel()]).astype(np.float32)
    box = Cluster(center=np.array([4.1, 0.0, 0.177]), dims=np.array([0.454, 0.454, 0.454]), yaw=0.0, n_points=0)
    assert model_part(wall, box, top=0.404, gap=0.05, radius=0.2, method="min_area", stamp=1.0) is None
    with pytest.raises(ValueError):
        model_part(wall, box, top=-0.1, gap=0.05, radius=0.2, method="min_area", stamp=1.0)


def _run(scenario, config=None):
    """Tracks a simulated recording: (frames' stamps, which frames show the robot, live poses, offline poses)."""
    viewpoints = [np.asarray(c.position, np.float64) for c in scenario.cameras]
    tracker = Tracker([ROUND], config or TrackerConfig(refine={"sensor": "lidar"}), viewpoints=viewpoints)
    stamps, visible, live = [], [], []
    for frame in iter_frames(scenario, info=True):
        live += tracker.process(frame.points, frame.stamp)
        stamps.append(frame.stamp)
        visible.append(bool(frame.visible_robots[0]))
    return np.array(stamps), np.array(visible), live, tracker.smoothed("turtlebot")


def _covered(stamps, poses):
    at = np.array([p.stamp for p in poses])
    return np.array([len(at) > 0 and bool(np.min(np.abs(at - s)) < 1e-6) for s in stamps])


def _errors(scenario, poses):
    truth = ground_truth(scenario, np.array([p.stamp for p in poses]))[:, 1:4]
    return np.linalg.norm(np.array([p.position for p in poses]) - truth, axis=1)


def test_far_turtlebot_under_a_spinning_lidar_is_tracked_from_the_first_frame():
    """spinning_far_turtlebot (2-3 side slices of 20-70 points, 4-6 m), 12 s including the passes next to the
    chair and the table's legs: every visible frame tracked offline, from the first, within 6 cm throughout;
    the default profile without partial views never reports it in the first 7 s."""
    scenario = make_scenario("spinning_far_turtlebot", duration=12.0)
    stamps, visible, live, offline = _run(scenario)
    covered = _covered(stamps, offline)
    assert covered[visible].mean() >= 0.97
    assert offline[0].stamp == pytest.approx(stamps[np.argmax(visible)])
    assert _errors(scenario, offline).max() < 0.06
    assert np.sqrt(np.mean(_errors(scenario, offline) ** 2)) < 0.025
    assert _covered(stamps, live)[visible].mean() >= 0.85
    off = TrackerConfig(refine={"sensor": "lidar"}, tracking={"partial_views": False})
    _, _, live_off, _ = _run(dataclasses.replace(scenario, duration=7.0), off)
    assert not live_off


def test_a_static_twin_beside_the_far_turtlebot_is_never_reported():
    """A second Turtlebot standing still 0.6 m beside the robot's circle, at the same range: while both stand
    (the first 3 s) neither is reported live (the shape search finds no clear winner); once the robot drives,
    only the robot is, and offline from the first frame on; no pose ever lies near the twin."""
    base = make_scenario("spinning_far_turtlebot", duration=10.0, initial_wait=3.0)
    twin_at = np.array([3.4, 3.9])
    scenario = dataclasses.replace(base, distractors=(Actor(Robot.turtlebot(), static_path(*twin_at, 0.0)),))
    stamps, visible, live, offline = _run(scenario)
    assert visible.all()
    for poses in (live, offline):
        at_twin = [np.linalg.norm(np.asarray(p.position)[:2] - twin_at) for p in poses]
        assert min(at_twin) > 0.4
        assert _errors(scenario, poses).max() < 0.06
    assert live and min(p.stamp for p in live) >= 3.0  # not while both stand (the robot drives off at 3 s)
    assert _covered(stamps, offline)[visible].mean() >= 0.97


def test_a_robot_in_the_air_has_no_parts():
    """A drone's box (its own dims inside its model) extended to the floor 1.5 m below is far taller than the
    model: no part error; its boxes exceed its model by its smear, not by what the sensor sees (item 4)."""
    drone = RobotModel("tello", 0.1, 0.1, 0.04)
    views = PartViews([[0.0, 0.0, 0.3]])
    floor = np.array([[0.08, 0.05, 1.52]])
    assert views.error(drone, floor, [[3.0, 0.0, 1.5]], [0.0])[0] == math.inf
    c = Cluster(center=np.array([3.0, 0.0, 1.5]), dims=np.array([0.08, 0.05, 0.03]), yaw=0.0, n_points=9,
                floor_dims=floor[0])
    assert cluster_shape_error(c, drone, views=views) == pytest.approx(cluster_shape_error(c, drone))


def test_part_history_gives_each_kept_clusters_part_error_once_computed():
    """The track's part errors equal the direct ones, oldest first, over the kept window only."""
    views = PartViews([[0.0, 0.0, 0.177]])
    history = PartHistory(3)
    rng = np.random.default_rng(3)
    clusters = [Cluster(center=np.array([5.0, rng.uniform(-1, 1), 0.18]), dims=np.array([0.31, 0.13, 0.29]),
                        yaw=float(rng.uniform(-3, 3)), n_points=40,
                        floor_dims=np.array([rng.uniform(0.25, 0.45), 0.13, 0.33])) for _ in range(5)]
    for c in clusters[:2]:
        history.add(c)
    assert len(history.errors(ROUND, views)) == 2
    for c in clusters[2:]:
        history.add(c)
    direct = [cluster_shape_error(c, ROUND, views=views) if views.inside(ROUND, c.floor_dims[None])[0] else math.inf
              for c in clusters[2:]]
    got = history.errors(ROUND, views)
    part = [float(views.error(ROUND, c.floor_dims[None], c.center[None], [c.yaw])[0]) for c in clusters[2:]]
    assert got == pytest.approx(part)
    assert all(d <= p for d, p in zip(direct, part, strict=True))  # the shape error takes the better of both


def test_a_far_turtlebot_driving_along_a_wall_is_never_placed_on_it():
    """The far Turtlebot's circle moved to 7 cm from the east wall at 5.3 m: its slices merge with the wall (one
    cluster, larger than the model: no part); every pose is still on the robot (the model part leaves out what
    stands under the wall's upper part), and it is tracked in 90% of the visible frames or more; without partial
    views it is never reported at all."""
    from rptrack.sim.paths import PATHS

    base = make_scenario("spinning_far_turtlebot", duration=12.0)
    scenario = dataclasses.replace(base, path=PATHS["circle"](center=(5.45, 2.5), radius=0.3))
    stamps, visible, live, offline = _run(scenario)
    assert offline and live
    for poses in (live, offline):
        assert _errors(scenario, poses).max() < 0.05
    assert _covered(stamps, offline)[visible].mean() >= 0.9
    off = TrackerConfig(refine={"sensor": "lidar"}, tracking={"partial_views": False})
    assert not _run(scenario, off)[2]
