"""Start-up (issue 12.4): what `rptrack` imports before its first frame, and the sensor transform kernel.

Timing is not tested; what is: scipy (about 0.7 s of imports, its docstring processing included) stays out
of the command line's and the offline tracker's imports, and the Rust transform that replaced NumPy's
float64 matmul gives the same points.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from rptrack import _core
from rptrack.sensors.transforms import apply, make_transform, quaternion_matrix


@pytest.mark.parametrize("module", ["rptrack.cli", "rptrack.offline", "rptrack.sensors.extrinsics"])
def test_no_scipy_at_import(module):
    code = f"import sys, {module}; print(sorted(m for m in sys.modules if m.split('.')[0] == 'scipy'))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]", out


def test_no_scipy_while_tracking_two_robots_with_the_default_profile():
    # The global assignment (two robots) solves with rptrack's own linear sum assignment, not scipy's.
    code = (
        "import sys\n"
        "from rptrack import Tracker, TrackerConfig\n"
        "from rptrack.sim import iter_frames\n"
        "from rptrack.sim.scenarios import make_scenario\n"
        "sc = make_scenario('tof_two_robots', duration=3.0)\n"
        "tr = Tracker(sc.models, TrackerConfig(), viewpoints=[c.position for c in sc.cameras])\n"
        "mods = set(sys.modules)\n"
        "n = sum(len(tr.process(p, t)) for p, t in iter_frames(sc))\n"
        "print(n, sorted(m for m in set(sys.modules) - mods if m.split('.')[0] == 'scipy'))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert int(out[0]) > 10 and out[1:] == ["[]"], out


def test_quaternion_matrix_is_scipys():
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(4)
    for q in rng.normal(size=(200, 4)):
        q /= np.linalg.norm(q)
        np.testing.assert_allclose(quaternion_matrix(q), Rotation.from_quat(q).as_matrix(), atol=1e-15)
    np.testing.assert_array_equal(quaternion_matrix([0, 0, 0, 1]), np.eye(3))
    # 90 degrees about z: x goes to y.
    np.testing.assert_allclose(quaternion_matrix([0, 0, np.sqrt(0.5), np.sqrt(0.5)]) @ [1, 0, 0], [0, 1, 0],
                               atol=1e-15)


def test_transform_points_is_the_float64_transform_rounded_once():
    rng = np.random.default_rng(5)
    pts = (rng.normal(size=(20_000, 3)) * 4).astype(np.float32)
    pts[7] = [np.nan, 1.0, np.inf]
    t = make_transform([10.25, -3.5, 1.75], [0.1, -0.3, 0.2, 0.9])
    got = apply(t, pts)
    want = (pts.astype(np.float64) @ t[:3, :3].T + t[:3, 3]).astype(np.float32)
    assert got.dtype == np.float32 and got.shape == pts.shape
    ok = np.isfinite(want).all(axis=1)
    # Equal but for the order of float64 additions: at most one float32 step apart.
    assert np.all(np.abs(got[ok] - want[ok]) <= np.spacing(np.abs(want[ok])))
    assert np.mean(got[ok] == want[ok]) > 0.999
    assert not np.isfinite(got[7]).any()
    np.testing.assert_array_equal(apply(np.eye(4), pts), pts)
    with pytest.raises(ValueError, match="finite 4x4"):
        _core.transform_points(pts, np.eye(3))
    with pytest.raises(ValueError, match="finite 4x4"):
        _core.transform_points(pts, np.full((4, 4), np.nan))
    # Non-contiguous and float64 inputs take their paths too.
    np.testing.assert_allclose(apply(t, pts[::2]), want[::2], rtol=1e-6, atol=1e-5)
    np.testing.assert_allclose(apply(t, pts.astype(np.float64))[ok], want[ok], rtol=1e-6, atol=1e-5)


def test_the_command_line_starts_without_numpy_or_pydantic():
    """`rptrack --help` and the parsing of a command need neither: they are imported by the command that runs
    (rptrack's top-level names are imported on first use)."""
    code = ("import sys, rptrack.cli; "
            "print(sorted(m for m in ('numpy', 'pydantic', 'rptrack.config', 'rptrack.types') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]", out
    code = "import rptrack; print(rptrack.TrackerConfig.__name__, rptrack.RobotModel.__name__, rptrack.Pose.__name__)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["TrackerConfig", "RobotModel", "Pose"]
