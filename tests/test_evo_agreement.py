"""`rptrack eval` agrees with evo's APE (evo_ape, raw and -a) to the last digit on the same TUM files.

Labs report evo's numbers; an rptrack figure that differed in the second decimal would be a second truth.
evo is not a dependency of rptrack: CI installs it for this comparison, elsewhere the tests are skipped.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from typer.testing import CliRunner

from rptrack.cli import app
from rptrack.eval import evaluate
from rptrack.io.tum import read_tum, write_tum

evo_sync = pytest.importorskip("evo.core.sync", reason="evo is not installed (pip install evo)")
from evo.core import metrics  # noqa: E402
from evo.tools import file_interface  # noqa: E402

runner = CliRunner()


def evo_ape(est_path, gt_path, max_diff: float, align: bool) -> dict:
    """evo_ape tum GT EST --t_max_diff MAX_DIFF [-a], through evo's own modules."""
    ref = file_interface.read_tum_trajectory_file(str(gt_path))
    est = file_interface.read_tum_trajectory_file(str(est_path))
    ref, est = evo_sync.associate_trajectories(ref, est, max_diff=max_diff)
    if align:
        est.align(ref, correct_scale=False)
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    ape.process_data((ref, est))
    return ape.get_all_statistics() | {"n": len(est.timestamps)}


def trajectories(rate_gt: float, rate_est: float, seed: int, frame=None):
    """A robot on a 1.5 m circle seen at ``rate_est`` (stamps jittered by 3 ms, 2 cm noise, 1 cm bias)
    against ground truth at ``rate_gt``; ``frame`` = (yaw, translation) puts the estimate in another frame."""
    rng = np.random.default_rng(seed)

    def at(t):
        return np.stack([1.5 * np.cos(0.4 * t), 1.5 * np.sin(0.4 * t), 0.2 + 0.05 * np.sin(t)], axis=1)

    t_gt = np.arange(0.0, 30.0, 1.0 / rate_gt) + 100.0
    t_est = np.arange(0.4, 29.4, 1.0 / rate_est) + 100.0
    t_est = t_est + rng.uniform(-0.003, 0.003, len(t_est))
    p_est = at(t_est - 100.0) + rng.normal(0, 0.02, (len(t_est), 3)) + [0.01, 0.0, -0.005]
    yaw = 0.4 * (t_est - 100.0) + np.pi / 2
    if frame is not None:
        a, shift = frame
        r = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
        p_est = p_est @ r.T + shift
        yaw = yaw + a
    gt = np.column_stack([t_gt, at(t_gt - 100.0), 0.4 * (t_gt - 100.0) + np.pi / 2])
    est = np.column_stack([t_est, p_est, yaw])
    return est, gt


@pytest.mark.parametrize(("rate_gt", "rate_est", "frame"), [
    (100.0, 5.0, None),  # motion capture against a ToF camera
    (5.0, 5.0, None),  # simulated ground truth at the frames' stamps
    (5.0, 10.0, None),  # the estimate denser than the truth
    (100.0, 5.0, (np.radians(30.0), np.array([1.0, -2.0, 0.3]))),  # another frame: only -a makes sense
])
def test_rmse_mean_max_agree_with_evo_ape(tmp_path, rate_gt, rate_est, frame):
    est, gt = trajectories(rate_gt, rate_est, seed=int(rate_gt + rate_est), frame=frame)
    est_path, gt_path = tmp_path / "est.tum", tmp_path / "gt.tum"
    write_tum(est_path, est)
    write_tum(gt_path, gt)
    tol = 0.01  # evo_ape's default --t_max_diff
    for align in (False, True):
        ours = evaluate(read_tum(est_path), read_tum(gt_path), tolerance=tol, align=align)
        theirs = evo_ape(est_path, gt_path, tol, align)
        assert ours.n_matched == theirs["n"]
        for key, value in (("rmse", ours.rmse), ("mean", ours.mean), ("max", ours.max)):
            assert value == pytest.approx(theirs[key], rel=1e-9, abs=1e-12), (key, align)
        # What the command prints, to its last digit, is what evo prints rounded the same way.
        res = runner.invoke(app, ["eval", str(est_path), str(gt_path), "--tolerance", str(tol),
                                  *(["--align"] if align else [])])
        assert res.exit_code == 0, res.output
        printed = re.search(r"RMSE (\d+\.\d\d) cm \(.*\), mean (\d+\.\d\d) cm, max (\d+\.\d\d) cm", res.stdout)
        assert printed.groups() == tuple(f"{100 * theirs[k]:.2f}" for k in ("rmse", "mean", "max"))
    if frame is not None:
        raw, aligned = (evo_ape(est_path, gt_path, tol, a)["rmse"] for a in (False, True))
        assert raw > 1.0 and aligned < 0.05
