"""What a recording run leaves on disk with the motion filter: the smoothed TUM file, velocities, headings."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest
from typer.testing import CliRunner

from rptrack.cli import app
from rptrack.eval import associate
from rptrack.io.tum import read_tum
from rptrack.io.velocity import read_velocities
from rptrack.sim import turtlebot_scenario
from rptrack.sim.bag import write_bag

runner = CliRunner()


def run(*args):
    return runner.invoke(app, [str(a) for a in args], catch_exceptions=False)


@pytest.fixture(scope="module")
def square_bag(tmp_path_factory):
    root = tmp_path_factory.mktemp("square")
    sc = turtlebot_scenario("square", duration=24.0, seed=3)
    info = write_bag(sc, root / "square", "mcap")
    return root / "square", info, sc


def truth_velocity(sc, stamps, h=0.01):
    """The true velocity by central differences of the ground-truth path."""
    from rptrack.sim import ground_truth

    return (ground_truth(sc, stamps + h)[:, 1:4] - ground_truth(sc, stamps - h)[:, 1:4]) / (2 * h)


def test_default_run_writes_a_smoothed_trajectory_and_its_velocities(square_bag, tmp_path):
    bag, info, sc = square_bag
    out = tmp_path / "est.tum"
    res = run("track", bag, "-m", "turtlebot", "-o", out)
    assert res.exit_code == 0, res.output + res.stderr
    assert "smoothed forward and backward" in res.output
    assert "RTS-smoothed" in out.read_text()
    est, gt = read_tum(out), read_tum(info["ground_truth"])
    vel = read_velocities(tmp_path / "est.velocity.csv")
    assert len(vel) == len(est) > 50
    np.testing.assert_allclose(vel[:, :4], est[:, :4], atol=2e-6)  # same stamps and positions
    np.testing.assert_allclose(vel[:, 7], np.linalg.norm(vel[:, 4:7], axis=1), atol=2e-6)
    ei, gi = associate(est[:, 0], gt[:, 0], 1e-3)
    err = np.linalg.norm(est[ei, 1:4] - gt[gi, 1:4], axis=1)
    assert np.sqrt(np.mean(err**2)) < 0.03
    # Velocities against the truth: the robot drives at 0.25 m/s; their error is a fraction of that.
    dv = np.linalg.norm(vel[:, 4:6] - truth_velocity(sc, vel[:, 0])[:, :2], axis=1)
    assert np.median(dv) < 0.05 and np.sqrt(np.mean(dv**2)) < 0.1
    # The TUM quaternion is the robot's heading (modulo 90 degrees for the round Turtlebot's square model).
    yaw, true_yaw = 2 * np.arctan2(est[ei, 6], est[ei, 7]), 2 * np.arctan2(gt[gi, 6], gt[gi, 7])
    e = np.angle(np.exp(4j * (yaw - true_yaw))) / 4
    assert np.degrees(np.sqrt(np.mean(e**2))) < 12.0


def test_json_velocities_and_the_paper_profile(square_bag, tmp_path):
    bag, _, _ = square_bag
    res = run("track", bag, "-m", "turtlebot", "-o", tmp_path / "a.tum", "--velocity", "json", "--duration", "12")
    assert res.exit_code == 0, res.output + res.stderr
    doc = json.loads((tmp_path / "a.velocity.json").read_text())
    assert doc["robot"] == "turtlebot" and doc["columns"][:4] == ["stamp", "x", "y", "z"]
    assert len(doc["rows"]) == len(read_tum(tmp_path / "a.tum")) > 10
    # The reference publishes raw boxes: no smoothing, no velocity file.
    res = run("track", bag, "-m", "turtlebot", "-o", tmp_path / "p.tum", "--profile", "paper", "--duration", "12")
    assert res.exit_code == 0, res.output + res.stderr
    assert "RTS" not in (tmp_path / "p.tum").read_text()
    assert not (tmp_path / "p.velocity.csv").exists()
    res = run("track", bag, "-m", "turtlebot", "-o", tmp_path / "n.tum", "--velocity", "xml")
    assert res.exit_code != 0 and "--velocity must be csv, json or none" in res.stderr


def test_two_robots_from_simulate_to_two_trajectories(tmp_path):
    """`rptrack simulate tof_two_robots`, then the command it suggests: one file per robot, each following
    its own robot's ground truth (no swap where they pass each other), and its velocities."""
    res = run("simulate", "tof_two_robots", "--out", tmp_path, "--duration", "20")
    assert res.exit_code == 0, res.output + res.stderr
    doc = json.loads((tmp_path / "scenario.json").read_text())
    assert [r["name"] for r in doc["robots"]] == ["turtlebot", "pepper"]
    args = doc["track_with"].split()[1:]
    res = runner.invoke(app, args, catch_exceptions=False)
    assert res.exit_code == 0, res.output + res.stderr
    truths = {r["name"]: read_tum(r["ground_truth"]) for r in doc["robots"]}
    for name, gt in truths.items():
        est = read_tum(tmp_path / f"estimate_{name}.tum")
        assert (tmp_path / f"estimate_{name}.velocity.csv").exists()
        ei, gi = associate(est[:, 0], gt[:, 0], 1e-3)
        assert len(ei) > 0.8 * (len(gt) - 10), name  # tracked after the first second or two
        own = np.linalg.norm(est[ei, 1:4] - gt[gi, 1:4], axis=1)
        other_name = next(n for n in truths if n != name)
        oi, gj = associate(est[:, 0], truths[other_name][:, 0], 1e-3)
        other = np.linalg.norm(est[oi, 1:4] - truths[other_name][gj, 1:4], axis=1)
        assert np.sqrt(np.mean(own**2)) < 0.05, name
        assert np.all(own[: len(other)] < other[: len(own)]), name  # every pose is nearer its own robot


