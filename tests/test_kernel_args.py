"""`rptrack._core` against hostile arguments: a clean ValueError naming the argument, or the right answer fast.

The kernels run with the GIL released and cannot be interrupted, and a Rust allocation failure aborts the
interpreter, so the bindings check arguments against the data before a kernel starts. The cases that once
aborted or hung run in a subprocess with a time limit: a regression fails the test instead of killing (or
stalling) pytest.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest

from rptrack import _core

F32 = np.float32
RNG = np.random.default_rng(7)
P = RNG.uniform(0, 1, (50, 3)).astype(F32)
FG = np.ones(50, bool)


def run_isolated(code: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    """Runs ``code`` (with numpy as np and _core imported) in a fresh interpreter; fails on a timeout."""
    prog = "import numpy as np\nfrom rptrack import _core\n" + textwrap.dedent(code)
    try:
        return subprocess.run([sys.executable, "-c", prog], capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        pytest.fail(f"still running after {timeout:.0f} s (an uninterruptible kernel loop):\n{code}")


# ----------------------------------------------------------------------------------------------------------
# The cases that aborted the interpreter or hung
# ----------------------------------------------------------------------------------------------------------


def test_a_huge_cluster_count_is_refused_instead_of_aborting():
    # 10**13 boxes once went straight to an allocation that aborted the process (SIGABRT, no exception).
    r = run_isolated("""
        try:
            _core.cluster_boxes(np.zeros((3, 3), np.float32), np.zeros(3, np.int32), 10**13)
        except ValueError as e:
            print("ValueError:", e)
    """)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "ValueError:" in r.stdout and "n_clusters" in r.stdout


def test_a_radius_of_many_tiny_cells_answers_at_once():
    # 50 m in 1 cm cells is 10^12 cells to visit; the grid scans its 100 points instead.
    r = run_isolated("""
        import time
        rng = np.random.default_rng(1)
        pts = rng.random((100, 3)).astype(np.float32)
        g = _core.PointGrid(pts, 0.01)
        t = time.perf_counter()
        off, idx = g.within(np.zeros((2, 3), np.float32), 50.0)
        near, dist = g.nearest_within(np.zeros((1, 3), np.float32), 50.0)
        mask = _core.radius_outlier_mask(pts, 50.0, 99)
        print(time.perf_counter() - t, off.tolist(), idx[:100].tolist() == list(range(100)),
              int(near[0]) == int(np.argmin((pts ** 2).sum(1))), bool(mask.all()))
    """)
    assert r.returncode == 0, r.stderr[-2000:]
    seconds, *rest = r.stdout.split(" ", 1)
    assert float(seconds) < 0.5, r.stdout
    assert rest[0].strip() == "[0, 100, 200] True True True", r.stdout


@pytest.mark.parametrize("cell,radius", [(0.1, 0.15), (0.01, 0.5), (0.02, 3.0), (0.1, 0.35), (0.05, 1e30)])
def test_large_radius_queries_match_brute_force(cell, radius):
    pts = RNG.uniform(-1, 1, (300, 3)).astype(F32)
    queries = RNG.uniform(-1.5, 1.5, (40, 3)).astype(F32)
    g = _core.PointGrid(pts, cell)
    off, idx = g.within(queries, radius)
    d = queries[:, None, :] - pts[None, :, :]
    d2 = (d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1]) + d[..., 2] * d[..., 2]
    r2 = F32(radius) * F32(radius) if radius < 1e19 else np.inf
    for i in range(len(queries)):
        np.testing.assert_array_equal(idx[off[i]:off[i + 1]], np.flatnonzero(d2[i] <= r2))
    near, _ = g.nearest_within(queries, radius)
    want = np.where((d2 < r2).any(1), np.argmin(d2, axis=1), -1)
    np.testing.assert_array_equal(near, want)


# ----------------------------------------------------------------------------------------------------------
# Non-finite coordinates: a ValueError that names the argument
# ----------------------------------------------------------------------------------------------------------


TETRA = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], np.float64)
TETRA_FACES = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])


def with_bad_row(value, row=3):
    a = P.copy()
    a[row, 1] = value
    return a


FINITE_POINTS = {
    "voxel_downsample": ("points", lambda a: _core.voxel_downsample(a, 0.1)),
    "voxel_downsample_labeled": ("points", lambda a: _core.voxel_downsample_labeled(a, FG, 0.1)),
    "voxel_downsample_slots": ("points", lambda a: _core.voxel_downsample_slots(a, 0.1)),
    "fit_plane_ransac": ("points", lambda a: _core.fit_plane_ransac(a, 0.1)),
    "ground_keep_mask": ("points", lambda a: _core.ground_keep_mask(a, (0, 0, 1), 0.0, 0.3, 0.1)),
    "remove_ground": ("points", lambda a: _core.remove_ground(a, (0, 0, 1), 0.0, 0.3, 0.1)),
    "radius_outlier_mask": ("points", lambda a: _core.radius_outlier_mask(a, 0.1, 1)),
    "grow_clusters": ("points", lambda a: _core.grow_clusters(a, FG, 0.2, 0.5)),
    "cluster_boxes": ("points", lambda a: _core.cluster_boxes(a, np.zeros(50, np.int32), 1)),
    "yaw_box": ("points", lambda a: _core.yaw_box(a)),
    "grow_near": ("points", lambda a: _core.grow_near(a, (0.5, 0.5, 0.5), (1, 1, 1), 0.0, 0.1, 0.2)),
    "register source": ("source", lambda a: _core.register(a, P, np.eye(4))),
    "register target": ("target", lambda a: _core.register(P, a, np.eye(4))),
    "PointGrid": ("points", lambda a: _core.PointGrid(a, 0.1)),
    "PointGrid.within": ("queries", lambda a: _core.PointGrid(P, 0.1).within(a, 0.1)),
    "PointGrid.nearest_within": ("queries", lambda a: _core.PointGrid(P, 0.1).nearest_within(a, 0.1)),
    "BackgroundModel first frame": ("points", lambda a: _core.BackgroundModel().process(a, 0.0)),
    "fit_pose": ("points", lambda a: _core.fit_pose(a, "box", (1, 1, 1), (0.5, 0.5, 0.5, 0.0), np.zeros((0, 3)))),
    "Mesh.closest": ("points", lambda a: _core.Mesh(TETRA, TETRA_FACES).closest(a.astype(np.float64))),
    "flying_pixel_mask_rays": ("points", lambda a: _core.flying_pixel_mask_rays(a, (0, 0, 0), 50.0, 0.005, 0.005,
                                                                                 3.0, 3, 2, 8)),
}
# transform_points is left out on purpose: a pure rigid transform passes an organised image's NaN pixels through.


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("name", sorted(FINITE_POINTS))
def test_non_finite_coordinates_are_refused(name, value):
    what, call = FINITE_POINTS[name]
    with pytest.raises(ValueError, match=rf"^{what} must have finite coordinates, row 3 "):
        call(with_bad_row(value))
    call(P)  # the same call on finite points runs


def test_a_non_finite_point_in_a_later_frame_leaves_the_background_model_as_it_was():
    m = _core.BackgroundModel()
    m.process(P, 0.0)
    before = (m.points().copy(), m.probabilities().copy(), m.last_stamp)
    with pytest.raises(ValueError, match="points"):
        m.process(with_bad_row(np.nan, row=40), 0.5)
    np.testing.assert_array_equal(m.points(), before[0])
    np.testing.assert_array_equal(m.probabilities(), before[1])
    assert m.last_stamp == before[2]


# ----------------------------------------------------------------------------------------------------------
# Shares, probabilities, margins and sizes
# ----------------------------------------------------------------------------------------------------------

NAN = float("nan")
BAD_NUMBERS = {
    "min_fg_share": lambda: _core.grow_clusters(P, FG, 0.2, NAN),
    "min_fg_share ": lambda: _core.grow_clusters(P, FG, 0.2, 1.5),
    "validity": lambda: _core.grow_clusters(P, FG, 0.2, 0.5, validity="whole"),
    "threshold": lambda: _core.BackgroundModel(threshold=NAN),
    "threshold ": lambda: _core.BackgroundModel(threshold=-0.1),
    "initial_probability": lambda: _core.BackgroundModel(initial_probability=NAN),
    "matching": lambda: _core.BackgroundModel(matching="closest"),
    "margin": lambda: _core.grow_near(P, (0, 0, 0), (1, 1, 1), 0.0, NAN, 0.2),
    "margin ": lambda: _core.grow_near(P, (0, 0, 0), (1, 1, 1), 0.0, -0.1, 0.2),
    "max_seed_dist": lambda: _core.grow_near(P, (0, 0, 0), (1, 1, 1), 0.0, 0.1, 0.2, max_seed_dist=NAN),
    "center": lambda: _core.grow_near(P, (0, NAN, 0), (1, 1, 1), 0.0, 0.1, 0.2),
    "dims": lambda: _core.grow_near(P, (0, 0, 0), (1, float("inf"), 1), 0.0, 0.1, 0.2),
    "yaw": lambda: _core.grow_near(P, (0, 0, 0), (1, 1, 1), NAN, 0.1, 0.2),
    "below_z": lambda: _core.ground_keep_mask(P, (0, 0, 1), 0.0, NAN, 0.1),
    "plane normal": lambda: _core.remove_ground(P, (0, NAN, 1), 0.0, 0.3, 0.1),
    "n_clusters": lambda: _core.cluster_boxes(P, np.zeros(50, np.int32), 51),
    "labels": lambda: _core.cluster_boxes(P, np.arange(50, dtype=np.int32) % 4, 3),
}


@pytest.mark.parametrize("name", sorted(BAD_NUMBERS))
def test_bad_numbers_are_refused_naming_the_argument(name):
    with pytest.raises(BaseException) as info:
        BAD_NUMBERS[name]()
    assert info.type is ValueError, info.type.__mro__
    assert str(info.value).startswith(name.strip()), str(info.value)


def test_limits_that_are_still_accepted():
    # Shares and probabilities at their ends, an infinite seed distance (the default), negative labels
    # for "no cluster", and as many clusters as points (the last ones empty).
    assert _core.grow_clusters(P, FG, 0.2, 0.0)[1].all() and _core.grow_clusters(P, FG, 0.2, 1.0)[1].all()
    _core.BackgroundModel(threshold=1.0, initial_probability=0.0).process(P, 0.0)
    assert _core.grow_near(P, (0.5, 0.5, 0.5), (1, 1, 1), 0.0, 0.0, 0.5, max_seed_dist=float("inf")) is not None
    labels = np.full(50, -5, np.int32)
    labels[:10] = 0
    centers, _, _, _, counts = _core.cluster_boxes(P, labels, 50)
    assert counts[0] == 10 and counts[1:].sum() == 0 and np.isnan(centers[1:]).all()
    assert len(_core.cluster_boxes(np.zeros((0, 3), F32), np.zeros(0, np.int32), 0)[4]) == 0

