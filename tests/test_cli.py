"""The command line, end to end: simulated bags in, TUM files and one-line errors out."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from rptrack.cli import app
from rptrack.io.tum import TumWriter, read_tum, write_tum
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
    one_line_error(run("track", bag, "-t", "/sensor0/points", "-m", "1,2,3,4", "-o", out), "L,W,H")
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
    file, and the TUM file keeps every pose computed before it, marked as the forward filter's."""
    from rptrack.sim import iter_frames

    frames = tmp_path / "frames"
    frames.mkdir()
    stamps = []
    sc = turtlebot_scenario("square", duration=10.0, seed=2)
    at = np.asarray(sc.cameras[0].position, np.float32)  # the files hold clouds in a frame at the camera
    for k, (points, stamp) in enumerate(iter_frames(sc)):
        np.save(frames / f"frame_{k:04d}.npy", points - at)
        stamps.append(stamp)
    (frames / f"frame_{len(stamps):04d}.npy").write_bytes(b"\x93NUMPY broken")
    (frames / "times.txt").write_text("\n".join(repr(s) for s in [*stamps, stamps[-1] + 0.2]) + "\n")
    out = tmp_path / "est.tum"
    res = run("track", frames, "-m", "turtlebot", "-o", out)
    one_line_error(res, f"frame_{len(stamps):04d}.npy")
    assert len(read_tum(out)) > 10
    # The summary and the file say the poses are the forward filter's, unsmoothed (the run stopped).
    assert "keeps the" in res.output and "unsmoothed" in res.output
    assert "stopped by an error" in out.read_text()


def test_rough_edges_get_one_line_errors(dual_bag, tmp_path):
    bag, _ = dual_bag
    one_line_error(run("demo", "--out", tmp_path / "d", "--duration", "-5"), "--duration", "-5")
    one_line_error(run("demo", "--out", tmp_path / "d", "--duration", "0"), "--duration")
    assert not (tmp_path / "d").exists()
    one_line_error(run("track", bag, "-t", "/sensor0/points", "-m", "turtlebot", "-o", tmp_path / "x.tum",
                       "--tolerance", "-1"), "--tolerance")
    t = np.linspace(0, 4, 21)
    write_tum(tmp_path / "gt.tum", np.column_stack([t, t, t, t, t]))
    (tmp_path / "empty.tum").write_text("# rptrack: robot r\n")
    one_line_error(run("eval", tmp_path / "empty.tum", tmp_path / "gt.tum"), "empty.tum", "no poses")
    one_line_error(run("eval", tmp_path / "gt.tum", tmp_path / "gt.tum", "--tolerance", "-1"), "--tolerance")
    one_line_error(run("eval", tmp_path / "gt.tum", tmp_path / "gt.tum", "--symmetry", "0"), "--symmetry")
    one_line_error(run("eval", tmp_path / "gt.tum", tmp_path / "gt.tum", "--plot", tmp_path / "p.txt"), "p.txt")
    assert not (tmp_path / "p.txt").exists()


def test_eval_against_fast_motion_capture_and_unobserved_headings(tmp_path):
    """100 Hz ground truth with quaternions against a 5 Hz rptrack estimate that has every frame: tracked
    100 %, not 5 %; the heading error skips the poses rptrack marked as having no heading."""
    from rptrack.types import Pose

    t = np.round(np.arange(0, 1001) * 0.01, 2)
    write_tum(tmp_path / "mocap.tum", np.column_stack([t, np.cos(t), np.sin(t), np.zeros_like(t), t + np.pi / 2]))
    with TumWriter(tmp_path / "est.tum", title="rptrack: robot bot, recording r") as w:
        for k, s in enumerate(np.round(np.arange(0, 51) * 0.2, 1)):
            yaw = np.nan if k < 3 else s + np.pi / 2 + np.radians(2.0)  # no heading before it moved
            w.write(Pose(stamp=float(s), robot="bot", position=np.array([np.cos(s), np.sin(s), 0.0]), yaw=yaw,
                         dims=np.ones(3)))
    res = run("eval", tmp_path / "est.tum", tmp_path / "mocap.tum", "--plot", tmp_path / "p.png")
    assert res.exit_code == 0, res.output + res.stderr
    assert "51 of 51 poses matched" in res.output and "tracked 100.0% of the 10.0 s it covers" in res.output
    assert "heading RMSE 2.0 deg, max 2.0 deg over 48 poses" in res.output
    assert (tmp_path / "p.png").stat().st_size > 1000