def test_live_writes_velocities_and_checks_names_before_opening_outputs(square_bag, tmp_path):
    bag, _, _ = square_bag
    res = run("live", bag, "-m", "turtlebot", "-m", "turtlebot", "--out", tmp_path / "dup.tum")
    assert res.exit_code != 0 and "its own name" in res.stderr
    assert not list(tmp_path.iterdir())  # nothing created or truncated
    res = run("live", bag, "-m", "turtlebot", "--rate", "20", "--out", tmp_path / "live.tum")
    assert res.exit_code == 0, res.output + res.stderr
    vel = read_velocities(tmp_path / "live.velocity.csv")
    est = read_tum(tmp_path / "live.tum")
    assert len(vel) == len(est) > 20
    # The summary names each robot's files and pose count.
    assert (f"turtlebot: {len(est)} poses -> {tmp_path / 'live.tum'} (velocities: {tmp_path / 'live.velocity.csv'})"
            in res.output)
    np.testing.assert_allclose(vel[:, :4], est[:, :4], atol=2e-6)


@pytest.mark.filterwarnings("ignore:.*no returns")
def test_a_failed_run_leaves_earlier_results_byte_for_byte(square_bag, tmp_path):
    """A good run, then runs that produce nothing (clouds all NaN, a model nothing looks like): the good
    trajectory and its velocities stay exactly as they were, and no temporary file is left beside them."""
    bag, _, _ = square_bag
    out = tmp_path / "est.tum"
    res = run("track", bag, "-m", "turtlebot", "-o", out, "--duration", "8")
    assert res.exit_code == 0, res.output + res.stderr
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert set(before) == {"est.tum", "est.velocity.csv"}
    nan_frames = tmp_path / "nan_frames"
    nan_frames.mkdir()
    for k in range(4):
        np.save(nan_frames / f"frame_{k:03d}.npy", np.full((50, 3), np.nan, np.float32))
    res = run("track", nan_frames, "-m", "turtlebot", "-o", out)
    assert res.exit_code != 0 and "no point cloud frames" in res.stderr
    res = run("track", bag, "-m", "long=1.0,0.2,0.1", "-o", out, "--duration", "8")
    assert res.exit_code == 0, res.output + res.stderr
    assert "long: 0 poses" in res.output and "nothing written" in res.output
    after = {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file()}
    assert after == before


