"""Trajectory files and accuracy figures against hand-computed values."""

from __future__ import annotations

import numpy as np
import pytest

from rptrack.eval import associate, evaluate, heading_errors, tracked_share, umeyama_alignment
from rptrack.io.tum import TumWriter, read_tum, write_tum, yaw_to_quaternion
from rptrack.models import parse_model
from rptrack.plot import with_gaps
from rptrack.types import Pose


def test_tum_keeps_full_precision_stamps_and_yaw(tmp_path):
    stamps = np.array([1673400472.138016708, 1673400472.238016708])
    with TumWriter(tmp_path / "a.tum") as w:
        w.comment("frame world")
        for s in stamps:
            w.write(Pose(stamp=float(s), robot="r", position=np.array([1.0, 2.0, 3.0]), yaw=np.pi / 2,
                         dims=np.ones(3)))
    rows = read_tum(tmp_path / "a.tum")
    assert rows[:, 0].tolist() == stamps.tolist()  # exact: repr round-trips a double
    np.testing.assert_allclose(rows[0, 4:], [0, 0, np.sqrt(0.5), np.sqrt(0.5)], atol=1e-9)
    assert yaw_to_quaternion(0.0) == (0.0, 0.0, 0.0, 1.0)
    write_tum(tmp_path / "b.tum", np.array([[np.float64(5.0), 1, 2, 3, 0.0]]))
    assert read_tum(tmp_path / "b.tum")[0, 0] == 5.0
    (tmp_path / "bad.tum").write_text("1 2 3\n")
    with pytest.raises(ValueError, match="bad.tum:1"):
        read_tum(tmp_path / "bad.tum")


def test_association_takes_the_nearest_stamp_once():
    est = np.array([0.0, 0.09, 0.105, 0.5])
    gt = np.array([0.0, 0.1, 0.2])
    ei, gi = associate(est, gt, tolerance=0.02)
    # 0.09 and 0.105 both pick 0.1; only the nearer (0.105) keeps it; 0.5 matches nothing.
    assert ei.tolist() == [0, 2] and gi.tolist() == [0, 1]


def test_errors_by_hand():
    gt = np.array([[0, 0, 0, 0], [1, 1, 0, 0], [2, 2, 0, 0], [3, 3, 0, 0]], float)
    est = np.array([[0, 0.03, 0.04, 0], [1, 1, 0, 0.1], [2, 2, 0, 0]], float)  # errors 0.05, 0.1, 0
    acc = evaluate(est, gt, tolerance=1e-6)
    assert acc.n_matched == 3 and acc.tracked_fraction == pytest.approx(0.75)
    assert acc.rmse == pytest.approx(np.sqrt((0.05**2 + 0.1**2) / 3))
    assert acc.mean == pytest.approx(0.05) and acc.max == pytest.approx(0.1)
    assert acc.rmse_z == pytest.approx(np.sqrt(0.01 / 3))


def test_umeyama_recovers_a_rigid_motion():
    rng = np.random.default_rng(0)
    src = rng.normal(size=(30, 3))
    c, s = np.cos(0.7), np.sin(0.7)
    r = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    dst = src @ r.T + [1, 2, 3]
    t = umeyama_alignment(src, dst)
    np.testing.assert_allclose(t[:3, :3], r, atol=1e-12)
    np.testing.assert_allclose(t[:3, 3], [1, 2, 3], atol=1e-12)
    with pytest.raises(ValueError):
        umeyama_alignment(src[:2], dst[:2])


def test_model_specs():
    m = parse_model("turtlebot")
    assert (m.length, m.width, m.height) == (0.36, 0.354, 0.354)
    assert parse_model("box=0.5,0.4,0.3").name == "box"
    assert parse_model("0.5,0.4,0.3").dims.tolist() == [0.5, 0.4, 0.3]
    assert m.shape == "cylinder" and parse_model("box=0.5,0.4,0.3").shape == "box"  # the Kobuki base is round
    disc = parse_model("bot=0.35,0.2")  # D,H: a round robot
    assert disc.dims.tolist() == [0.35, 0.35, 0.2] and disc.shape == "cylinder" and disc.name == "bot"
    assert parse_model("jackal").shape == "box"
    for bad in ("0.5", "0.5,0.4,0.3,0.2", "a,b,c", "unicorn", "0,1,1", "35,20"):
        with pytest.raises(ValueError):
            parse_model(bad)


