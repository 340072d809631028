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