def _still_frames(root, n):
    """``n`` copies of one simulated ToF frame (nothing moves), with their stamps at 5 Hz, and the
    extrinsics file that places them (a frame at the camera, axes along the room's; the frame_id is the
    folder's name)."""
    from rptrack.sim import iter_frames

    sc = turtlebot_scenario("square", duration=1.0, seed=1)
    points, _ = next(iter(iter_frames(sc)))
    at = np.asarray(sc.cameras[0].position, np.float64)
    root.mkdir()
    for k in range(n):
        np.save(root / f"frame_{k:03d}.npy", (points - at).astype(np.float32))
    (root / "times.txt").write_text("".join(f"{0.2 * k!r}\n" for k in range(n)))
    ext = root.with_name(root.name + ".yaml")
    ext.write_text(yaml.safe_dump({"frame": "room", "sensors": {root.name: {"translation": at.tolist(),
                                                                             "rpy_deg": [0, 0, 0]}}}))
    return [root, "--extrinsics", ext]


def test_zero_poses_are_explained(dual_bag, tmp_path):
    """Why a run has no pose, in one line: too short, nothing moved, or the closest cluster against the model."""
    one = run("track", *_still_frames(tmp_path / "one", 1), "-m", "turtlebot", "-o", tmp_path / "a.tum")
    assert one.exit_code == 0, one.output + one.stderr
    assert "1 message -> 1 frame in" in one.output
    assert "turtlebot: 0 poses" in one.output and "why: too short: the recording covers 0.00 s (1 frame)" in one.output
    # The paper profile finds a robot only once it moves; the default one finds a standing robot by its shape.
    still_frames = _still_frames(tmp_path / "still", 12)
    still = run("track", *still_frames, "-m", "turtlebot", "-o", tmp_path / "a.tum", "--profile", "paper")
    assert "12 messages -> 12 frames" in still.output and "why: nothing moved" in still.output
    found = run("track", *still_frames, "-m", "turtlebot", "-o", tmp_path / "found" / "a.tum")
    assert found.exit_code == 0 and "turtlebot: 12 poses" in found.output, found.output
    bag, _ = dual_bag
    res = run("track", bag, "-t", "/sensor0/points", "-m", "long=1.0,0.2,0.1", "-o", tmp_path / "b.tum",
              "--duration", "6")
    assert res.exit_code == 0, res.output + res.stderr
    why = [line for line in res.output.splitlines() if "why:" in line]
    assert len(why) == 1 and "no cluster had the model's shape: the closest was" in why[0], res.output
    assert "vs model 1.00 x 0.20 x 0.10 m" in why[0]
    dims = [float(v) for v in why[0].split("the closest was ")[1].split(" m")[0].split(" x ")]
    assert sorted(dims)[-1] == pytest.approx(0.36, abs=0.06)  # the Turtlebot is the closest, 0.36 m across
    assert not list(tmp_path.glob("*.tum*"))  # no run had a pose: nothing written


def test_help_has_no_typer_type_placeholders():
    for command in ("track", "live", "eval", "demo", "simulate"):
        res = run(command, "--help")
        assert res.exit_code == 0
        assert "<bool>" not in res.output and "list[str]" not in res.output, command
    assert "-m, --model MODEL" in run("track", "--help").output


REALDATA = Path(__file__).parents[1].parent / "shared" / "realdata"


def test_simulated_flight_says_which_path_it_flies(tmp_path, monkeypatch):
    """Without motion-capture data the flight scenario flies a random path, and says so (stdout, a warning,
    scenario.json); with it, it names the flight it replays."""
    monkeypatch.delenv("RPTRACK_REALDATA", raising=False)
    empty = tmp_path / "nothing"
    empty.mkdir()
    res = run("simulate", "avia_tello_flight", "--out", tmp_path / "a", "--duration", "1", "--realdata", empty)
    assert res.exit_code == 0, res.output + res.stderr
    assert "flying a seeded random path instead" in res.output and "--realdata" in res.stderr
    assert "random path" in json.loads((tmp_path / "a" / "scenario.json").read_text())["description"]
    one_line_error(run("simulate", "tof_turtlebot_square", "--out", tmp_path / "b", "--realdata", empty),
                   "--realdata")
    if not (REALDATA / "tiers_mocap_gt").is_dir():
        pytest.skip("../shared/realdata/tiers_mocap_gt is absent")
    res = run("simulate", "avia_tello_flight", "--out", tmp_path / "c", "--duration", "1", "--realdata", REALDATA)
    assert res.exit_code == 0, res.output + res.stderr
    assert "[tello_track_1.csv, scaled" in res.output and not res.stderr


def test_a_missing_realdata_folder_in_the_environment_is_not_passed_over(tmp_path, monkeypatch):
    """$RPTRACK_REALDATA set to a folder that does not exist: the flight scenario says it is missing there,
    instead of quietly replaying the tracks found somewhere else."""
    from rptrack.sim.flights import default_realdata_root

    missing = tmp_path / "no-such-folder"
    monkeypatch.setenv("RPTRACK_REALDATA", str(missing))
    assert default_realdata_root() == missing
    res = run("simulate", "avia_tello_flight", "--out", tmp_path / "a", "--duration", "1")
    assert res.exit_code == 0, res.output + res.stderr
    assert str(missing) in res.output and "flying a seeded random path instead" in res.output
