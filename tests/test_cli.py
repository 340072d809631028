"""The command line, end to end: simulated bags in, TUM files and one-line errors out."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from rptrack.cli import app
from rptrack.io.tum import read_tum, write_tum
from rptrack.sensors.extrinsics import Extrinsics
from rptrack.sensors.transforms import rotation_angle_deg
from rptrack.sim import turtlebot_scenario
from rptrack.sim.bag import perturbation, write_bag

runner = CliRunner()


def run(*args):
    return runner.invoke(app, [str(a) for a in args], catch_exceptions=False)


def one_line_error(result, *needles):
    assert result.exit_code != 0
    err = result.stderr.strip()
    assert err.startswith("rptrack: error:"), err
    assert len(err.splitlines()) == 1, err
    assert "Traceback" not in result.output + result.stderr
    for n in needles:
        assert n in err, err


@pytest.fixture(scope="module")
def dual_bag(tmp_path_factory):
    """Two ToF cameras; the second one's pose in /tf_static is off by 5 cm and 3 degrees."""
    root = tmp_path_factory.mktemp("dual")
    sc = turtlebot_scenario("square", duration=14.0, n_cameras=2, seed=11)
    info = write_bag(sc, root / "dual", "mcap", tf_errors={1: perturbation(0.05, 3.0, seed=4)})
    return root / "dual", info


def test_two_sensor_recording_is_registered_and_tracked(dual_bag, tmp_path):
    bag, info = dual_bag
    out, ext = tmp_path / "est.tum", tmp_path / "ext.yaml"
    res = run("track", bag, "--all-topics", "--model", "turtlebot", "--out", out, "--save-extrinsics", ext)
    assert res.exit_code == 0, res.output + res.stderr
    assert "poses are in frame world" in res.output
    assert "registration: /sensor1/points: corrected by" in res.output
    saved = Extrinsics.load(ext)
    true = info["true_poses"][1]
    residual = np.linalg.inv(true) @ saved.poses[info["frame_ids"][1]]
    assert np.linalg.norm(residual[:3, 3]) < 0.01
    assert rotation_angle_deg(residual) < 0.5
    est, gt = read_tum(out), read_tum(info["ground_truth"])
    assert len(est) > 30
    res = run("eval", out, info["ground_truth"], "--tolerance", "0.001", "--plot", tmp_path / "p.png")
    assert res.exit_code == 0 and "RMSE" in res.output and (tmp_path / "p.png").stat().st_size > 1000
    from rptrack.eval import evaluate

    assert evaluate(est, gt, tolerance=1e-3).rmse_xy < 0.04
    # The written extrinsics file can be fed back, and the run reports the file's frame.
    res = run("track", bag, "--all-topics", "--model", "0.36,0.354,0.354", "--out", tmp_path / "b.tum",
              "--extrinsics", ext)
    assert res.exit_code == 0 and "poses are in frame world (extrinsics file)" in res.output


def test_one_topic_without_tf_uses_the_floor_frame(dual_bag, tmp_path):
    bag, _ = dual_bag
    res = run("track", bag, "--topic", "/sensor0/points", "-m", "turtlebot", "-o", tmp_path / "e.tum",
              "--duration", "6")
    assert res.exit_code == 0, res.output + res.stderr
    assert "frames" in res.output and "turtlebot:" in res.output