def test_forward_poses_are_staged_beside_the_target_and_ctrl_c_keeps_them(square_bag, tmp_path, monkeypatch):
    """While the run goes, poses stream into OUT.partial and the old OUT is untouched. Ctrl-C then leaves the
    earlier OUT as it was and keeps the forward poses in OUT.partial, saying so; without an earlier OUT it
    puts them in place. Either way they are marked as the unsmoothed forward filter's, and it exits 130."""
    from rptrack.tracker import Tracker

    bag, _, _ = square_bag
    out = tmp_path / "est.tum"
    earlier = "# an earlier result\n0.0 0 0 0 0 0 0 1\n"
    out.write_text(earlier)
    partial = tmp_path / "est.tum.partial"
    seen = {}
    finish = Tracker.finish  # a run finishes each frame after preparing it (pipeline.lookahead)

    def interrupted_after_some_poses(self, prepared, threads=None):
        poses = finish(self, prepared, threads)
        if self._frame == 40:
            seen["old"] = out.read_text() if out.exists() else None
            seen["partial"] = len(read_tum(partial))
            raise KeyboardInterrupt
        return poses

    monkeypatch.setattr(Tracker, "finish", interrupted_after_some_poses)
    res = run("track", bag, "-m", "turtlebot", "-o", out)
    assert res.exit_code == 130
    assert seen["old"] == earlier and seen["partial"] > 10
    assert out.read_text() == earlier  # never destroyed by a run that did not finish
    assert "left as it was" in res.stderr and str(partial) in res.stderr and "unsmoothed" in res.stderr
    text = partial.read_text()
    assert "interrupted (Ctrl-C): unsmoothed forward-filter poses" in text and "RTS" not in text
    assert len(read_tum(partial)) == seen["partial"]  # every pose of frames 1-39; frame 40's were never returned
    assert not (tmp_path / "est.velocity.csv").exists()
    # No earlier result: the forward poses go in place.
    out.unlink()
    partial.unlink()
    res = run("track", bag, "-m", "turtlebot", "-o", out)
    assert res.exit_code == 130
    assert "unsmoothed forward-filter poses" in res.stderr and f"{out} keeps" in res.stderr, res.stderr
    text = out.read_text()
    assert "interrupted (Ctrl-C): unsmoothed forward-filter poses" in text and "RTS" not in text
    assert len(read_tum(out)) == seen["partial"]
    assert not partial.exists()
    vel = read_velocities(tmp_path / "est.velocity.csv")
    assert len(vel) == seen["partial"]


def test_a_live_run_without_poses_leaves_the_earlier_file(square_bag, tmp_path):
    bag, _, _ = square_bag
    out = tmp_path / "live.tum"
    out.write_text("# earlier\n")
    res = run("live", bag, "-m", "long=1.0,0.2,0.1", "--rate", "50", "--out", out)
    assert res.exit_code == 0, res.output + res.stderr
    assert f"long: 0 poses -> nothing written ({out} is left as it was)" in res.output
    assert "why: " in res.output
    assert out.read_text() == "# earlier\n" and sorted(p.name for p in tmp_path.iterdir()) == ["live.tum"]


def test_a_live_run_that_cannot_start_leaves_no_partial_file(square_bag, tmp_path, monkeypatch):
    """The TUM sink is open when the Foxglove sink fails (foxglove-sdk absent): its OUT.partial is removed."""
    monkeypatch.setitem(sys.modules, "foxglove", None)  # import foxglove -> ImportError, installed or not
    bag, _, _ = square_bag
    res = run("live", bag, "-m", "turtlebot", "--out", tmp_path / "l.tum", "--foxglove", "8765")
    assert res.exit_code != 0 and "foxglove-sdk" in res.stderr
    assert not list(tmp_path.iterdir())
