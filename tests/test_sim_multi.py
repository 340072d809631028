"""Several tracked robots in one simulated recording: ground truth, hit ids, visibility and files per robot,
and the library's two-robot scenario (a Turtlebot and Pepper on crossing loops that never meet)."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from rptrack.cli import app
from rptrack.io.tum import read_tum
from rptrack.sim import (
    Actor,
    Robot,
    Scenario,
    ground_truth,
    iter_frames,
    make_scenario,
    simulate,
    square_path,
    turtlebot_scenario,
)
from rptrack.sim.bag import ground_truth_paths, write_bag
from rptrack.sim.paths import wrap_angle
from rptrack.sim.scenarios import tof_corner

LOW_RES = (176, 144)


def two_robots(duration=4.0, **kw) -> Scenario:
    return make_scenario("tof_two_robots", duration=duration, **kw)


def centres(scenario: Scenario, t) -> np.ndarray:
    """(n_robots, T, 2) floor positions of the tracked robots at scene times ``t``."""
    return np.stack([actor.pose(t)[:, :2] for actor in scenario.actors])


def close_passes(distance: np.ndarray, below: float) -> int:
    """Local minima of a distance series that come below ``below``."""
    d = distance
    return int(np.sum((d[1:-1] < d[:-2]) & (d[1:-1] <= d[2:]) & (d[1:-1] < below)))


def crossings(p: np.ndarray, q: np.ndarray) -> int:
    """How many segments of polyline ``p`` (in the order driven) cross some segment of polyline ``q``."""
    a, b = p[:-1, None], p[1:, None]
    c, d = q[None, :-1], q[None, 1:]

    def side(o, u, v):
        return np.sign((u[..., 0] - o[..., 0]) * (v[..., 1] - o[..., 1])
                       - (u[..., 1] - o[..., 1]) * (v[..., 0] - o[..., 0]))

    hit = (side(a, b, c) * side(a, b, d) < 0) & (side(c, d, a) * side(c, d, b) < 0)
    return int(np.sum(hit.any(axis=1)))


# --- the API ---------------------------------------------------------------------------------------------


def test_one_robot_scenarios_are_unchanged():
    sc = turtlebot_scenario("square", duration=2.0, resolution=(88, 72))
    assert sc.others == () and sc.n_robots == 1 and len(sc.actors) == 1
    assert sc.models == [sc.robot.model] and sc.robot_names == ["turtlebot"]
    assert np.array_equal(ground_truth(sc), ground_truth(sc, robot=0))
    frame = next(iter_frames(sc, info=True))
    assert frame.poses.shape == (1, 4) and np.array_equal(frame.poses[0], frame.pose)
    assert frame.robot_masks.shape == (1, len(frame.points)) and np.array_equal(frame.robot_masks[0], frame.robot_mask)
    assert frame.visible_robots.tolist() == [frame.visible]
    rec = simulate(sc)
    assert rec.ground_truths.shape == (1, 10, 5) and rec.visible_robots.shape == (10, 1)
    assert np.array_equal(rec.visible_robots[:, 0], rec.visible)
    assert np.array_equal(rec.robot_counts[:, 0], rec.robot_points)


def test_ground_truth_per_robot_by_index_and_name():
    sc = two_robots()
    assert sc.n_robots == 2 and sc.robot_names == ["turtlebot", "pepper"]
    assert [m.name for m in sc.models] == ["turtlebot", "pepper"]
    assert np.allclose(sc.models[1].dims, (0.425, 0.48, 1.21)) and sc.models[0] == sc.robot.model
    assert [a.robot for a in sc.actors] == [sc.robot, sc.others[0].robot]
    for i, name in enumerate(sc.robot_names):
        gt = ground_truth(sc, robot=i)
        assert gt.shape == (sc.n_frames, 5) and np.array_equal(gt, ground_truth(sc, robot=name))
        assert np.allclose(gt[:, 0], sc.stamps)
        assert np.allclose(gt[:, 1:], sc.actors[i].pose(sc.stamps - sc.start_stamp))
        assert np.allclose(gt[:, 3], sc.actors[i].robot.height / 2)  # both stand on the floor
    assert np.array_equal(ground_truth(sc), ground_truth(sc, robot="turtlebot"))
    assert not np.allclose(ground_truth(sc, robot=0)[:, 1:3], ground_truth(sc, robot=1)[:, 1:3])
    at = np.array([0.5, 3.25])
    assert np.allclose(ground_truth(sc, at, robot="pepper")[:, 1:], sc.actors[1].pose(at))
    for bad in (2, -1, "r2d2"):
        with pytest.raises(ValueError, match="robot"):
            ground_truth(sc, robot=bad)


def test_robot_names_must_differ_and_others_be_actors():
    path = square_path()
    with pytest.raises(ValueError, match="distinct names.*turtlebot"):
        Scenario(robot=Robot.turtlebot(), path=path, others=(Actor(Robot.turtlebot(), square_path((2.5, 2.5))),))
    with pytest.raises(TypeError, match="Actor"):
        Scenario(others=(Robot.box(),))
    twin = Robot("cylinder", Robot.turtlebot().dims, "turtlebot_2")
    sc = Scenario(robot=Robot.turtlebot(), path=path, others=[Actor(twin, square_path((2.5, 2.5)))])
    assert isinstance(sc.others, tuple) and sc.robot_names == ["turtlebot", "turtlebot_2"]


def test_tracked_robots_come_first_in_the_scene():
    from rptrack.sim import WalkingPerson, person_path

    sc = two_robots()
    person = WalkingPerson(person_path())
    sc.distractors = (person,)
    scene = sc.scene()
    assert [a.robot.name for a in scene.actors[:2]] == ["turtlebot", "pepper"] and scene.actors[2] is person


def test_hit_ids_and_masks_per_robot():
    """Without mixed pixels every point a robot's mask marks lies in that robot's box (plus range noise), the
    masks of the robots are disjoint and say which scene object the ray hit."""
    base = two_robots(duration=16.0)
    sc = Scenario(room=base.room, cameras=[tof_corner(LOW_RES, mixed_pixels=0.0)], robot=base.robot,
                  path=base.path, others=base.others, rate_hz=1.0, duration=16.0, name="masks")
    n_static = len(sc.scene().static)
    dims = np.array([m.dims for m in sc.models])
    seen = np.zeros(2, dtype=int)
    for frame, truth in zip(iter_frames(sc, info=True), np.stack([ground_truth(sc, robot=i) for i in range(2)], 1),
                            strict=True):
        masks = frame.robot_masks
        assert masks.shape == (2, len(frame.points)) and masks.dtype == bool
        assert not np.any(masks[0] & masks[1])
        assert np.array_equal(masks[0], frame.robot_mask) and np.array_equal(frame.poses[0], frame.pose)
        assert np.allclose(frame.poses, truth[:, 1:])
        assert np.array_equal(frame.visible_robots, masks.sum(axis=1) >= sc.min_visible_points)
        assert frame.visible == frame.visible_robots[0]
        for i in range(2):
            assert np.array_equal(masks[i], frame.ids == n_static + i)
            x, y, z, yaw = frame.poses[i]
            d = frame.points[masks[i]].astype(np.float64) - (x, y, z)
            c, s = np.cos(yaw), np.sin(yaw)
            local = np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], d[:, 2]])
            assert np.all(np.abs(local) <= dims[i] / 2 + 0.05)
            seen[i] += len(local) > 0
    assert np.all(seen >= 14)


def test_recording_fields_per_robot():
    sc = two_robots(duration=6.0, resolution=LOW_RES)
    rec = simulate(sc)
    assert rec.ground_truths.shape == (2, 30, 5) and rec.visible_robots.shape == rec.robot_counts.shape == (30, 2)
    for i in range(2):
        assert np.array_equal(rec.ground_truths[i], ground_truth(sc, robot=i))
    assert np.array_equal(rec.ground_truth, rec.ground_truths[0])
    assert np.array_equal(rec.visible, rec.visible_robots[:, 0])
    assert np.array_equal(rec.robot_points, rec.robot_counts[:, 0])
    assert np.array_equal(rec.visible_robots, rec.robot_counts >= sc.min_visible_points)
    assert [int(m.sum()) for m in rec.robot_masks] == rec.robot_points.tolist()


# --- the library scenario --------------------------------------------------------------------------------


def test_two_robots_never_collide_pass_close_and_cross():
    """Checked on a 5 ms grid over the default duration and over two minutes (the loops' relative motion
    repeats every Turtlebot lap, so no phase drift can bring the robots together later)."""
    sc = two_robots(duration=None)
    turtlebot, pepper_path = (a.path for a in sc.actors)
    lap = turtlebot.period
    assert sc.duration == pytest.approx(turtlebot.total_time + 2.0)
    assert pepper_path.period == pytest.approx(lap / 2)
    for duration in (sc.duration, 120.0):
        t = np.arange(0.0, duration, 0.005)
        a, b = centres(sc, t)
        distance = np.linalg.norm(a - b, axis=1)
        assert distance.min() >= 0.6  # centres; 0.55 m would already keep the bodies apart
        laps = (duration - turtlebot.initial_wait) / lap
        assert close_passes(distance, 0.8) >= 3 * np.floor(laps)
        assert np.mean(distance < 0.8) > 0.2
    for path in (turtlebot, pepper_path):
        t = np.arange(0.0, 3.0, 0.01)
        assert t[np.argmax(path.moving(t))] <= 2.0  # both set off within the first 2 s
    t = np.arange(0.0, 40.0, 0.05)
    a, b = centres(sc, t)
    assert crossings(a, b) >= 4 and crossings(b, a) >= 8  # each robot drives through the other's track, repeatedly


def test_two_robots_stay_in_the_corner_cameras_view():
    sc = two_robots(duration=None)
    camera = sc.cameras[0]
    t = np.arange(0.0, sc.duration, 0.05)
    for actor in sc.actors:
        pose = actor.pose(t)
        for dz in (-actor.robot.height / 2, actor.robot.height / 2):
            p = (pose[:, :3] + (0.0, 0.0, dz) - camera.origin) @ camera.rotation
            assert np.all(p[:, 2] > 0)
            assert np.all(np.abs(p[:, 0] / p[:, 2]) < np.tan(np.radians(camera.hfov_deg / 2 - 3)))
            assert np.all(np.abs(p[:, 1] / p[:, 2]) < np.tan(np.radians(camera.vfov_deg / 2 - 3)))
        assert np.all(np.hypot(*(pose[:, :2] - (1.7, 1.7)).T) < 1.2)


def test_two_robots_are_each_visible_in_most_frames():
    """40 s at the camera's full resolution (about 2 s to simulate): each robot shows in at least 90 % of the
    frames; Pepper, the nearer of the two at times, hides the Turtlebot now and then."""
    rec = simulate(make_scenario("tof_two_robots", duration=40.0))
    assert len(rec) == 200
    visible = rec.visible_robots.mean(axis=0)
    assert np.all(visible >= 0.9), visible
    assert visible[1] == 1.0 and not rec.visible_robots[:, 0].all()
    assert np.median(rec.robot_counts, axis=0).min() > 200


def test_two_robot_scenario_takes_the_usual_arguments():
    sc = make_scenario("tof_two_robots", duration=3.0, seed=5, resolution=(88, 72), rate_hz=10.0)
    assert sc.n_frames == 30 and sc.seed == 5 and sc.cameras[0].width == 88 and sc.cameras[0].rate_hz == 10.0
    t = np.arange(0.0, 20.0, 0.01)
    closest = [np.linalg.norm(np.subtract(*centres(make_scenario("tof_two_robots", separation=s), t)), axis=1).min()
               for s in (0.8, 0.9)]
    assert closest[0] == pytest.approx(0.65, abs=1e-3) and closest[1] > 0.7  # the loops' parameters pass through


# --- files -----------------------------------------------------------------------------------------------


def assert_tum_is_truth(path, truth):
    rows = read_tum(path)
    assert rows.shape == (len(truth), 8)
    assert np.allclose(rows[:, 0], truth[:, 0], atol=1e-9) and np.allclose(rows[:, 1:4], truth[:, 1:4], atol=2e-6)
    yaw = 2 * np.arctan2(rows[:, 6], rows[:, 7])
    assert np.allclose(wrap_angle(yaw - truth[:, 4]), 0.0, atol=1e-6)


@pytest.mark.parametrize("fmt", ["mcap", "ros1"])
def test_write_bag_writes_a_ground_truth_per_robot(tmp_path, fmt):
    sc = two_robots(duration=2.0, resolution=(88, 72))
    out = tmp_path / ("rec.bag" if fmt == "ros1" else "rec")
    info = write_bag(sc, out, fmt)
    names = ["ground_truth_turtlebot.tum", "ground_truth_pepper.tum"]
    expected = [tmp_path / f"rec_{n}" for n in names] if fmt == "ros1" else [out / n for n in names]
    assert list(info["ground_truths"]) == ["turtlebot", "pepper"]
    assert list(info["ground_truths"].values()) == expected == ground_truth_paths(sc, out, fmt)
    assert info["ground_truth"] == expected[0]
    for i, path in enumerate(expected):
        assert_tum_is_truth(path, ground_truth(sc, robot=i))
    one = turtlebot_scenario("square", duration=1.0)
    assert ground_truth_paths(one, out, fmt) == [tmp_path / "rec_ground_truth.tum" if fmt == "ros1"
                                                 else out / "ground_truth.tum"]


def test_simulate_command_lists_every_robot(tmp_path):
    res = CliRunner().invoke(app, ["simulate", "tof_two_robots", "--out", str(tmp_path / "o"), "--duration", "2"],
                             catch_exceptions=False)
    assert res.exit_code == 0, res.output
    desc = json.loads((tmp_path / "o" / "scenario.json").read_text())
    sc = two_robots(duration=2.0)
    assert [r["name"] for r in desc["robots"]] == ["turtlebot", "pepper"]
    for i, (robot, model) in enumerate(zip(desc["robots"], sc.models, strict=True)):
        assert [robot["length"], robot["width"], robot["height"]] == pytest.approx(model.dims)
        assert robot["ground_truth"] == str(tmp_path / "o" / f"ground_truth_{model.name}.tum")
        assert_tum_is_truth(robot["ground_truth"], ground_truth(sc, robot=i))
    assert desc["robot"]["name"] == "turtlebot" and desc["ground_truth"] == desc["robots"][0]["ground_truth"]
    assert not (tmp_path / "o" / "ground_truth.tum").exists()
    assert "--model turtlebot=0.354,0.354 --model pepper=0.425,0.48,1.21" in desc["track_with"]