def test_tracked_fraction_is_over_the_ground_truths_time_not_its_stamps():
    """A 5 Hz estimate that has a pose in 42 of its 50 frames, against 100 Hz motion capture: counting
    matched ground-truth stamps would say 42 of 981 (4.3 %). Each estimate stands for its 0.2 s frame, so the
    truth's stamps strictly between 1.90 s and 3.50 s (1.91 ... 3.49: 159 of 981) are the untracked ones."""
    gt_t = np.round(np.arange(0, 981) * 0.01, 2)
    gt = np.column_stack([gt_t, gt_t, np.zeros((981, 2))])
    frames = np.round(np.arange(50) * 0.2, 1)
    est_t = np.delete(frames, range(10, 18))  # frames 2.0 ... 3.4 lost
    est = np.column_stack([est_t, est_t + 0.01, np.zeros((42, 2))])  # 1 cm off along x
    acc = evaluate(est, gt, tolerance=0.005)
    assert acc.n_matched == 42 and acc.n_gt == 981
    assert acc.tracked_fraction == pytest.approx((981 - 159) / 981)
    assert acc.rmse == pytest.approx(0.01)
    assert "tracked 83.8% of the 9.8 s it covers" in acc.summary()
    # Same stamps on both sides: the share of ground-truth stamps matched, as before.
    assert tracked_share(est_t, frames, 1e-6) == pytest.approx(42 / 50)
    # The truth's own gaps (motion capture lost the robot) are not counted against the estimate.
    assert tracked_share(frames, frames[frames < 5.0], 1e-6) == 1.0
    assert tracked_share([], frames, 0.01) == 0.0 and np.isnan(tracked_share(frames, [], 0.01))


def test_heading_error_by_hand_and_modulo_symmetry():
    assert np.degrees(heading_errors(np.radians(190.0), 0.0)) == pytest.approx(-170.0)
    assert np.degrees(heading_errors(np.radians(190.0), 0.0, 180.0)) == pytest.approx(10.0)
    assert np.degrees(heading_errors(np.radians(-95.0), np.radians(90.0), 90.0)) == pytest.approx(-5.0)
    with pytest.raises(ValueError):
        heading_errors(0.0, 0.0, 0.0)
    t = np.linspace(0, 10, 21)
    truth_yaw = 0.3 * t
    gt = np.column_stack([t, np.cos(t), np.sin(t), np.zeros_like(t), truth_yaw])
    est = gt.copy()
    est[:, 4] += np.radians(5.0)
    est[3, 4] += np.pi  # one pose facing backward: 185 deg off, 5 deg modulo a box's symmetry
    full = evaluate(est, gt, tolerance=1e-6)
    assert full.heading_n == 21 and np.degrees(full.heading_max) == pytest.approx(175.0)
    boxy = evaluate(est, gt, tolerance=1e-6, heading_symmetry=180.0)
    assert np.degrees(boxy.heading_rmse) == pytest.approx(5.0) and "modulo 180 deg" in boxy.summary()
    # TUM rows: quaternions; the estimate in another frame (turned 30 deg): -a turns its headings too.
    c, s = np.cos(np.radians(30)), np.sin(np.radians(30))
    moved = est.copy()
    moved[:, 1], moved[:, 2] = c * est[:, 1] - s * est[:, 2] + 1.0, s * est[:, 1] + c * est[:, 2]
    moved[:, 4] += np.radians(30)  # headings turn with the positions

    def tum(rows):
        q = np.array([yaw_to_quaternion(y) for y in rows[:, 4]])
        return np.column_stack([rows[:, :4], q])

    aligned = evaluate(tum(np.delete(moved, 3, 0)), tum(gt), tolerance=1e-6, align=True)
    assert aligned.rmse < 1e-9 and np.degrees(aligned.heading_rmse) == pytest.approx(5.0)
    # Positions only, or a truth without orientations (identity everywhere): no heading error.
    assert evaluate(est[:, :4], gt, tolerance=1e-6).heading_n == 0
    assert evaluate(tum(est), np.column_stack([gt[:, :4], np.tile([0, 0, 0, 1.0], (21, 1))]),
                    tolerance=1e-6).heading_n == 0


def test_plot_lines_break_at_gaps():
    t = np.array([0.0, 0.2, 0.4, 2.0, 2.2])
    gt, x = with_gaps(t, t * 10)
    assert np.isnan(gt[3]) and np.isnan(x[3]) and len(gt) == 6
    assert np.array_equal(with_gaps(t[:3], t[:3])[0], t[:3])  # no gap, nothing inserted
