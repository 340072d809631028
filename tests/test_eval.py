"""Trajectory files and accuracy figures against hand-computed values."""

from __future__ import annotations

import numpy as np
import pytest

from rptrack.eval import associate, evaluate, umeyama_alignment
from rptrack.io.tum import TumWriter, read_tum, write_tum, yaw_to_quaternion
from rptrack.models import parse_model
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
    for bad in ("0.5,0.4", "a,b,c", "unicorn", "0,1,1"):
        with pytest.raises(ValueError):
            parse_model(bad)