def test_bad_inputs_get_one_line_errors(dual_bag, tmp_path):
    bag, _ = dual_bag
    out = tmp_path / "x.tum"
    one_line_error(run("track", tmp_path / "nope.bag", "-m", "turtlebot", "-o", out), "nope.bag")
    junk = tmp_path / "junk.bag"
    junk.write_text("not a bag\n")
    one_line_error(run("track", junk, "-m", "turtlebot", "-o", out), "junk.bag")
    one_line_error(run("track", bag, "-m", "turtlebot", "-o", out), "/sensor0/points", "/sensor1/points")
    one_line_error(run("track", bag, "-t", "/nope", "-m", "turtlebot", "-o", out), "/nope")
    one_line_error(run("track", bag, "-t", "/sensor0/points", "-m", "unicorn", "-o", out), "unicorn")
    one_line_error(run("track", bag, "-t", "/sensor0/points", "-m", "1,2", "-o", out), "L,W,H")
    bad_cfg = tmp_path / "c.toml"
    bad_cfg.write_text("[background]\ncorr_dist = -1\n")
    one_line_error(run("track", bag, "-t", "/sensor0/points", "-m", "turtlebot", "-o", out, "--config", bad_cfg),
                   "corr_dist")
    one_line_error(run("track", bag, "-t", "/sensor0/points", "-m", "turtlebot", "-o", out, "--extrinsics",
                       tmp_path / "none.yaml"), "none.yaml")
    ext = tmp_path / "e.yaml"
    ext.write_text(yaml.safe_dump({"sensors": {"other_frame": {"translation": [0, 0, 0], "rpy_deg": [0, 0, 0]}}}))
    one_line_error(run("track", bag, "-t", "/sensor0/points", "-m", "turtlebot", "-o", out, "--extrinsics", ext),
                   "sensor0_optical_frame")
    empty = tmp_path / "empty"
    empty.mkdir()
    one_line_error(run("track", empty, "-m", "turtlebot", "-o", out), "empty")


def test_models_and_eval_alignment(tmp_path):
    res = run("models")
    assert res.exit_code == 0
    for name in ("turtlebot", "pepper", "tello", "holybro_x500", "jackal", "spot", "crazyflie"):
        assert name in res.output
    t = np.linspace(0, 10, 50)
    gt = np.column_stack([t, np.cos(t), np.sin(t), 0.1 * t, np.zeros_like(t)])
    c, s = np.cos(0.3), np.sin(0.3)
    moved = gt.copy()
    moved[:, 1], moved[:, 2] = c * gt[:, 1] - s * gt[:, 2] + 1.0, s * gt[:, 1] + c * gt[:, 2] - 2.0
    write_tum(tmp_path / "gt.tum", gt)
    write_tum(tmp_path / "est.tum", moved)
    plain = run("eval", tmp_path / "est.tum", tmp_path / "gt.tum")
    aligned = run("eval", tmp_path / "est.tum", tmp_path / "gt.tum", "--align")
    assert plain.exit_code == 0 and aligned.exit_code == 0
    assert "RMSE 0.00 cm" in aligned.output and "RMSE 0.00 cm" not in plain.output
    one_line_error(run("eval", tmp_path / "missing.tum", tmp_path / "gt.tum"), "missing.tum")


def test_demo_runs_and_reports_accuracy(tmp_path):
    res = run("demo", "--out", tmp_path / "demo", "--duration", "10")
    assert res.exit_code == 0, res.output
    assert "accuracy:" in res.output
    assert (tmp_path / "demo" / "trajectory.png").stat().st_size > 1000
    assert len(read_tum(tmp_path / "demo" / "estimate.tum")) > 10


def test_poses_written_before_a_broken_frame_stay_on_disk(tmp_path):
    """A folder of .npy frames whose last file is corrupt: the run stops with a one-line error naming the
    file, and the TUM file keeps every pose computed before it."""
    from rptrack.sim import iter_frames

    frames = tmp_path / "frames"
    frames.mkdir()
    stamps = []
    for k, (points, stamp) in enumerate(iter_frames(turtlebot_scenario("square", duration=10.0, seed=2))):
        np.save(frames / f"frame_{k:04d}.npy", points)
        stamps.append(stamp)
    (frames / f"frame_{len(stamps):04d}.npy").write_bytes(b"\x93NUMPY broken")
    (frames / "times.txt").write_text("\n".join(repr(s) for s in [*stamps, stamps[-1] + 0.2]) + "\n")
    out = tmp_path / "est.tum"
    res = run("track", frames, "-m", "turtlebot", "-o", out)
    one_line_error(res, f"frame_{len(stamps):04d}.npy")
    assert len(read_tum(out)) > 10
