"""`rptrack track` / `live` on recordings without sensor poses: a folder of frames in a camera's optical frame
whose name says nothing of it, frames without a floor, the --up option and a real Ouster MCAP."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from rptrack.cli import app
from rptrack.eval import evaluate
from rptrack.io.tum import read_tum, write_tum
from rptrack.sensors.placement import FloorWarning
from rptrack.sim import ground_truth, iter_scans, turtlebot_scenario

REALDATA = Path(__file__).parents[1].parent / "shared" / "realdata"
runner = CliRunner()


def run(*args):
    return runner.invoke(app, [str(a) for a in args], catch_exceptions=False)


def write_folder(folder: Path, scenario, no_floor: int = 0) -> Path:
    """The scenario's clouds as .npy files in the camera's optical frame, with a times.txt; the first
    ``no_floor`` files without their floor returns (a camera that saw only walls and furniture)."""
    folder.mkdir()
    cam = scenario.cameras[0]
    stamps = []
    for k, stamp, (scan,) in iter_scans(scenario, frame="sensor"):
        pts = scan.points
        if k < no_floor:
            world = pts.astype(np.float64) @ cam.rotation.T + cam.origin
            pts = pts[world[:, 2] > 0.05]
        np.save(folder / f"cloud_{k:03d}.npy", np.ascontiguousarray(pts, np.float32))
        stamps.append(stamp)
    (folder / "times.txt").write_text("".join(f"{s:.6f}\n" for s in stamps))
    return folder


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    root = tmp_path_factory.mktemp("floor")
    sc = turtlebot_scenario("square", duration=16.0, seed=3)
    write_tum(root / "gt.tum", ground_truth(sc))
    return write_folder(root / "frames", sc), write_folder(root / "walls_first", sc, no_floor=3), root / "gt.tum", sc


def test_optical_frames_in_a_plain_folder_are_tracked(recording, tmp_path):
    """The floor of a camera tilted 44.5 degrees down, 2.5 m up: found, reported, and the robot tracked
    (the old frame-id rule took a wall 4.90 m away for the floor here and gave 0 poses)."""
    folder, _, gt_path, sc = recording
    out = tmp_path / "est.tum"
    res = run("track", folder, "-m", "turtlebot", "-o", out)
    assert res.exit_code == 0, res.output + res.stderr
    assert "sensor frames: 2.50 m above the floor, tilted 44 deg down (floor found in its cloud: camera optical " \
           "frame (z forward, y down))" in res.output
    assert "poses are in frame floor" in res.output
    est, gt = read_tum(out), read_tum(gt_path)
    assert len(est) > 0.6 * sc.n_frames
    # The floor frame is the world turned about z and shifted on the floor: rigidly aligned, centimetres.
    acc = evaluate(est, gt, tolerance=1e-3, align=True)
    assert acc.rmse_xy < 0.05, acc.summary()
    np.testing.assert_allclose(np.median(est[:, 3]), 0.354 / 2, atol=0.03)  # z up: the robot's centre height
    # Stating the up axis gives the same floor.
    res = run("track", folder, "-m", "turtlebot", "-o", tmp_path / "up.tum", "--up", "-y", "--duration", "4")
    assert res.exit_code == 0 and "2.50 m above the floor, tilted 44 deg down" in res.output, res.output
    assert "as given (--up)" in res.output


def test_frames_without_a_floor_first_are_named_and_passed_over(recording, tmp_path):
    _, folder, _, sc = recording
    names = ", ".join(str(folder / f"cloud_{k:03d}.npy") for k in range(3))
    with pytest.warns(FloorWarning) as caught:
        res = run("track", folder, "-m", "turtlebot", "-o", tmp_path / "est.tum")
    assert res.exit_code == 0, res.output + res.stderr
    assert [str(w.message) for w in caught if w.category is FloorWarning] == [
        f"{names}: no floor plane; the floor is the one in {folder / 'cloud_003.npy'}"]
    assert f"2.50 m above the floor, tilted 44 deg down (floor found in its cloud, in {folder / 'cloud_003.npy'}" \
        in res.output
    # The tracker's ground plane comes from the first frame that shows the floor, not from a wall.
    est = read_tum(tmp_path / "est.tum")
    assert len(est) > 0.6 * sc.n_frames
    assert evaluate(est, read_tum(recording[2]), tolerance=1e-3, align=True).rmse_xy < 0.05


def test_no_floor_anywhere_is_one_line_naming_the_file(tmp_path):
    sc = turtlebot_scenario("square", duration=2.4, seed=1)  # 12 frames, none with its floor
    folder = write_folder(tmp_path / "walls", sc, no_floor=12)
    res = run("track", folder, "-m", "turtlebot", "-o", tmp_path / "e.tum")
    assert res.exit_code == 2
    err = res.stderr.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in res.output + res.stderr
    assert err.startswith(f"rptrack: error: {folder / 'cloud_000.npy'} and the next 9 frames: no floor plane found")
    assert err.endswith("give the sensor's up axis (--up x|y|z|-x|-y|-z) or --extrinsics with its pose")


def test_bad_up_options(recording, tmp_path):
    folder = recording[0]
    for args, needle in [(("--up", "w"), "--up: up axis must be one of x, y, z, -x, -y, -z, got 'w'"),
                         (("--up", "-y", "--extrinsics", tmp_path / "e.yaml"), "--extrinsics gives the poses")]:
        res = run("track", folder, "-m", "turtlebot", "-o", tmp_path / "e.tum", *args)
        assert res.exit_code == 2 and needle in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr
    res = run("live", "ros2:/points", "-m", "turtlebot", "--up", "z")
    assert res.exit_code == 2 and "--up is for finding the floor in a recording" in res.stderr


def test_live_reports_the_sensor(recording, tmp_path):
    folder = recording[0]
    res = run("live", folder, "-m", "turtlebot", "--rate", "40", "--up", "-y")
    assert res.exit_code == 0, res.output + res.stderr
    assert "sensor frames: 2.50 m above the floor, tilted 44 deg down" in res.output


def test_real_ouster_tf_root_is_the_sensor(tmp_path):
    """The Ouster MCAP's /tf_static holds only os1_sensor -> os1_lidar: the floor is found, not os1_sensor
    taken for the world. (Two messages: no pose, but the sensor's height is there.)"""
    path = REALDATA / "pointcloudset_test_mcap" / "test.mcap"
    if not path.is_file():
        pytest.skip(f"{path} is not here")
    res = run("track", path, "-m", "turtlebot", "-o", tmp_path / "e.tum")
    assert res.exit_code == 0, res.output + res.stderr
    line = next(ln for ln in res.output.splitlines() if ln.startswith("sensor os1_lidar: "))
    height = float(line.split(": ")[1].split(" m ")[0])
    assert 0.72 <= height <= 0.82, line
    assert "level" in line and "/tf_static's root os1_sensor is the sensor's own frame" in line
    assert "poses are in frame floor" in res.output
